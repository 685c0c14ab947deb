"""Faults during a run: exit code 3 (130 for a signal), every completed step kept,
summary.json with the status and the last good step, every file parseable."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from reliability_cases import (
    CASE,
    assert_one_error_line,
    check_consistent,
    history_rows,
    run_main,
    write_case,
)

from tetcontact.errors import RunFailure

# A box squeezed along x until its elements turn inside out (no contact needed): the
# xmin face moves 8 mm per step towards the fixed xmax face 20 mm away, so step 3 inverts.
INVERTING = """\
[run]
formulation = "paper"
dt = 1.0
steps = 6
solver = "superlu"

[target]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }

[source]
mesh = { shape = "box", lower = [0.1, -0.01, -0.01], upper = [0.12, 0.01, 0.01], size = 0.01 }
material = { E = 5.0e7, nu = 0.3 }

[[source.boundary]]
select = { group = "xmin" }
velocity = { x = 0.008, y = 0.0, z = 0.0 }

[[source.boundary]]
select = { group = "xmax" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }
"""


def test_element_inversion(tmp_path, capsys):
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path, INVERTING)), "-o", str(out),
                          "--quiet"], capsys)
    assert code == 3
    assert "inverted at step 3" in err and "steps 1 to 2 are kept in" in err, err
    summary = check_consistent(out, 2, "failed")
    assert "inverted" in summary["message"]


def test_active_set_does_not_converge(tmp_path, capsys):
    # one active-set iteration is too few once contact starts (step 2)
    text = (CASE.replace('formulation = "paper"', 'formulation = "frictionless"')
            .replace("max_contact_iterations = 5", "max_active_set_iterations = 1"))
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path, text)), "-o", str(out), "--quiet"],
                         capsys)
    assert code == 3
    assert "active set did not converge at step 2" in err and "steps 1 to 1 are kept" in err
    check_consistent(out, 1, "failed")


def _fail_solver_in_step(monkeypatch, failing_step: int, exc: Exception) -> None:
    """Make the linear solver raise ``exc`` during step ``failing_step``."""
    from tetcontact.solve.dirichlet import DirichletSolver
    from tetcontact.stepping.paper import PaperStepper

    advance, solve = PaperStepper.advance, DirichletSolver.solve
    current = {"step": 0}

    def advance_tracked(self):
        current["step"] = self.step + 1
        return advance(self)

    def solve_failing(self, *args, **kwargs):
        if current["step"] == failing_step:
            raise exc
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(PaperStepper, "advance", advance_tracked)
    monkeypatch.setattr(DirichletSolver, "solve", solve_failing)


def test_solver_non_convergence(tmp_path, capsys, monkeypatch):
    _fail_solver_in_step(monkeypatch, 3, RunFailure(
        "AMG-preconditioned CG did not converge: 2000 iterations, relative residual "
        "1.0e-03 > rtol 1.0e-10"))
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 3
    assert "did not converge" in err and "steps 1 to 2 are kept" in err, err
    check_consistent(out, 2, "failed")


def test_internal_error_mid_run_still_writes_summary(tmp_path, capsys, monkeypatch):
    _fail_solver_in_step(monkeypatch, 2, ZeroDivisionError("a bug"))
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 1 and "internal error: ZeroDivisionError" in err
    summary = check_consistent(out, 1, "failed")
    assert "internal error" in summary["message"]


def test_disk_full_while_writing_a_vtu(tmp_path, capsys, monkeypatch):
    import tetcontact.io.results as results

    write_vtu = results.write_vtu

    def full_at_step_3(path, *args, **kwargs):
        if Path(path).name == "source_0003.vtu":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return write_vtu(path, *args, **kwargs)

    monkeypatch.setattr(results, "write_vtu", full_at_step_3)
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 3
    assert "I/O error while writing results after step 2: no space left on the device" in err
    summary = check_consistent(out, 2, "failed")
    assert "no space left" in summary["message"]


def test_io_error_in_history_fsync_rolls_back_the_step(tmp_path, capsys, monkeypatch):
    # the row reached the file but its fsync failed: the step is not complete, so the
    # folder must not show it
    from tetcontact.io.history import HistoryWriter

    append = HistoryWriter.append

    def append_then_fail(self, values):
        if values[0] == 3:
            self._f.write("3,3.0,0,0.0,0.0,0.0,0.0,0.0,0.1\n")  # the row is in the file...
            self._f.flush()
            raise OSError(errno.EIO, os.strerror(errno.EIO))  # ...but fsync failed
        return append(self, values)

    monkeypatch.setattr(HistoryWriter, "append", append_then_fail)
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    monkeypatch.undo()
    assert code == 3 and "I/O error" in err
    check_consistent(out, 2, "failed")


def test_failed_run_can_be_resumed(tmp_path, capsys, monkeypatch):
    # e.g. after freeing disk space: --resume continues from the last good step
    import tetcontact.io.results as results

    write_vtu = results.write_vtu

    def full_once(path, *args, **kwargs):
        if Path(path).name == "source_0002.vtu":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return write_vtu(path, *args, **kwargs)

    case = str(write_case(tmp_path))
    out = str(tmp_path / "out")
    monkeypatch.setattr(results, "write_vtu", full_once)
    assert run_main(["run", case, "-o", out, "--quiet"], capsys)[0] == 3
    monkeypatch.undo()
    assert run_main(["run", case, "-o", out, "--quiet", "--resume"], capsys)[0] == 0
    check_consistent(Path(out), 4, "done")


# --------------------------------------------------------------------------- signals

# ~0.4 s per step (source element size 6 mm), so a signal lands mid-run.
SLOW = (CASE.replace("size = 0.02 }\n\n[source]", "size = 0.012 }\n\n[source]")
        .replace("radius = 0.05, size = 0.02 }", "radius = 0.05, size = 0.006 }")
        .replace("steps = 4", "steps = 10").replace('solver = "superlu"', 'solver = "amg"'))


def start_run(case: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tetcontact.cli", "run", str(case), "-o",
                             str(out), "--quiet", *extra], stderr=subprocess.PIPE, text=True)


def wait_for_rows(proc: subprocess.Popen, out: Path, rows: int, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"run ended before {rows} steps: {proc.stderr.read()}")
        try:
            if len((out / "history.csv").read_text().splitlines()) >= 1 + rows:
                return
        except FileNotFoundError:
            pass
        time.sleep(0.02)
    proc.kill()
    pytest.fail("run too slow")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_cleanly(tmp_path, sig):
    assert SLOW != CASE
    out = tmp_path / "out"
    proc = start_run(write_case(tmp_path, SLOW), out)
    wait_for_rows(proc, out, 1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert_one_error_line(err)
    assert f"interrupted by {sig.name} after step" in err and "--resume" in err
    done = len(history_rows(out))
    assert 1 <= done < 10
    check_consistent(out, done, "interrupted")
