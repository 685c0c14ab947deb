"""Finite strain (Neo-Hookean, the finite-strain stepper) on 2 ranks against the serial
run: the same history.csv forces (1e-6 relative to the run's largest force), the same
contact node sets at every step, the same final positions (1e-9 m), the same Newton
iterations per sub-step and cut-backs (summary.json's step_control); frictionless, with
Coulomb friction, and a load-controlled rigid plate with friction. Each rank assembles
its own cells only (docs/scaling.md): its Total-Lagrangian operator and its per-cell
output have its part's rows, fewer than the mesh's. The direct fallback after a CG
breakdown (the ranks' tangent parts summed) agrees with the serial one.

The block pressed onto a rigid plane stopped under ``mpirun -n 2`` at step 1 with
"PETSc cg/gamg did not converge: 0 iterations ... (KSP reason -4)": the stepper's
``DirichletSolver`` offers the previous Newton correction as the start of the next one,
whose residual was 1e5 times ||b|| (PETSc's divergence test). The hemisphere's contact
zone grows from step to step (the contact sets are compared, not only the forces).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, plate_case, requires_mpi, run, scenario_text, wrapper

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


# every rank records the rows of its Total-Lagrangian operator and per-cell output
RECORD_ROWS = """
import json, pathlib
from tetcontact.stepping import finite_strain
result = finite_strain.FiniteStrainStepper._result
def _result(self, *a, **k):
    res = result(self, *a, **k)
    rows = {"operator": int(self.tl.weights.shape[0]), "von_mises": len(res.von_mises),
            "indefinite": self.indefinite_solves}
    with open(pathlib.Path(__file__).parent / f"rows_{RANK}.jsonl", "a") as f:
        f.write(json.dumps(rows) + "\\n")
    return res
finite_strain.FiniteStrainStepper._result = _result
"""


def _case(case: str) -> str:
    if case == "block":
        return BLOCK
    if case == "plate":
        return plate_case(', model = "neo-hookean"')
    text = scenario_text("frictionless", "tet4", steps=3, material=NEO)
    if case == "hemisphere-coulomb":  # pressed, then slid 0.2 mm a step along x
        text = text.replace('steps = 3\n', 'steps = 3\nfriction = 0.3\n', 1).replace(
            "velocity = { x = 0.0,", "velocity = { x = 2e-4,")
    return text


def _contact_sets(res) -> list[np.ndarray]:
    return [np.flatnonzero(res.arrays(i)["contact"]) for i in range(len(res.files))]


@pytest.mark.parametrize("case", ["block", "hemisphere", "hemisphere-coulomb", "plate"])
def test_finite_strain_two_ranks_agree_with_serial(tmp_path: Path, case: str):
    scenario = tmp_path / "case.toml"
    scenario.write_text(_case(case))
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks,
                script=None if ranks is None else wrapper(tmp_path, None, RECORD_ROWS))
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    # every rank its own cells only: the operator and the per-cell output
    m = par.summary["distribution"]["elements_per_part"]
    for rank in (0, 1):
        rows = [json.loads(line) for line in
                (tmp_path / f"rows_{rank}.jsonl").read_text().splitlines()]
        assert rows and all(r["operator"] == r["von_mises"] == m[rank] < sum(m)
                            for r in rows), (rank, rows[:1], m)
    assert par.summary["step_control"] == ref.summary["step_control"]
    assert max(max(n) for n in ref.summary["step_control"]["newton_iterations"]) > 1
    prefix = "block-punch_" if case == "plate" else ""
    cols = tuple(f"{prefix}force_{c}" for c in "xyz")
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 1.0, "the case must make contact (newtons)"
    assert np.abs(F - F_ref).max() <= 1e-6 * scale
    nodes = f"{prefix}contact_nodes"
    assert list(par.history[nodes]) == list(ref.history[nodes])
    if case.startswith("hemisphere"):  # the zone grows
        assert ref.history[nodes][0] < ref.history[nodes][-1]
    if case in ("hemisphere-coulomb", "plate"):  # sliding: a tangential force
        assert np.hypot(F_ref[:, 0], F_ref[:, 1]).max() > 0.1 * scale
    if case == "plate":  # the load-controlled body's motion
        for c in "xyz":
            np.testing.assert_allclose(par.history[f"punch_u{c}"], ref.history[f"punch_u{c}"],
                                       rtol=0, atol=1e-9)
    for a, b in zip(_contact_sets(par), _contact_sets(ref), strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.abs(par.arrays(-1)["deformed"] - ref.arrays(-1)["deformed"]).max() <= 1e-9



# every Newton correction's CG "breaks down" (SingularSystemError), on every rank: the
# direct fallback (FiniteStrainStepper._solve_indefinite) solves them all; the solves
# without a force (the contact-free motion) as they are
CG_BREAKS_DOWN = """
import numpy as np
from tetcontact.solve.base import SingularSystemError
from tetcontact.stepping import finite_strain
solve = finite_strain.FiniteStrainStepper._solve
def _solve(self, K, R, fixed, vals, rhs, *a, **k):
    if self.solver is not self._lu and np.any(rhs):
        raise SingularSystemError("injected breakdown")
    return solve(self, K, R, fixed, vals, rhs, *a, **k)
finite_strain.FiniteStrainStepper._solve = _solve
"""


def test_direct_fallback_on_two_ranks_agrees_with_serial(tmp_path: Path):
    """CG breaking down on every Newton correction: each rank's tangent part gathered
    and summed, SuperLU on every rank; the serial run (petsc backend) falls back alike.
    The same forces (1e-9 of the largest) and Newton iterations."""
    scenario = tmp_path / "case.toml"
    scenario.write_text(BLOCK.replace("steps = 2", 'steps = 2\nsolver = "petsc"'))
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks,
                script=wrapper(tmp_path, None, CG_BREAKS_DOWN + RECORD_ROWS))
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        res[label] = tetcontact.read_results(out)
        for rank in (0,) if ranks is None else (0, 1):  # the fallback solved them
            last = (tmp_path / f"rows_{rank}.jsonl").read_text().splitlines()[-1]
            assert json.loads(last)["indefinite"] > 0, (label, rank)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    assert par.summary["step_control"] == ref.summary["step_control"]
    F_ref, F = (np.column_stack([x.history[f"force_{c}"] for c in "xyz"]) for x in (ref, par))
    assert np.abs(F_ref).max() > 1.0
    assert np.abs(F - F_ref).max() <= 1e-9 * np.abs(F_ref).max()
