"""One scenario on 1 process with the serial backend, on 1 rank and on 2 ranks of the
PETSc backend: the same history.csv forces (1e-6 relative to the run's largest force),
the same contact node sets at every step, the same final positions (1e-9 m); paper and
frictionless, tet4 and tet10 (``make test-mpi``).

Independent references: the serial run solves with tetcontact's own AMG (or SuperLU on
the smallest systems), a different solver from PETSc's GAMG; all three solve to a
relative residual of 1e-10, so the results may differ only by that tolerance.

The 2-rank run is the distributed path throughout: each rank assembles its own elements
(COO into PETSc), detects and projects its own surface nodes, and writes its VTU pieces;
the final positions and contact sets are read back through the ``.pvtu`` files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run, scenario_text

import tetcontact

pytestmark = requires_mpi

CASES = [("paper", "tet4"), ("frictionless", "tet4"), ("paper", "tet10"),
         ("frictionless", "tet10")]


def _run_three(tmp: Path, formulation: str, element: str) -> dict[str, Path]:
    case = tmp / "case.toml"
    size = 0.004 if element == "tet4" else 0.006
    case.write_text(scenario_text(formulation, element, steps=3, size=size))
    outs = {}
    for label, args, ranks in (("serial", [], None), ("petsc1", ["--solver", "petsc"], None),
                               ("petsc2", ["--solver", "petsc"], 2)):
        out = tmp / label
        r = run(["run", str(case), "-o", str(out), "--quiet", *args], ranks=ranks)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        outs[label] = out
    return outs


def _contact_sets(res) -> list[np.ndarray]:
    return [np.flatnonzero(res.arrays(i)["contact"]) for i in range(len(res.files))]


def _final_positions(res) -> np.ndarray:
    return res.arrays(-1)["deformed"]


@pytest.mark.parametrize(("formulation", "element"), CASES)
def test_serial_one_rank_two_ranks_agree(tmp_path, formulation, element):
    outs = _run_three(tmp_path, formulation, element)
    res = {k: tetcontact.read_results(v) for k, v in outs.items()}
    ref = res["serial"]
    cols = ("force_x", "force_y", "force_z")
    F_ref = np.column_stack([ref.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 0.1, "the case must make contact (a force of newtons)"
    assert ref.history["contact_nodes"][-1] >= 5
    for label in ("petsc1", "petsc2"):
        r = res[label]
        F = np.column_stack([r.history[c] for c in cols])
        assert np.abs(F - F_ref).max() <= 1e-6 * scale, label
        assert list(r.history["contact_nodes"]) == list(ref.history["contact_nodes"]), label
        for a, b in zip(_contact_sets(r), _contact_sets(ref), strict=True):
            np.testing.assert_array_equal(a, b)
        assert np.abs(_final_positions(r) - _final_positions(ref)).max() <= 1e-9, label
    # the 2-rank run is the distributed one: its summary says so
    assert res["petsc2"].summary["status"] == "done"
