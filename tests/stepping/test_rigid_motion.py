"""A rigid body that moves (prescribed 6-DOF motion) or carries a load, against one
elastic block (formulations "frictionless" and "coulomb"): motion equivalence, force
control, the history columns and VTU series, and the refusals (exit 2 / exit 3, one
line)."""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

SPHERE = ('{ shape = "sphere", center = [0.0, 0.0, 0.0205], radius = 0.02, '
          'size = 0.004 }')
BLOCK = ('{ shape = "box", lower = [-0.02, -0.02, -0.02], upper = [0.02, 0.02, 0.0], '
         'size = 0.004 }')


HALF = "{ point = [0.0, 0.0, -0.02], normal = [0.0, 0.0, -1.0] }"


def case(rigid: str = "", bottom: str = "z = 0.0", steps: int = 3, extra: str = "",
         formulation: str = "frictionless", mesh: str = SPHERE, model: str = "") -> str:
    """A rigid sphere 0.5 mm above an elastic block held (or driven) at its bottom."""
    return textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = {steps}
        solver = "superlu"

        [[bodies]]
        name = "punch"
        kind = "rigid"
        mesh = {mesh}
        {rigid}

        [[bodies]]
        name = "block"
        kind = "deformable"
        mesh = {BLOCK}
        material = {{ E = 1.0e7, nu = 0.3{model} }}
        element = "tet4"

        [[bodies.boundary]]
        select = {{ surface = true, halfspace = {HALF} }}
        velocity = {{ x = 0.0, y = 0.0, {bottom} }}

        [[contact]]
        pair = ["block", "punch"]
        formulation = "{formulation}"
        {extra}
    """)


def run(tmp_path: Path, text: str, name: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    out = tmp_path / name
    run_scenario(load_scenario(path), out, quiet=True)
    return read_results(out)


def test_a_moving_rigid_body_gives_the_forces_of_the_deformable_body_driven_back(tmp_path):
    """Motion equivalence: the sphere moving down 0.5 mm per step into the held block,
    and the block driven up against the held sphere: the same forces to 1e-6."""
    moving = run(tmp_path, case("motion = { velocity = { z = -5e-4 } }"), "moving")
    driven = run(tmp_path, case(bottom="z = 5e-4"), "driven")
    hm, hd = moving.history, driven.history
    assert hm["block-punch_contact_nodes"][-1] >= 3
    f_m = np.column_stack([hm[f"block-punch_force_{c}"] for c in "xyz"])
    f_d = np.column_stack([hd[f"block-punch_force_{c}"] for c in "xyz"])
    assert np.abs(f_m - f_d).max() <= 1e-6 * np.abs(f_d).max()
    # the body's columns: its placement, and the contact force on it (the pair's, opposed)
    np.testing.assert_allclose(hm["punch_uz"], -5e-4 * hm["time"], rtol=1e-14)
    for c in ("ux", "uy", "rx", "ry", "rz"):
        assert not np.any(hm[f"punch_{c}"])
    for c in "xyz":
        np.testing.assert_allclose(hm[f"punch_f{c}"], -hm[f"block-punch_force_{c}"], rtol=0,
                                   atol=1e-12)
    # the held sphere's columns: at rest, the same force
    np.testing.assert_allclose(hd["punch_fz"], -hd["block-punch_force_z"], rtol=0, atol=1e-12)
    assert not np.any(hd["punch_uz"])
    # its VTU series moves with it
    punch = moving.body("punch")
    assert punch.kind == "rigid" and len(punch) == 4
    a = punch.arrays(-1)
    np.testing.assert_allclose(a["displacement"][:, 2], -1.5e-3, rtol=1e-12)
    assert driven.body("punch").kind == "rigid" and len(driven.body("punch")) == 1


def test_a_force_controlled_sphere_reaches_the_approach_of_the_displacement_run(tmp_path):
    """Force control: the load table through the forces of the displacement-controlled
    run gives its approach to 1e-5 at every step; NAME_fz is the pair's force (opposed)
    and balances the load to 1e-8; no contact and no load: the body stays put."""
    disp = run(tmp_path, case("motion = { velocity = { z = -2.5e-4 } }", steps=6), "disp")
    h = disp.history
    table = [[0.0, 0.0]] + [[float(t), float(-f)] for t, f in zip(h["time"], h["punch_fz"],
                                                                 strict=True)]
    force = run(tmp_path, case("motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                               f"load = {{ force = {{ z = {table} }} }}", steps=6), "force")
    g = force.history
    touch = h["block-punch_contact_nodes"] > 0
    assert touch.sum() >= 3 and np.array_equal(g["block-punch_contact_nodes"] > 0, touch)
    np.testing.assert_allclose(g["punch_uz"][touch], h["punch_uz"][touch], rtol=1e-5)
    assert not np.any(g["punch_uz"][~touch])  # zero load, no contact: kept in place
    np.testing.assert_allclose(g["punch_fz"], -g["block-punch_force_z"], rtol=0,
                               atol=1e-8 * np.abs(g["block-punch_force_z"]).max())
    np.testing.assert_allclose(g["punch_fz"], h["punch_fz"], rtol=0,
                               atol=1e-8 * np.abs(h["punch_fz"]).max())
    assert g["residual_ratio"].max() < 1e-9  # the body's balance is in the certificate


def _exit_code(tmp_path: Path, text: str, capsys) -> tuple[int, str]:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["run", str(path), "-o", str(tmp_path / "bad"), "--overwrite", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err[-1] if err else ""


@pytest.mark.parametrize(("rigid", "kw", "key", "words"), [
    ("motion = { velocity = { z = -1e-4 } }\nload = { force = { z = -10.0 } }", {},
     "bodies[0].load.force.z", "component z is given in motion.velocity and in load.force"),
    ("motion = { velocity = { z = -1e-4 } }", {"formulation": "paper"},
     "bodies[0].motion.velocity", "formulation 'paper' holds its rigid target fixed"),
    ("load = { force = { x = 10.0 } }", {}, "bodies[0].load.force.x",
     "moving along x it meets nothing"),
])
def test_bad_rigid_input_is_one_line(tmp_path, capsys, rigid, kw, key, words):
    code, line = _exit_code(tmp_path, case(rigid, **kw), capsys)
    assert code == 2
    assert key in line and words in line


@pytest.mark.parametrize(("rigid", "words"), [
    # a moment and no contact: nothing resists it
    ("load = { moment = { z = 1.0 } }", "carries a moment (load.moment.z) but touches nothing"),
    # a force pulling it away from the block before any contact
    ("load = { force = { z = 10.0 } }", "moves it away from the deformable body"),
])
def test_a_load_controlled_body_touching_nothing_stops_the_run(tmp_path, capsys, rigid,
                                                                words):
    code, line = _exit_code(tmp_path, case(rigid, steps=1), capsys)
    assert code == 3
    assert words in line and "rigid body 'punch'" in line


def test_a_turned_roller_sliding_on_a_block_carries_the_friction_moment():
    """``validation.roller``: a rigid cylinder (R = 20 mm, axis along y) pressed 0.5 mm
    into the block, then turned about its axis at 0.01 rad/s (0.2 mm of surface per step)
    with mu = 0.3: every contact node slides, and the friction forces' moment about the
    axis is mu F_n R to 1e-3 (F_n the sum of the normal nodal forces; measured -4.7e-4);
    the normal forces on the faceted cylinder add a few per cent (their facets' normals
    miss the axis; measured +4.2 %). ~10 s."""
    from tetcontact.validation.roller import roller_checks, run_roller

    r = run_roller()
    assert r.stick_nodes == 0 and r.contact_nodes > 0  # gross sliding
    np.testing.assert_allclose(r.ry, [0.0, 0.0, 0.01, 0.02, 0.03], atol=1e-15)
    assert r.cone <= 1e-6  # |f_t| = mu lambda at every contact node
    assert abs(r.moment_error) < 1e-3
    # the history's moment is that of all the contact forces on the body
    assert r.history_moment == pytest.approx(r.total_moment, rel=1e-9)
    assert abs(r.total_error) < 0.05
    assert all(c.passed for c in roller_checks(r))
    bad = dataclasses.replace(r, friction_moment=r.friction_moment * (1 + 2e-3))
    assert not any(c.passed for c in roller_checks(bad))


def test_a_force_controlled_run_resumed_equals_the_uninterrupted_one(tmp_path, stop_before_step):
    """The body's coordinates are in the saved state: interrupted after step 2 and
    resumed, the history (its columns too) and both bodies' VTUs are the same bits."""
    from tetcontact.stepping.run import Interrupted

    path = tmp_path / "case.toml"
    path.write_text(case("load = { force = { z = [[0.0, 0.0], [3.0, -60.0]] } }"))
    full, cut = tmp_path / "full", tmp_path / "cut"
    run_scenario(load_scenario(path), full, quiet=True)
    restore = stop_before_step(3)
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(path), cut, quiet=True)
    restore()
    (cut / "results.pvd").unlink()  # rebuilt from the VTUs on disk
    run_scenario(load_scenario(path), cut, quiet=True, resume=True)

    def rows(out):
        lines = [r.split(",") for r in (out / "history.csv").read_text().splitlines()]
        keep = [i for i, c in enumerate(lines[0]) if c != "solve_seconds"]
        return [[r[i] for i in keep] for r in lines]

    assert rows(cut) == rows(full)
    for body in ("block", "punch"):
        for k in range(4):
            a, b = (read_results(o).body(body).arrays(k) for o in (cut, full))
            assert a.keys() == b.keys()
            for key in a:  # (NaN gaps off the surface compare equal)
                np.testing.assert_array_equal(a[key], b[key])
    assert read_results(full).history["punch_uz"][-1] < 0.0


PAD = ('{ shape = "box", lower = [-0.01, -0.01, 0.0001], upper = [0.01, 0.01, 0.005], '
       'size = 0.004 }')


def test_a_flat_punch_under_a_force_and_a_moment_tilts_as_its_prescribed_motion(tmp_path):
    """Load control of a rotation: a flat punch under -25 N and 0.0125 N m about x finds
    its approach and tilt; prescribing that motion (velocity and angular velocity over one
    step) gives back the force and moment (1e-6), and both balance the load (1e-9)."""
    center = "center = [0.0, 0.0, 0.0001]\n"
    loaded = run(tmp_path, case(center + "motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                                "load = { force = { z = -25.0 }, moment = { x = 0.0125 } }",
                                steps=1, mesh=PAD), "loaded").history
    assert loaded["block-punch_contact_nodes"][0] > 10 and loaded["punch_rx"][0] > 0.0
    np.testing.assert_allclose([loaded["punch_fz"][0], loaded["punch_mx"][0]],
                               [25.0, -0.0125], rtol=1e-9)
    uz, rx = float(loaded["punch_uz"][0]), float(loaded["punch_rx"][0])
    moved = run(tmp_path, case(center + f"motion = {{ velocity = {{ z = {uz!r} }}, "
                               f"angular_velocity = {{ x = {rx!r} }} }}", steps=1, mesh=PAD),
                "moved").history
    for c in ("fx", "fy", "fz", "mx", "my", "mz"):
        scale = 25.0 if c[0] == "f" else 0.0125
        assert abs(moved[f"punch_{c}"][0] - loaded[f"punch_{c}"][0]) <= 1e-6 * scale
