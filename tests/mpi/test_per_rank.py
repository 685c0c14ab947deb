"""Per-element data per rank in a distributed run (docs/scaling.md): each rank computes
the stresses and the von Mises stress of its own elements only (its VTU piece's cells),
and only what rank 0 writes whole is gathered onto it when it writes it (a snapshot
figure's von Mises, the ``paper`` formulation's accumulated stresses in the saved
state). Checked on 2 ranks against the serial run, and through a resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run, scenario_text, wrapper

import tetcontact
from tetcontact.io.results import load_state
from tetcontact.stepping.base import StepperState

pytestmark = requires_mpi

# every rank records the rows of its per-cell arrays after each step
RECORD_ROWS = """
import json, pathlib
from tetcontact.stepping import frictionless, paper
def recording(cls, attr):
    result = cls._result
    def _result(self, *a, **k):
        res = result(self, *a, **k)
        rows = {"von_mises": len(res.von_mises),
                "stress": len(getattr(self, attr)) if attr else None}
        with open(pathlib.Path(__file__).parent / f"rows_{RANK}.jsonl", "a") as f:
            f.write(json.dumps(rows) + "\\n")
        return res
    cls._result = _result
recording(paper.PaperStepper, "stress")
recording(frictionless.FrictionlessStepper, None)
"""

FAIL_AT_STEP_2 = """
from tetcontact.errors import RunFailure
from tetcontact.stepping import paper
_advance = paper.PaperStepper.advance
def advance(self):
    if self.step + 1 == 2:
        raise RunFailure("injected failure at step 2")
    return _advance(self)
paper.PaperStepper.advance = advance
"""


def _case(tmp, formulation):
    case = tmp / f"{formulation}.toml"
    text = scenario_text(formulation, "tet4", steps=3, solver="petsc")
    case.write_text(text.replace("steps = 3\n", "steps = 3\nsnapshots = [2.0]\n", 1))
    return case


def _saved_stress(out):
    return StepperState.from_arrays(load_state(out)[0]).arrays["stress"]


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_stresses_per_rank_agree_with_serial(tmp_path, formulation):
    case = _case(tmp_path, formulation)
    serial, two = tmp_path / "serial", tmp_path / "two"
    r = run(["run", str(case), "-o", str(serial), "--quiet"])
    assert r.returncode == 0, r.stderr
    r = run(["run", str(case), "-o", str(two), "--quiet"], ranks=2,
            script=wrapper(tmp_path, None, RECORD_ROWS))
    assert r.returncode == 0, r.stderr
    assert error_lines(r.stderr) == []
    summary = json.loads((two / "summary.json").read_text())
    m, parts = summary["source"]["elements"], summary["distribution"]["elements_per_part"]
    for rank in (0, 1):  # no per-cell array of every cell on any rank
        rows = [json.loads(line) for line in
                (tmp_path / f"rows_{rank}.jsonl").read_text().splitlines()]
        assert rows and all(r["von_mises"] == parts[rank] < m for r in rows)
        if formulation == "paper":
            assert all(r["stress"] == parts[rank] for r in rows)
    a, b = tetcontact.read_results(serial), tetcontact.read_results(two)
    for i in range(len(a.files)):  # the pieces put back together: the serial field
        vm_a, vm_b = a.arrays(i)["von_mises"], b.arrays(i)["von_mises"]
        assert vm_b.shape == (m,)
        assert np.abs(vm_b - vm_a).max() <= 1e-6 * max(np.abs(vm_a).max(), 1.0), i
    assert (two / "figures" / "state_t002.png").is_file()  # von Mises gathered for it
    assert summary["max_strain"]["value"] == pytest.approx(
        json.loads((serial / "summary.json").read_text())["max_strain"]["value"], rel=1e-6)
    if formulation == "paper":  # the saved state has every element's stress
        sa, sb = (_saved_stress(o) for o in (serial, two))
        assert sb.shape == (m, 6)
        assert np.abs(sb - sa).max() <= 1e-6 * np.abs(sa).max()


def test_paper_stresses_resume_bit_for_bit(tmp_path):
    """The accumulated stresses saved at step 1 (gathered onto rank 0) and handed back
    to each rank's own elements on resume: the resumed run's von Mises is the
    uninterrupted run's, bit for bit."""
    case = _case(tmp_path, "paper")
    full, out = tmp_path / "full", tmp_path / "out"
    r = run(["run", str(case), "-o", str(full), "--quiet"], ranks=2)
    assert r.returncode == 0, r.stderr
    r = run(["run", str(case), "-o", str(out), "--quiet"], ranks=2,
            script=wrapper(tmp_path, None, FAIL_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    r = run(["run", str(case), "-o", str(out), "--quiet", "--resume"], ranks=2)
    assert r.returncode == 0, r.stderr
    a, b = tetcontact.read_results(full), tetcontact.read_results(out)
    assert len(a.files) == len(b.files) == 4
    for i in range(4):
        np.testing.assert_array_equal(a.arrays(i)["von_mises"], b.arrays(i)["von_mises"])
    np.testing.assert_array_equal(_saved_stress(full), _saved_stress(out))


# the cells around node 5 read as inverted (every rank, and serially); each rank records
# how many cells it checked
INVERT_AROUND_NODE_5 = """
import os, pathlib
import numpy as np
from tetcontact.stepping import common
_volumes = common.tet_volumes
def tet_volumes(points, cells):
    v = _volumes(points, cells)
    size = os.environ.get("OMPI_COMM_WORLD_SIZE", "1")
    with open(pathlib.Path(__file__).parent / f"checked_{size}_{RANK}", "a") as f:
        f.write(f"{len(cells)}\\n")
    return np.where((np.asarray(cells) == 5).any(axis=1), -v, v)
common.tet_volumes = tet_volumes
"""


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_inversion_checked_per_rank_names_the_serial_element(tmp_path, formulation):
    """Each rank checks its own elements; the line (first element, its volume, the
    count over the ranks) is the serial run's."""
    case = _case(tmp_path, formulation)
    lines = []
    for label, ranks in (("serial", None), ("two", 2)):
        r = run(["run", str(case), "-o", str(tmp_path / label), "--quiet"], ranks=ranks,
                script=wrapper(tmp_path, None, INVERT_AROUND_NODE_5))
        assert r.returncode == 3, r.stderr
        got = error_lines(r.stderr)
        assert len(got) == 1
        lines.append(got[0].split(" (no step completed")[0])  # the folders differ
    assert "inverted at step 1" in lines[0]
    assert lines[1] == lines[0]
    checked = {k: [int(x) for x in (tmp_path / f"checked_{k}").read_text().split()]
               for k in ("1_0", "2_0", "2_1")}
    m = checked["1_0"][0]
    assert sum(checked["2_0"][:1] + checked["2_1"][:1]) == m  # each its own elements
    assert 0 < checked["2_0"][0] < m
