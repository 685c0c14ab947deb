"""A rigid plate that moves (prescribed motion) or carries a force against a Neo-Hookean
block (the finite-strain Newton, stepping/finite_strain.py): motion equivalence with and
without friction, force control, the history columns and a bitwise resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_rigid_motion import case, run

from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

NEO = ', model = "neo-hookean"'
# a rigid plate wider than the block, 0.5 mm above its top face (one facet plane: the
# contact set is the whole top face, with no faceted-target ambiguity)
PLATE = ('{ shape = "box", lower = [-0.03, -0.03, 0.0005], upper = [0.03, 0.03, 0.005], '
         'size = 0.01 }')


def forces(h) -> np.ndarray:
    return np.column_stack([h[f"block-punch_force_{c}"] for c in "xyz"])


def test_a_moving_plate_gives_the_forces_of_the_neo_hookean_block_driven_back(tmp_path):
    """Motion equivalence at finite strain: the plate moving down 0.5 mm per step onto
    the held block (5 % compression at the end), and the block driven up against the
    held plate: the same forces to 1e-10 (Newton's residual tolerance); the plate's
    columns are its placement and the pair's force on it, and its VTU moves."""
    moving = run(tmp_path, case("motion = { velocity = { z = -5e-4 } }", model=NEO,
                                mesh=PLATE), "moving")
    driven = run(tmp_path, case(bottom="z = 5e-4", model=NEO, mesh=PLATE), "driven")
    hm, hd = moving.history, driven.history
    assert hm["block-punch_contact_nodes"][-1] > 100 and hm["block-punch_force_z"][-1] < -500.0
    assert np.abs(forces(hm) - forces(hd)).max() <= 1e-10 * np.abs(forces(hd)).max()
    np.testing.assert_allclose(hm["punch_uz"], -5e-4 * hm["time"], rtol=1e-14)
    for c in "xyz":
        np.testing.assert_allclose(hm[f"punch_f{c}"], -hm[f"block-punch_force_{c}"], rtol=0,
                                   atol=1e-9)
    assert hm["residual_ratio"].max() < 1e-9
    a = moving.body("punch").arrays(-1)
    np.testing.assert_allclose(a["displacement"][:, 2], -1.5e-3, rtol=1e-12)


def test_a_force_controlled_plate_reaches_the_approach_of_the_displacement_run(tmp_path):
    """Force control at finite strain: the load table through the displacement run's
    forces gives its approach to 1e-8 at every step in contact (the step before contact:
    zero load, the plate stays); NAME_fz is the pair's force and the load to 1e-8, and
    the balance is in the certificate."""
    disp = run(tmp_path, case("motion = { velocity = { z = -5e-4 } }", model=NEO,
                              mesh=PLATE), "disp").history
    table = [[0.0, 0.0]] + [[float(t), float(-f)] for t, f in
                            zip(disp["time"], disp["punch_fz"], strict=True)]
    force = run(tmp_path, case("motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                               f"load = {{ force = {{ z = {table} }} }}", model=NEO,
                               mesh=PLATE), "force").history
    touch = disp["block-punch_contact_nodes"] > 0
    assert touch.sum() == 2 and np.array_equal(force["block-punch_contact_nodes"],
                                               disp["block-punch_contact_nodes"])
    np.testing.assert_allclose(force["punch_uz"][touch], disp["punch_uz"][touch], rtol=1e-8)
    assert not np.any(force["punch_uz"][~touch])
    scale = np.abs(disp["punch_fz"]).max()
    np.testing.assert_allclose(force["punch_fz"], -force["block-punch_force_z"], rtol=0,
                               atol=1e-8 * scale)
    np.testing.assert_allclose(force["punch_fz"], [-f for _, f in table[1:]], rtol=0,
                               atol=1e-8 * scale)
    assert force["residual_ratio"].max() < 1e-8


@pytest.mark.slow
def test_a_squeezed_then_sheared_plate_with_friction_matches_the_driven_block(tmp_path):
    """Coulomb friction against a moving plate (the anchors carried by it): the plate
    pressed 0.5 mm into the block and then moved 0.4 mm per step along x gives the forces,
    slip and dissipation of the block driven the other way against the held plate, to
    1e-10; the friction force grows towards mu F_n."""
    z, x = "[[0.0, -5e-4], [2.0, -5e-4], [2.0, 0.0]]", "[[0.0, 0.0], [2.0, 0.0], [2.0, 4e-4]]"
    extra = "friction = 0.3"
    moving = run(tmp_path, case(f"motion = {{ velocity = {{ x = {x}, z = {z} }} }}",
                                model=NEO, mesh=PLATE, steps=4, extra=extra), "moving")
    text = case(bottom=f"z = {z.replace('-5e-4', '5e-4')}", model=NEO, mesh=PLATE, steps=4,
                extra=extra).replace("x = 0.0, y = 0.0", f"x = {x.replace('4e-4', '-4e-4')}, "
                                     "y = 0.0")
    driven = run(tmp_path, text, "driven")
    hm, hd = moving.history, driven.history
    assert np.abs(forces(hm) - forces(hd)).max() <= 1e-10 * np.abs(forces(hd)).max()
    fm, fd = moving.summary["friction"], driven.summary["friction"]
    assert fm["slip_nodes"] > 100
    assert abs(fm["dissipation"] / fd["dissipation"] - 1.0) < 1e-10
    ratio = hm["block-punch_force_x"][-2:] / -hm["block-punch_force_z"][-2:]
    assert 0.2 < ratio[0] < ratio[1] <= 0.3 * (1.0 + 1e-9)


def test_a_force_controlled_neo_hookean_run_resumed_equals_the_uninterrupted_one(
        tmp_path, stop_before_step):
    """The plate's coordinates are in the finite-strain state: interrupted after step 2
    and resumed, the history (its columns too) is the same bits."""
    from tetcontact.stepping.run import Interrupted

    path = tmp_path / "case.toml"
    path.write_text(case("motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                         "load = { force = { z = [[0.0, 0.0], [3.0, -900.0]] } }",
                         model=NEO, mesh=PLATE))
    full, cut = tmp_path / "full", tmp_path / "cut"
    run_scenario(load_scenario(path), full, quiet=True)
    restore = stop_before_step(3)
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(path), cut, quiet=True)
    restore()
    run_scenario(load_scenario(path), cut, quiet=True, resume=True)

    def rows(out: Path):
        lines = [r.split(",") for r in (out / "history.csv").read_text().splitlines()]
        keep = [i for i, c in enumerate(lines[0]) if c != "solve_seconds"]
        return [[r[i] for i in keep] for r in lines]

    assert rows(cut) == rows(full)
    h = read_results(full).history
    assert h["punch_uz"][-1] < -5e-4 and abs(h["punch_fz"][-1] - 900.0) < 1e-6
