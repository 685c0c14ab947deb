"""No data lost: after ``kill -9`` every file in OUT parses and ``--resume`` gives the
uninterrupted run's numbers bit for bit; two runs of one scenario are identical."""

from __future__ import annotations

import json
import shutil
import signal
from pathlib import Path

import meshio
import numpy as np
import pytest
from reliability_cases import (
    CASE,
    history_rows,
    history_without_timing,
    pvd_files,
    run_main,
    vtu_arrays,
    write_case,
)
from test_faults import INVERTING, SLOW, start_run, wait_for_rows


def assert_same_results(a: Path, b: Path) -> None:
    """history.csv equal except the timing column, every VTU's arrays bitwise equal."""
    assert history_without_timing(a) == history_without_timing(b)
    assert pvd_files(a) == pvd_files(b)
    for name in pvd_files(a):
        x, y = vtu_arrays(a / name), vtu_arrays(b / name)
        assert x.keys() == y.keys()
        for k in x:
            # bytes, so that NaN (e.g. the gap of interior nodes) compares equal to itself
            assert x[k].dtype == y[k].dtype and x[k].shape == y[k].shape, (name, k)
            assert x[k].tobytes() == y[k].tobytes(), (name, k)


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory) -> tuple[Path, Path]:
    """The SLOW scenario run once without interruption (in-process)."""
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    folder = tmp_path_factory.mktemp("reference")
    case = write_case(folder, SLOW)
    run_scenario(load_scenario(case), folder / "out", quiet=True)
    return case, folder / "out"


def test_kill_9_then_resume_equals_uninterrupted(tmp_path, slow_reference):
    _, ref = slow_reference
    case = write_case(tmp_path, SLOW)
    out = tmp_path / "out"
    proc = start_run(case, out)
    wait_for_rows(proc, out, 3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    # every file is complete and readable
    rows = history_rows(out)
    files = pvd_files(out)
    assert 3 <= len(rows) < 10
    assert files[0] == "source_0000.vtu"
    assert len(rows) - 1 <= len(files) - 1 <= len(rows)  # PVD at most one step behind
    for name in [*files, "target.vtu"]:
        assert len(meshio.read(out / name).points) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "running" and summary["last_good_step"] <= len(rows)
    # resume completes and equals the uninterrupted run
    p = start_run(case, out, "--resume")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert json.loads((out / "summary.json").read_text())["status"] == "done"
    assert_same_results(out, ref)


def test_sigint_then_resume_equals_uninterrupted(tmp_path, slow_reference):
    _, ref = slow_reference
    case = write_case(tmp_path, SLOW)
    out = tmp_path / "out"
    proc = start_run(case, out)
    wait_for_rows(proc, out, 2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    p = start_run(case, out, "--resume")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert_same_results(out, ref)


def _interrupt_at(monkeypatch, step: int) -> None:
    """Stop the run (as a signal would) when step ``step`` begins (any formulation)."""
    import tetcontact.stepping.run as run

    begin = run.begin_step

    def begin_or_stop(stepper, k):
        if k == step:
            raise KeyboardInterrupt
        begin(stepper, k)

    monkeypatch.setattr(run, "begin_step", begin_or_stop)


@pytest.mark.parametrize(("formulation", "element"), [("paper", "tet4"), ("paper", "tet10"),
                                                     ("frictionless", "tet4")])
@pytest.mark.parametrize("solver", ["amg", "superlu"])
@pytest.mark.parametrize("stop", [1, 3])
def test_resume_in_process_is_bitwise(tmp_path, capsys, monkeypatch, case_reference, solver,
                                      stop, formulation, element):
    text = (CASE.replace('solver = "superlu"', f'solver = "{solver}"')
            .replace('formulation = "paper"', f'formulation = "{formulation}"')
            .replace('element = "tet4"', f'element = "{element}"'))
    case = str(write_case(tmp_path, text))
    # the uninterrupted run, shared with the other stop and with test_two_runs_are_identical
    ref, out = str(case_reference(text)), str(tmp_path / "out")
    _interrupt_at(monkeypatch, stop)
    assert run_main(["run", case, "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    assert len(history_rows(Path(out))) == stop - 1
    assert run_main(["run", case, "-o", out, "--quiet", "--resume"], capsys)[0] == 0
    assert_same_results(Path(out), Path(ref))


def test_resume_non_translation_trial_is_bitwise(tmp_path, capsys, monkeypatch):
    # two different motions: the trial step is a contact-free solve warm-started from the
    # previous increment, which the saved state must carry
    text = INVERTING.replace("steps = 6", "steps = 2").replace("x = 0.008", "x = 0.002")
    text = text.replace('solver = "superlu"', 'solver = "amg"')
    case = str(write_case(tmp_path, text))
    ref, out = str(tmp_path / "ref"), str(tmp_path / "out")
    assert run_main(["run", case, "-o", ref, "--quiet"], capsys)[0] == 0
    _interrupt_at(monkeypatch, 2)
    assert run_main(["run", case, "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    assert run_main(["run", case, "-o", out, "--quiet", "--resume"], capsys)[0] == 0
    assert_same_results(Path(out), Path(ref))


def test_resume_a_finished_run_says_so(tmp_path, capsys, case_reference):
    # a copy of the session's finished run of CASE (checked to complete where it was made)
    case, out = str(write_case(tmp_path)), str(tmp_path / "out")
    shutil.copytree(case_reference(CASE), out)
    code, err = run_main(["run", case, "-o", out, "--quiet", "--resume"], capsys)
    assert code == 2 and "is already finished (4 of 4 steps); nothing to resume" in err


def test_resume_with_a_changed_scenario_is_refused(tmp_path, capsys, monkeypatch):
    case, out = write_case(tmp_path), str(tmp_path / "out")
    _interrupt_at(monkeypatch, 3)
    assert run_main(["run", str(case), "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    case.write_text(CASE.replace("E = 5.0e7", "E = 6.0e7"))
    code, err = run_main(["run", str(case), "-o", out, "--quiet", "--resume"], capsys)
    assert code == 2
    assert ("the scenario changed since the run in" in err
            and "(source.material.E: 50000000.0 -> 60000000.0)" in err), err
    # a comment is not a change
    case.write_text("# tuned\n" + CASE)
    assert run_main(["run", str(case), "-o", out, "--quiet", "--resume"], capsys)[0] == 0


def test_resume_without_state(tmp_path, capsys):
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(tmp_path / "none"),
                          "--resume", "--quiet"], capsys)
    assert code == 2 and "nothing to resume: no saved state" in err


def test_resume_with_damaged_state(tmp_path, capsys, monkeypatch):
    case, out = str(write_case(tmp_path)), tmp_path / "out"
    _interrupt_at(monkeypatch, 2)
    assert run_main(["run", case, "-o", str(out), "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    state = out / ".state" / "state.npz"
    state.write_bytes(state.read_bytes()[:100])
    code, err = run_main(["run", case, "-o", str(out), "--quiet", "--resume"], capsys)
    assert code == 2 and "is unreadable" in err and "--overwrite" in err


def test_resume_and_overwrite_together_are_refused(tmp_path, capsys):
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(tmp_path / "o"),
                          "--resume", "--overwrite"], capsys)
    assert code == 2 and "contradict" in err


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
@pytest.mark.parametrize("solver", ["amg", "superlu"])
def test_two_runs_are_identical(tmp_path, capsys, case_reference, solver, formulation):
    text = (CASE.replace('solver = "superlu"', f'solver = "{solver}"')
            .replace('formulation = "paper"', f'formulation = "{formulation}"'))
    case = str(write_case(tmp_path, text))
    # a: the session's run of this scenario (made after np.random.seed(1), maybe by
    # another test, earlier in this process); b: a run here with another seed
    a, b = case_reference(text), tmp_path / "b"
    np.random.seed(2)  # noqa: NPY002 - the global generator's state must not matter
    assert run_main(["run", case, "-o", str(b), "--quiet"], capsys)[0] == 0
    assert_same_results(a, b)
    assert any(float(r[2]) > 0 for r in history_rows(a))  # contact happened


def test_two_runs_in_subprocesses_are_identical(tmp_path, slow_reference):
    # a fresh interpreter has a differently seeded global generator (pyamg draws from it)
    case, ref = slow_reference
    out = tmp_path / "out"
    p = start_run(case, out)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert_same_results(out, ref)


@pytest.mark.slow  # ~10 s; the single kill -9 test above covers the default run
def test_killed_twice_then_resumed_equals_uninterrupted(tmp_path, slow_reference):
    # a resumed run can itself be killed and resumed
    _, ref = slow_reference
    case = write_case(tmp_path, SLOW)
    out = tmp_path / "out"
    for extra, rows in (((), 2), (("--resume",), 5)):
        proc = start_run(case, out, *extra)
        wait_for_rows(proc, out, rows)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        for name in pvd_files(out):
            meshio.read(out / name)
        history_rows(out)
    p = start_run(case, out, "--resume")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert_same_results(out, ref)


def _interrupted_run_on_a_mesh_file(tmp_path, capsys, monkeypatch):
    """A run whose target is read from ``ball.msh``, interrupted after step 2."""
    from reliability_cases import TARGET_SHAPE

    from tetcontact.mesh.generate import generate_sphere, write_msh

    write_msh(generate_sphere((0.0, 0.0, 0.0), 0.05, 0.02), tmp_path / "ball.msh")
    case = write_case(tmp_path, CASE.replace(TARGET_SHAPE, 'mesh = { file = "ball.msh" }'))
    out = str(tmp_path / "out")
    _interrupt_at(monkeypatch, 2)
    assert run_main(["run", str(case), "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    return case, out


def test_resume_with_a_changed_mesh_file_is_refused(tmp_path, capsys, monkeypatch):
    from tetcontact.mesh.generate import generate_sphere, write_msh

    case, out = _interrupted_run_on_a_mesh_file(tmp_path, capsys, monkeypatch)
    write_msh(generate_sphere((0.0, 0.0, 0.0), 0.05, 0.025), tmp_path / "ball.msh")
    code, err = run_main(["run", str(case), "-o", out, "--quiet", "--resume"], capsys)
    assert code == 2
    assert "(the mesh file named by target.mesh.file changed)" in err, err


def test_resume_with_a_deleted_mesh_file_says_it_is_missing(tmp_path, capsys, monkeypatch):
    # was "(the mesh file named by target.mesh.file changed)" for a file that is gone
    case, out = _interrupted_run_on_a_mesh_file(tmp_path, capsys, monkeypatch)
    (tmp_path / "ball.msh").unlink()
    code, err = run_main(["run", str(case), "-o", out, "--quiet", "--resume"], capsys)
    assert code == 2
    assert "(the mesh file named by target.mesh.file is missing)" in err, err


def test_resume_with_another_solver_is_refused(tmp_path, capsys, monkeypatch):
    # --solver overrides run.solver; resumed with another one, the run went on silently
    # with other arithmetic (no longer the uninterrupted run bit for bit)
    case = write_case(tmp_path)  # run.solver = "superlu"
    out = str(tmp_path / "out")
    _interrupt_at(monkeypatch, 2)
    assert run_main(["run", str(case), "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    code, err = run_main(["run", str(case), "-o", out, "--quiet", "--resume", "--solver",
                          "amg"], capsys)
    assert code == 2
    assert "'superlu' -> 'amg'" in err and "resuming would mix two scenarios" in err, err
    assert run_main(["run", str(case), "-o", out, "--quiet", "--resume", "--solver",
                     "superlu"], capsys)[0] == 0
