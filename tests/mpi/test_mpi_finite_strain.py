"""Finite strain (Neo-Hookean, the finite-strain stepper) on 2 ranks against the serial
run: the same history.csv forces (1e-6 relative to the run's largest force), the same
contact node sets at every step, the same final positions (1e-9 m).

The block pressed onto a rigid plane stopped under ``mpirun -n 2`` at step 1 with
"PETSc cg/gamg did not converge: 0 iterations ... (KSP reason -4)": the stepper's
``DirichletSolver`` offers the previous Newton correction as the start of the next one,
whose residual was 1e5 times ||b|| (PETSc's divergence test). The hemisphere's contact
zone grows from step to step (the contact sets are compared, not only the forces).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run, scenario_text

import tetcontact

pytestmark = requires_mpi

NEO = 'model = "neo-hookean", E = 1e7, nu = 0.3'

BLOCK = """
[run]
formulation = "frictionless"
dt = 1.0
steps = 2

[target]
mesh = { shape = "box", lower = [-0.02, -0.02, -0.005], upper = [0.02, 0.02, 0.0], size = 0.01 }

[source]
material = { model = "neo-hookean", E = 1e6, nu = 0.3 }
element = "tet4"

[source.mesh]
shape = "box"
lower = [-0.005, -0.005, 0.0001]
upper = [0.005, 0.005, 0.0101]
size = 0.0025

[[source.boundary]]
select = { group = "zmax" }
velocity = { x = 0.0, y = 0.0, z = -5e-4 }
"""


def _contact_sets(res) -> list[np.ndarray]:
    return [np.flatnonzero(res.arrays(i)["contact"]) for i in range(len(res.files))]


@pytest.mark.parametrize("case", ["block", "hemisphere"])
def test_finite_strain_two_ranks_agree_with_serial(tmp_path: Path, case: str):
    text = BLOCK if case == "block" else scenario_text("frictionless", "tet4", steps=3,
                                                       material=NEO)
    scenario = tmp_path / "case.toml"
    scenario.write_text(text)
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    cols = ("force_x", "force_y", "force_z")
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 1.0, "the case must make contact (newtons)"
    assert np.abs(F - F_ref).max() <= 1e-6 * scale
    assert list(par.history["contact_nodes"]) == list(ref.history["contact_nodes"])
    if case == "hemisphere":  # the zone grows
        assert ref.history["contact_nodes"][0] < ref.history["contact_nodes"][-1]
    for a, b in zip(_contact_sets(par), _contact_sets(ref), strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.abs(par.arrays(-1)["deformed"] - ref.arrays(-1)["deformed"]).max() <= 1e-9
