"""The [[bodies]] / [[contact]] form: parsed like [source]/[target], refused beyond what the
run supports, and run with bitwise the same results, named by body."""

from __future__ import annotations

import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

RUN = textwrap.dedent("""
    [run]
    formulation = "paper"
    dt = 1.0
    steps = 2
    snapshots = [2.0]
""")
TARGET_MESH = ('{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, '
               'size = 0.012 }')
SOURCE_MESH = ('{ shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, '
               'size = 0.013 }')
BOUNDARY = textwrap.dedent("""
    select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], normal = [1, 0, 0] } }
    velocity = { x = -0.0015, y = 0.0, z = 0.0 }
""")
OLD = RUN + textwrap.dedent(f"""
    [target]
    mesh = {TARGET_MESH}

    [source]
    mesh = {SOURCE_MESH}
    material = {{ E = 5.0e7, nu = 0.45 }}

    [[source.boundary]]""") + BOUNDARY
NEW = RUN + textwrap.dedent(f"""
    [[bodies]]
    name = "ball1"
    kind = "rigid"
    mesh = {TARGET_MESH}

    [[bodies]]
    name = "ball2"
    kind = "deformable"
    mesh = {SOURCE_MESH}
    material = {{ E = 5.0e7, nu = 0.45 }}

    [[bodies.boundary]]""") + BOUNDARY + textwrap.dedent("""
    [[contact]]
    pair = ["ball2", "ball1"]
""")


def _write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _load(tmp_path: Path, text: str):
    return load_scenario(_write(tmp_path, text))


def test_bodies_form_is_the_source_target_form(tmp_path):
    old, new = _load(tmp_path, OLD), _load(tmp_path, NEW)
    assert new.run == old.run and new.target == old.target
    assert (new.source.mesh, new.source.E, new.source.nu, new.source.element) == (
        old.source.mesh, old.source.E, old.source.nu, old.source.element)
    assert [b.select for b in new.source.boundary] == [b.select for b in old.source.boundary]
    assert new.source.boundary[0].key == "bodies[1].boundary[0]"
    assert old.source.boundary[0].key == "source.boundary[0]"
    assert [(b.name, b.kind, b.key) for b in new.bodies] == [
        ("ball1", "rigid", "bodies[0]"), ("ball2", "deformable", "bodies[1]")]
    assert [(b.name, b.kind, b.key) for b in old.bodies] == [
        ("target", "rigid", "target"), ("source", "deformable", "source")]
    assert new.contacts[0].pair == ("ball2", "ball1")
    assert old.contacts[0].pair == ("source", "target")


def test_contact_takes_the_formulation_options(tmp_path):
    text = NEW.replace('formulation = "paper"\n', "").replace(
        'pair = ["ball2", "ball1"]', 'pair = ["ball1", "ball2"]\nformulation = "frictionless"\n'
        "max_active_set_iterations = 7")
    sc = _load(tmp_path, text)
    assert sc.run.formulation == "frictionless" and sc.run.max_active_set_iterations == 7
    assert sc.contacts[0].formulation == "frictionless"
    assert sc.contacts[0].pair == ("ball2", "ball1")  # (deformable, rigid) whatever the order


# as a new user would write it first: the second body made deformable, nothing else
TWO_DEFORMABLE = NEW.replace('kind = "rigid"', 'kind = "deformable"\nmaterial = { E = 1e9, '
                             'nu = 0.3 }')
THIRD = textwrap.dedent(f"""
    [[bodies]]
    name = "floor"
    kind = "rigid"
    mesh = {TARGET_MESH.replace("0.0, 0.0, 0.0]", "0.0, 0.0, -0.2]")}
""")


@pytest.mark.parametrize(("text", "key", "words"), [
    (TWO_DEFORMABLE, "bodies", "2 bodies (2 deformable and 0 rigid): the node-to-surface "
     "formulations (paper, frictionless, coulomb) run exactly one deformable body against "
     "one rigid body (held, moving or load-controlled)"),
    (NEW.replace("[[contact]]", THIRD + "\n[[contact]]"), "bodies",
     "3 bodies (1 deformable and 2 rigid): the node-to-surface formulations"),
    (NEW.replace('kind = "rigid"', 'kind = "rigid"\nmotion = { velocity = { y = 0.001 } }'),
     "bodies[0].motion.velocity", "a moving rigid body (velocity [0.0, 0.001, 0.0] m/s)"),
    # a velocity table, as a deformable body's boundary takes: read as such, then refused
    # as any moving rigid body
    (NEW.replace('kind = "rigid"', 'kind = "rigid"\nmotion = { velocity = { y = [[0.0, 0.0], '
                 '[1.0, 0.001]] } }'),
     "bodies[0].motion.velocity", "a moving rigid body (velocity table y = [[0.0, 0.0], "
     "[1.0, 0.001]] [s, m/s])"),
    (NEW.replace('kind = "rigid"', 'kind = "rigid"\nmotion = { velocity = { y = [[1.0, 0.0]] '
                 '} }'), "bodies[0].motion.velocity.y[0]", "the table must start at time 0"),
    (NEW + '\n[[contact]]\npair = ["ball2", "ball1"]\n', "contact[1].pair",
     "the pair of 'ball2' and 'ball1' is given twice"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball2", "ball3"]'), "contact[0].pair",
     "unknown body 'ball3'; the bodies are ball1, ball2"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball2", "ball2"]'), "contact[0].pair",
     "cannot be in contact with itself"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = "ball2"'), "contact[0].pair",
     "expected an array of two body names"),
    (NEW.replace('name = "ball1"', 'name = "ball2"'), "bodies[1].name",
     "body name 'ball2' is given twice"),
    (NEW.replace('name = "ball1"', 'name = "ball 1"'), "bodies[0].name", "invalid body name"),
    (NEW.replace('name = "ball1"', 'name = "ball_0001"'), "bodies[0].name",
     "not ending in '_' and digits"),
    (NEW.replace('kind = "rigid"', 'kind = "rigid"\nmaterial = { E = 1e9, nu = 0.3 }'),
     "bodies[0].material", "a rigid body takes no 'material'"),
    (NEW.replace('kind = "rigid"', 'kind = "soft"'), "bodies[0].kind", "unknown value 'soft'"),
    (NEW.replace('kind = "rigid"\n', ""), "bodies[0].kind", "missing required key 'kind'"),
    (NEW.replace("E = 5.0e7", "E = -1.0"), "bodies[1].material.E",
     "Young's modulus must be > 0 Pa"),
    (NEW.replace("size = 0.013", "sise = 0.013"), "bodies[1].mesh.sise", "unknown key 'sise'"),
    (NEW.split("[[bodies.boundary]]")[0] + '[[contact]]\npair = ["ball2", "ball1"]\n',
     "bodies[1].boundary", "body 'ball2' has no prescribed motion"),
    (NEW.split("[[contact]]")[0], "contact", "missing required key 'contact'"),
    (NEW + OLD.split("[source]")[0].split("[target]")[1].join(["[target]", ""]), "target",
     "[target] and [[bodies]] are two forms of the same thing"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball2", "ball1"]\nformulation = '
                 '"paper"'), "contact[0].formulation", "given in [run] and in [[contact]]"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball2", "ball1"]\nfriction = 0.3'),
     "contact[0].friction", "formulation 'paper' takes no friction coefficient"),
    (NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball2", "ball1"]\nfriction = -0.3'),
     "contact[0].friction", "must be between 0 and 10"),
])
def test_bad_bodies_are_one_line_naming_the_key(tmp_path, text, key, words):
    with pytest.raises(InputError) as e:
        _load(tmp_path, text)
    msg = str(e.value)
    assert "\n" not in msg and words in msg, msg
    assert msg.endswith(f"(case.toml, {key})"), msg


def test_a_rigid_body_with_a_zero_velocity_table_is_fixed(tmp_path):
    """A rigid body's velocity table that is zero at all times is read as no motion (as
    ``velocity = { y = 0.0 }``): the same scenario as without ``motion``."""
    plain = _load(tmp_path, NEW)
    zero = _load(tmp_path, NEW.replace(
        'kind = "rigid"', 'kind = "rigid"\nmotion = { velocity = { x = [[0.0, 0.0], [2.0, 0.0]],'
        ' z = 0.0 } }'))
    assert zero.target == plain.target and zero.source == plain.source


def _arrays(path: Path) -> dict[str, bytes]:
    m = meshio.read(path)
    out = {"points": m.points.tobytes(), "cells": m.cells[0].data.tobytes()}
    out.update({f"p.{k}": v.tobytes() for k, v in m.point_data.items()})
    out.update({f"c.{k}": v[0].tobytes() for k, v in m.cell_data.items()})
    return out


def _history_without_time(out: Path) -> list[list[str]]:
    rows = [line.split(",") for line in (out / "history.csv").read_text().splitlines()]
    keep = [i for i, c in enumerate(rows[0]) if c != "solve_seconds"]
    return [[r[i] for i in keep] for r in rows]


def test_bodies_run_equals_source_target_run_bitwise_named_by_body(tmp_path):
    old_out, new_out = tmp_path / "old", tmp_path / "new"
    run_scenario(load_scenario(_write(tmp_path, OLD, "old.toml")), old_out, quiet=True)
    run_scenario(load_scenario(_write(tmp_path, NEW, "new.toml")), new_out, quiet=True)
    header = ("step,time,contact_nodes,force_x,force_y,force_z,max_penetration,contact_area,"
              "contact_penetration,tensile_ratio,cone_violation,stick_slip,residual_ratio,"
              "solve_seconds")
    assert (old_out / "history.csv").read_text().splitlines()[0] == header
    # the [[bodies]] form names the pair's columns by the pair as written ("ball2-ball1"),
    # keeps the run's (residual_ratio, solve_seconds) and adds the rigid body's columns
    # (its placement, force and moment)
    pair_columns = header.split(",")[2:-2]
    rigid = ",".join(f"ball1_{c}" for c in ("ux", "uy", "uz", "rx", "ry", "rz", "fx", "fy",
                                            "fz", "mx", "my", "mz"))
    assert (new_out / "history.csv").read_text().splitlines()[0] == ",".join(
        ["step", "time", *(f"ball2-ball1_{c}" for c in pair_columns), "residual_ratio",
         "solve_seconds", rigid])
    # the same rows (the columns in the same order; the header is checked above)
    assert _history_without_time(old_out)[1:] == [r[:13] for r in
                                                 _history_without_time(new_out)[1:]]
    old_files = sorted(p.name for p in old_out.glob("*.vtu"))
    assert old_files == ["source_0000.vtu", "source_0001.vtu", "source_0002.vtu", "target.vtu"]
    assert sorted(p.name for p in new_out.glob("*.vtu")) == [
        "ball1.vtu", "ball2_0000.vtu", "ball2_0001.vtu", "ball2_0002.vtu"]
    for k in range(3):
        assert _arrays(old_out / f"source_{k:04d}.vtu") == _arrays(new_out / f"ball2_{k:04d}.vtu")
    assert _arrays(old_out / "target.vtu") == _arrays(new_out / "ball1.vtu")
    sets = list(ET.parse(new_out / "results.pvd").getroot().iter("DataSet"))
    assert {(d.get("part"), d.get("name"), d.get("file")) for d in sets} == {
        ("0", "ball2", f"ball2_{k:04d}.vtu") for k in range(3)} | {("1", "ball1", "ball1.vtu")}
    old_sets = list(ET.parse(old_out / "results.pvd").getroot().iter("DataSet"))
    assert {d.get("name") for d in old_sets} == {"source", "target"}
    res = read_results(new_out)
    assert res.target_file == new_out / "ball1.vtu"
    assert [f.name for f in res.files] == [f"ball2_{k:04d}.vtu" for k in range(3)]
    assert res.summary["status"] == "done"
    assert res.pairs == ("ball2-ball1",) and read_results(old_out).pairs == ()
    force_x = res.history["ball2-ball1_force_x"]
    assert np.array_equal(force_x, read_results(old_out).history["force_x"])
    assert np.array_equal(res.history["ball1_fx"], -force_x)
    assert not np.any(res.history["ball1_uz"])
    assert (new_out / "figures" / "state_t002.png").is_file()


def test_bodies_run_interrupted_then_resumed_equals_uninterrupted(tmp_path, stop_before_step):
    """An interrupted [[bodies]] run resumes from its BODY_NNNN.vtu series, bit for bit."""
    from tetcontact.stepping.run import Interrupted

    case = _write(tmp_path, NEW.replace("steps = 2", "steps = 3"), "new.toml")
    full, cut = tmp_path / "full", tmp_path / "cut"
    run_scenario(load_scenario(case), full, quiet=True)
    restore = stop_before_step(3)
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(case), cut, quiet=True)
    assert not (cut / "ball2_0003.vtu").exists()
    restore()
    (cut / "results.pvd").unlink()  # rebuilt from the ball2_NNNN.vtu files on disk
    run_scenario(load_scenario(case), cut, quiet=True, resume=True)
    assert _history_without_time(cut) == _history_without_time(full)
    for k in range(4):
        assert _arrays(cut / f"ball2_{k:04d}.vtu") == _arrays(full / f"ball2_{k:04d}.vtu")
    assert (cut / "results.pvd").read_bytes() == (full / "results.pvd").read_bytes()


def test_pair_columns_follow_the_pair_as_written_rigid_first(tmp_path):
    """PAIR is [[contact]].pair joined by "-" in its written order, also when the rigid
    body is written first; the force columns stay the force on the deformable body."""
    text = NEW.replace('pair = ["ball2", "ball1"]', 'pair = ["ball1", "ball2"]').replace(
        "steps = 2", "steps = 1").replace("snapshots = [2.0]", "snapshots = []")
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, text)), out, quiet=True)
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["step", "time", "ball1-ball2_contact_nodes", "ball1-ball2_force_x"]
    assert header[11:14] == ["ball1-ball2_stick_slip", "residual_ratio", "solve_seconds"]
    res = read_results(out)
    assert res.pairs == ("ball1-ball2",)
    assert res.history["ball1-ball2_contact_nodes"].dtype == np.int64
    assert np.array_equal(res.history["ball1_fx"], -res.history["ball1-ball2_force_x"])


def test_resume_of_a_run_with_the_older_columns_continues_under_the_pairs(
        tmp_path, monkeypatch, stop_before_step):
    """A [[bodies]] run written with the unprefixed columns (before they were the pair's)
    is continued: its rows rewritten under the pair's names, the file then the one an
    uninterrupted run writes (but the solve times); another header is refused."""
    import tetcontact.stepping.target_problem as target_problem
    from tetcontact.io.history import HISTORY_HEADER, target_pair_header
    from tetcontact.stepping.run import Interrupted

    case = _write(tmp_path, NEW.replace("snapshots = [2.0]", "snapshots = []"), "new.toml")
    full = tmp_path / "full"
    run_scenario(load_scenario(case), full, quiet=True)
    for older, outcome in ((lambda pair: HISTORY_HEADER, "continued"),
                           (lambda pair: ("step", "time", *(f"x{i}" for i in range(12))),
                            "refused")):
        cut = tmp_path / outcome
        restore = stop_before_step(2)
        monkeypatch.setattr(target_problem, "target_pair_header", older)
        with pytest.raises(Interrupted, match="after step 1"):
            run_scenario(load_scenario(case), cut, quiet=True)
        monkeypatch.setattr(target_problem, "target_pair_header", target_pair_header)
        restore()
        if outcome == "refused":
            with pytest.raises(InputError, match=r"cannot resume: history.csv in .* has the "
                               r"columns step,time,x0,x1,\.\.\. and this run writes step,time,"
                               r"ball2-ball1_contact_nodes,.*another tetcontact version"):
                run_scenario(load_scenario(case), cut, quiet=True, resume=True)
            continue
        assert (cut / "history.csv").read_text().startswith("step,time,contact_nodes,")
        run_scenario(load_scenario(case), cut, quiet=True, resume=True)
        assert _history_without_time(cut) == _history_without_time(full)  # header too
