"""A distributed run that fails: one line from rank 0, every rank exits, no hang, and the
completed steps kept (as in serial); ``--resume`` on the same rank count repeats the
uninterrupted run, another count is refused with one line.

Failures on one rank are injected by a wrapper script that replaces a function on that
rank only (tests/mpi/mpi_launch.py: ``wrapper``); mpirun runs with ``-q`` (its own
notices off), so stderr holds exactly what tetcontact printed.
"""

from __future__ import annotations

import json
import time

import numpy as np
from mpi_launch import error_lines, history, requires_mpi, run, scenario_text, wrapper

pytestmark = requires_mpi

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

BAD_INPUT = """
from tetcontact.errors import InputError
from tetcontact.stepping import run as _run
def build_run(*a, **k):
    raise InputError("source mesh unreadable on this rank (injected)")
_run.build_run = build_run
"""

WRITE_FAILS_AT_STEP_2 = """
import errno
from tetcontact.stepping import session
_commit = session.RunSession.commit
def commit(self, res, *a, **k):
    if res.step == 2:
        raise OSError(errno.EIO, "injected write error")
    return _commit(self, res, *a, **k)
session.RunSession.commit = commit
"""


def _case(tmp, steps=3):
    case = tmp / "case.toml"
    case.write_text(scenario_text("paper", "tet4", steps=steps, solver="petsc"))
    return case


def _mpirun(tmp, case, out, script=None, extra=()):
    t0 = time.monotonic()
    r = run(["run", str(case), "-o", str(out), "--quiet", *extra], ranks=2, script=script,
            timeout=180)
    return r, time.monotonic() - t0


def _mpirun_quiet(tmp, case, out, script=None, extra=()):
    """``mpirun -q``: Open MPI's own notices off."""
    import subprocess
    import sys

    from mpi_launch import environment

    entry = [str(script)] if script else ["-m", "tetcontact.cli"]
    cmd = ["mpirun", "-q", "-n", "2", "--oversubscribe", sys.executable, *entry, "run",
           str(case), "-o", str(out), "--quiet", *extra]
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=environment())
    return r, time.monotonic() - t0


def test_bad_input_on_every_rank_is_one_line(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(scenario_text(solver="petsc").replace("steps = 3", "steps = 3\nstep = 1"))
    r, _ = _mpirun_quiet(tmp_path, case, tmp_path / "out")
    assert r.returncode == 2
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and "unknown key 'step'" in lines[0], r.stderr
    assert r.stderr.strip() == lines[0]


def test_serial_backend_refused_on_two_ranks(tmp_path):
    r, _ = _mpirun_quiet(tmp_path, _case(tmp_path), tmp_path / "out",
                         extra=("--solver", "superlu"))
    assert r.returncode == 2
    assert error_lines(r.stderr) == [r.stderr.strip()]
    assert "cannot run on several MPI ranks" in r.stderr


def test_bad_input_on_one_rank(tmp_path):
    """Rank 1 cannot build the run; rank 0 has started stepping: it stops at the first
    solve's checkpoint and reports rank 1's line."""
    r, seconds = _mpirun_quiet(tmp_path, _case(tmp_path), tmp_path / "out",
                               script=wrapper(tmp_path, 1, BAD_INPUT))
    assert r.returncode == 2, r.stderr
    assert error_lines(r.stderr) == [r.stderr.strip().splitlines()[-1]]
    assert "rank 1: source mesh unreadable on this rank" in r.stderr
    assert seconds < 120
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed"


def test_failure_in_one_rank_mid_run(tmp_path):
    out = tmp_path / "out"
    r, seconds = _mpirun_quiet(tmp_path, _case(tmp_path), out,
                               script=wrapper(tmp_path, 1, FAIL_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and "rank 1: injected failure at step 2" in lines[0], r.stderr
    assert seconds < 120
    assert list(history(out)["step"]) == [1]  # step 1 kept, as in serial
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


def test_rank0_write_failure_stops_every_rank(tmp_path):
    out = tmp_path / "out"
    r, seconds = _mpirun_quiet(tmp_path, _case(tmp_path), out,
                               script=wrapper(tmp_path, 0, WRITE_FAILS_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and "injected write error" in lines[0], r.stderr
    assert "error: rank " not in lines[0]  # rank 0's own failure, not a worker's
    assert seconds < 120
    assert list(history(out)["step"]) == [1]


def test_resume_same_rank_count_repeats_the_run(tmp_path):
    """A failure on every rank at step 2 (the same computation fails everywhere) keeps
    step 1; --resume on 2 ranks gives the uninterrupted run's history; on 1 rank it is
    refused with one line."""
    case = _case(tmp_path)
    full = tmp_path / "full"
    r, _ = _mpirun(tmp_path, case, full)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    r, _ = _mpirun_quiet(tmp_path, case, out, script=wrapper(tmp_path, None, FAIL_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    assert len(error_lines(r.stderr)) == 1
    assert list(history(out)["step"]) == [1]
    r1 = run(["run", str(case), "-o", str(out), "--resume", "--quiet"])
    assert r1.returncode == 2
    assert error_lines(r1.stderr) == [r1.stderr.strip()]
    assert "started on 2 MPI ranks; resume it on 2 (mpirun -n 2), not 1" in r1.stderr
    r, _ = _mpirun(tmp_path, case, out, extra=("--resume",))
    assert r.returncode == 0, r.stderr
    a, b = history(out), history(full)
    for c in ("step", "contact_nodes", "force_x", "force_y", "force_z"):
        np.testing.assert_array_equal(a[c], b[c])
