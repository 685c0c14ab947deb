"""Resume checks its inputs: the meshes actually used, the files of the completed steps,
and the records (history.csv, results.pvd) that the small saved state points to."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from reliability_cases import CASE, check_consistent, history_rows, run_main, write_case
from test_resume import _interrupt_at, assert_same_results

from tetcontact.io.msh import read_msh
from tetcontact.stepping.base import STATE_FORMAT


def _interrupted(tmp_path: Path, capsys, monkeypatch, stop: int, text: str = CASE
                 ) -> tuple[str, Path]:
    """(case, OUT stopped when step ``stop`` began), run here (for a test that needs its
    own mesh cache; the others damage a copy of a shared run, ``interrupted_copy``)."""
    case = str(write_case(tmp_path, text))
    out = tmp_path / "out"
    _interrupt_at(monkeypatch, stop)
    assert run_main(["run", case, "-o", str(out), "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    return case, out


def _resume(case: str, out: Path, capsys) -> tuple[int, str]:
    return run_main(["run", case, "-o", str(out), "--quiet", "--resume"], capsys)


# --------------------------------------------------------------------------- meshes


@pytest.mark.parametrize("body", ["target", "source"])
def test_resume_refuses_a_replaced_generated_mesh(tmp_path, capsys, monkeypatch, body):
    # a generated mesh in the cache replaced between the run and its resume: the target
    # would silently change the physics, the source the meaning of the saved arrays
    from tetcontact.mesh.generate import generate_sphere, write_msh

    cache = tmp_path / "cache"
    monkeypatch.setenv("TETCONTACT_CACHE", str(cache))
    case, out = _interrupted(tmp_path, capsys, monkeypatch, 3)
    monkeypatch.setenv("TETCONTACT_CACHE", str(cache))  # undo() dropped it
    center = (0.101, 0.0, 0.0) if body == "source" else (0.0, 0.0, 0.0)
    cached = [p for p in cache.glob("sphere-*.msh")
              if np.allclose(read_msh(p).points.mean(axis=0), center, atol=5e-3)]
    assert len(cached) == 1
    write_msh(generate_sphere(center, 0.05, 0.015), cached[0])
    code, err = _resume(case, out, capsys)
    assert code == 2, err
    assert f"the {body} mesh differs from the one the run in {out} started with" in err
    assert "nodes" in err and "then" in err and err.endswith(f"(case.toml, {body}.mesh)"), err


# --------------------------------------------------------------------------- files


def test_resume_rewrites_deleted_files_of_step_0(interrupted_copy, case_reference, capsys):
    case, out = interrupted_copy(CASE, 3)
    ref = case_reference(CASE)
    (out / "target.vtu").unlink()
    (out / "source_0000.vtu").unlink()
    code, err = _resume(case, out, capsys)
    assert code == 0, err
    assert "tetcontact: note: target.vtu was missing" in err and "rewritten" in err
    check_consistent(out, 4, "done")
    assert_same_results(out, ref)
    assert (out / "target.vtu").read_bytes() == (ref / "target.vtu").read_bytes()
    assert (out / "source_0000.vtu").read_bytes() == (ref / "source_0000.vtu").read_bytes()


def test_resume_refuses_a_deleted_vtu_of_a_completed_step(interrupted_copy, capsys):
    case, out = interrupted_copy(CASE, 4)
    (out / "source_0002.vtu").unlink()
    code, err = _resume(case, out, capsys)
    assert code == 2
    assert (f"cannot resume: source_0002.vtu of the completed steps is missing from {out} "
            "and only the last step's state is saved; start again with --overwrite "
            "(case.toml)") in err, err
    assert len(history_rows(out)) == 3  # nothing was touched


def test_resume_rebuilds_a_deleted_pvd(interrupted_copy, case_reference, capsys):
    case, out = interrupted_copy(CASE, 4)
    ref = case_reference(CASE)
    (out / "results.pvd").unlink()
    code, err = _resume(case, out, capsys)
    assert code == 0, err
    check_consistent(out, 4, "done")
    assert_same_results(out, ref)


def test_resume_refuses_a_deleted_pvd_and_vtu(interrupted_copy, capsys):
    case, out = interrupted_copy(CASE, 4)
    (out / "results.pvd").unlink()
    (out / "source_0002.vtu").unlink()
    code, err = _resume(case, out, capsys)
    assert code == 2 and "results.pvd in" in err and "cannot be rebuilt" in err, err


# --------------------------------------------------------------------------- history.csv


@pytest.mark.parametrize("damage", ["deleted", "truncated", "edited"])
def test_resume_refuses_a_damaged_history(interrupted_copy, capsys, damage):
    # the rows live only in history.csv (the state holds its digest): a resume on a
    # changed file would report a final force the run never computed
    case, out = interrupted_copy(CASE, 4)
    path = out / "history.csv"
    lines = path.read_text().splitlines(keepends=True)
    if damage == "deleted":
        path.unlink()
        words = "history.csv is missing from"
    elif damage == "truncated":
        path.write_text("".join(lines[:-1]))
        words = "has 2 complete rows, the saved state 3"
    else:
        path.write_text("".join(lines[:-1]) + lines[-1].replace(",", ",1", 1))
        words = "differs from what the run wrote up to step 3"
    code, err = _resume(case, out, capsys)
    assert code == 2 and "cannot resume: " in err and words in err, err
    assert "--overwrite" in err


def test_resume_drops_a_row_written_after_the_last_state(interrupted_copy, case_reference,
                                                         capsys):
    # kill -9 between the history row and the state: the row is one ahead
    case, out = interrupted_copy(CASE, 3)
    ref = case_reference(CASE)
    with open(out / "history.csv", "a") as f:
        f.write("3,3.0,0,0.0,0.0,0.0,0.0,0.0,0.1\n")
    assert _resume(case, out, capsys)[0] == 0
    assert_same_results(out, ref)


# --------------------------------------------------------------------------- state size

# a 24-tet box moving 1 um per step, far from the target: many small steps
SMALL_STEPS = """\
[run]
formulation = "paper"
dt = 1.0
steps = {steps}
solver = "superlu"

[target]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.05 }

[source]
mesh = { shape = "box", lower = [0.06, -0.005, -0.005], upper = [0.07, 0.005, 0.005], size = 0.01 }
material = { E = 5.0e7, nu = 0.3 }

[[source.boundary]]
select = { group = "xmax" }
velocity = { x = -1.0e-6, y = 0.0, z = 0.0 }
"""


def test_saved_state_does_not_grow_with_the_steps(tmp_path, capsys):
    # the state is rewritten and fsynced after every step: if it held the history rows
    # or the PVD entries, 3000 small steps would spend most of their time writing it
    size = {}
    for steps in (3, 60):
        case = write_case(tmp_path, SMALL_STEPS.replace("{steps}", str(steps)), f"s{steps}.toml")
        out = tmp_path / f"out{steps}"
        assert run_main(["run", str(case), "-o", str(out), "--quiet"], capsys)[0] == 0
        size[steps] = (out / ".state" / "state.npz").stat().st_size
    # the same but for the digits of the timings (a few bytes); 57 rows would be ~10 kB
    assert abs(size[60] - size[3]) < 100, size


# --------------------------------------------------------------------------- state format


def _as_format_3(out: Path) -> None:
    """Rewrite OUT's saved state as tetcontact wrote it in state format 3: the stepper's
    counters packed into one array by position, the metadata's version 3."""
    import json

    path = out / ".state" / "state.npz"
    with np.load(path, allow_pickle=False) as z:
        e = {k: z[k] for k in z.files}
    meta = json.loads(str(e["__meta__"][()]))
    meta["version"] = 3
    old = {k.removeprefix("array."): v for k, v in e.items() if k.startswith("array.")}
    old["counters"] = np.array([int(e["step"]), int(e["counter.substeps_total"]),
                                int(e["counter.contact_iterations_total"])])
    old["time"] = np.array([float(e["time"])])
    np.savez(path, **old, __meta__=np.array(json.dumps(meta)))


def test_resume_refuses_a_state_of_another_format(interrupted_copy, capsys):
    case, out = interrupted_copy(CASE, 3)
    _as_format_3(out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    code, err = _resume(case, out, capsys)
    assert code == 2
    assert err.endswith(f"the saved state in {out} was written by state format 3; this "
                        f"tetcontact reads format {STATE_FORMAT}; start again with --overwrite "
                        "(case.toml)"), err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
