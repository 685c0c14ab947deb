"""The output folder is guarded: one run at a time (a lock), ``--overwrite`` deletes only
what tetcontact wrote (a manifest), and leftover temporaries of a hard kill are removed."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from reliability_cases import (
    CASE,
    assert_one_error_line,
    check_consistent,
    history_rows,
    run_cli,
    run_main,
    write_case,
)
from test_faults import SLOW, start_run, wait_for_rows

from tetcontact.errors import InputError
from tetcontact.io.lock import LOCK_NAME, OutputLock
from tetcontact.io.manifest import MANIFEST_FILE, read_manifest

# a user's files in every folder a run writes into, and beside them
USER_FILES = {
    "notes.txt": "mine",
    "source_final.vtu": "my own VTU",
    ".hidden": "dot file",
    ".user.abcdefgh.json": "looks like a temporary, but not of a tetcontact file",
    "figures/fig.svg": "<svg/>",
    "figures/.keep.png": "dot file in figures",
    ".state/x": "user data in .state",
    "mine/a.txt": "a folder of my own",
}


def _place_user_files(out: Path) -> None:
    for rel, text in USER_FILES.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)


def _assert_user_files_intact(out: Path) -> None:
    for rel, text in USER_FILES.items():
        assert (out / rel).read_text() == text, rel


def _check_consistent_beside_user_files(out: Path, steps_done: int, status: str) -> None:
    # check_consistent compares every source_*.vtu on disk with the PVD: the user's
    # source_final.vtu is moved aside for it
    mine = (out / "source_final.vtu").read_bytes()
    (out / "source_final.vtu").unlink()
    check_consistent(out, steps_done, status)
    (out / "source_final.vtu").write_bytes(mine)


def _dead_pid() -> int:
    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                       capture_output=True, text=True, check=True)
    return int(p.stdout)


# --------------------------------------------------------------------------- the lock


def test_a_second_run_on_a_busy_folder_is_refused(tmp_path):
    # two processes on one OUT: the second one (whatever its flags) is refused with the
    # first one's process id, and the first goes on undisturbed (stopped here by SIGINT,
    # its steps all kept)
    # 500 steps of 1/50 of the motion: the run stays busy (and valid: the full motion of
    # 500 steps would invert elements by step 20) until it is stopped
    long = SLOW.replace("steps = 10", "steps = 500").replace("dt = 1.0", "dt = 0.02")
    assert long.count("dt = 0.02") == 1
    case = write_case(tmp_path, long)
    out = tmp_path / "out"
    first = start_run(case, out)
    wait_for_rows(first, out, 1)
    for extra in ([], ["--overwrite"], ["--resume"]):
        second = run_cli(["run", str(case), "-o", str(out), "--quiet", *extra], timeout=120)
        assert second.returncode == 2, (extra, second.stderr)
        assert_one_error_line(second.stderr)
        assert f"another tetcontact run (process {first.pid}) is writing to this output " \
               "folder" in second.stderr, second.stderr
    assert first.poll() is None  # still running
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    check_consistent(out, len(history_rows(out)), "interrupted")
    assert not (out / LOCK_NAME).exists()  # released at the end


def test_a_lock_held_in_this_process_is_respected(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    lock = OutputLock(out)
    try:
        code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet",
                              "--overwrite"], capsys)
    finally:
        lock.release()
    assert code == 2 and f"(process {os.getpid()})" in err and err.endswith(f"({out})")
    assert run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"],
                    capsys)[0] == 0


def test_a_stale_lock_is_taken_over_with_a_note(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    pid = _dead_pid()
    (out / LOCK_NAME).write_text(f"{pid}\n")  # a run killed with kill -9
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 0, err
    assert f"tetcontact: note: took over the lock of {out}: process {pid}" in err
    check_consistent(out, 4, "done")
    assert not (out / LOCK_NAME).exists()


@pytest.mark.parametrize("kind", ["symlink", "fifo", "directory"])
def test_a_lock_file_that_is_not_a_regular_file_is_refused(tmp_path, kind):
    # a symlink had the run's process id written into its target (a user's file); a
    # FIFO gave "internal error: OSError: [Errno 22] Invalid argument"
    out = tmp_path / "out"
    out.mkdir()
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    lock = out / LOCK_NAME
    if kind == "symlink":
        lock.symlink_to(precious)
    elif kind == "fifo":
        os.mkfifo(lock)
    else:
        lock.mkdir()
    with pytest.raises(InputError) as exc:
        OutputLock(out)
    msg = str(exc.value)
    assert f"the lock file {LOCK_NAME} in the output folder is" in msg
    assert msg.endswith(f"({lock})")
    assert precious.read_text() == "keep me\n"


def test_the_lock_is_released_after_an_input_error(tmp_path, capsys):
    out = tmp_path / "out"
    bad = write_case(tmp_path, CASE.replace("center = [0.101,", "center = [0.09,"), "bad.toml")
    assert run_main(["run", str(bad), "-o", str(out), "--quiet"], capsys)[0] == 2
    assert not (out / LOCK_NAME).exists()
    assert run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"],
                    capsys)[0] == 0


# --------------------------------------------------------------------------- --overwrite


def test_overwrite_deletes_only_what_tetcontact_wrote(tmp_path, capsys):
    out = tmp_path / "out"
    longer = CASE.replace("steps = 4", "steps = 6").replace("snapshots = [2.0]",
                                                            "snapshots = [2.0, 5.0]")
    assert run_main(["run", str(write_case(tmp_path, longer)), "-o", str(out), "--quiet"],
                    capsys)[0] == 0
    assert (out / "source_0006.vtu").is_file() and (out / "figures/state_t005.png").is_file()
    _place_user_files(out)
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet",
                          "--overwrite"], capsys)
    assert code == 0, err
    _assert_user_files_intact(out)
    _check_consistent_beside_user_files(out, 4, "done")  # the new run's only: 5, 6 gone
    assert not (out / "source_0005.vtu").exists()
    assert not (out / "figures/state_t005.png").exists()  # the old run's snapshot
    assert (out / "figures/state_t002.png").is_file()
    # and the manifest lists exactly the new run's files
    listed = read_manifest(out)
    assert listed is not None and "source_0005.vtu" not in listed
    assert {"history.csv", "summary.json", ".state/state.npz", "source_0004.vtu",
            "figures/force.png"} <= listed
    assert not any(rel in listed for rel in USER_FILES)


def test_overwrite_without_a_manifest_refuses_a_folder_with_user_files(tmp_path, capsys,
                                                                      case_reference):
    out = tmp_path / "out"
    case = str(write_case(tmp_path))
    shutil.copytree(case_reference(CASE), out)  # a finished run of CASE
    (out / MANIFEST_FILE).unlink()  # as an older version left it
    _place_user_files(out)
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    code, err = run_main(["run", case, "-o", str(out), "--quiet", "--overwrite"], capsys)
    assert code == 2
    assert "--overwrite refused: the output directory has no tetcontact manifest and holds " \
           "files tetcontact did not write" in err and err.endswith(f"({out})"), err
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before
    _assert_user_files_intact(out)


def test_overwrite_without_a_manifest_clears_a_folder_of_own_files(tmp_path, capsys):
    out = tmp_path / "out"
    case = str(write_case(tmp_path))
    longer = write_case(tmp_path, CASE.replace("steps = 4", "steps = 6"), "longer.toml")
    assert run_main(["run", str(longer), "-o", str(out), "--quiet"], capsys)[0] == 0
    (out / MANIFEST_FILE).unlink()
    code, err = run_main(["run", case, "-o", str(out), "--quiet", "--overwrite"], capsys)
    assert code == 0, err
    check_consistent(out, 4, "done")
    assert not (out / "source_0006.vtu").exists()


def test_an_empty_folder_or_only_a_stale_lock_counts_as_empty(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{_dead_pid()}\n")
    assert run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"],
                    capsys)[0] == 0


# --------------------------------------------------------------------------- temporaries

TEMPORARIES = [".summary.k2j_x9ab.json", ".source_0003.abcdefgh.vtu", ".results.a1b2c3d4.pvd",
               ".history.zz_zz_zz.csv", ".target.00000000.vtu", "figures/.state_t002.q1w2e3r4.png",
               "figures/.force.abcdefgh.png", ".state/.state.abcdefgh.npz",
               ".state/.manifest.abcdefgh.txt", ".write-test"]


def _place_temporaries(out: Path) -> None:
    for rel in TEMPORARIES:
        (out / rel).write_text("half-written by a killed run")


def _assert_no_temporaries(out: Path) -> None:
    left = [rel for rel in TEMPORARIES if (out / rel).exists()]
    assert not left, left


def test_temporaries_of_a_killed_run_are_removed_on_resume(capsys, interrupted_copy):
    case, out = interrupted_copy(CASE, 3)  # a run of CASE stopped when step 3 began
    _place_temporaries(out)
    _place_user_files(out)
    assert run_main(["run", case, "-o", str(out), "--quiet", "--resume"], capsys)[0] == 0
    _assert_no_temporaries(out)
    _assert_user_files_intact(out)
    _check_consistent_beside_user_files(out, 4, "done")


def test_temporaries_are_removed_by_overwrite_and_by_refused_runs(tmp_path, capsys,
                                                                 case_reference):
    case, out = str(write_case(tmp_path)), tmp_path / "out"
    shutil.copytree(case_reference(CASE), out)  # a finished run of CASE
    _place_temporaries(out)
    # a finished run: resume is refused, but the leftovers of a kill are gone
    code, err = run_main(["run", case, "-o", str(out), "--quiet", "--resume"], capsys)
    assert code == 2 and "already finished" in err
    _assert_no_temporaries(out)
    # a plain run on the folder is refused (not empty), and also removes them
    _place_temporaries(out)
    code, err = run_main(["run", case, "-o", str(out), "--quiet"], capsys)
    assert code == 2 and "not empty" in err
    _assert_no_temporaries(out)
    _place_temporaries(out)
    _place_user_files(out)
    assert run_main(["run", case, "-o", str(out), "--quiet", "--overwrite"], capsys)[0] == 0
    _assert_no_temporaries(out)
    _assert_user_files_intact(out)
    assert json.loads((out / "summary.json").read_text())["status"] == "done"


def test_manifest_reading_ignores_a_torn_line_and_foreign_paths(tmp_path):
    (tmp_path / ".state").mkdir()
    (tmp_path / MANIFEST_FILE).write_text(
        "# header\nsummary.json\nfigures/force.png\n../outside.txt\n/etc/passwd\n"
        "mine/a.txt\nfigures/../../x\n.state/state.npz\nsource_00")  # torn last line
    assert read_manifest(tmp_path) == {"summary.json", "figures/force.png", ".state/state.npz"}
