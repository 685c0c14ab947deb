"""A body held by contact only must be held in all six rigid-body modes at every solve
(stepping/mortar.py ``_check_held``): a frictionless contact holds the normal only, so a
block pressed down on another with nothing holding it sideways is refused in one line
instead of drifting from step to step (the iterative solve of a singular system)."""

from pathlib import Path

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.solve.rigid import free_rigid_motion

EXAMPLE = Path(__file__).parents[2] / "examples" / "two_blocks_friction.toml"


def _run(tmp_path, monkeypatch, text):
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "case.toml"
    path.write_text(text)
    return run_scenario(load_scenario(path), tmp_path / "out", quiet=True)


def test_a_block_free_sideways_on_frictionless_contact_is_refused(tmp_path, monkeypatch):
    text = EXAMPLE.read_text().replace("friction = 0.3\n", "").replace(
        "velocity = { x = 2e-5, y = 0.0, z = -2e-6 }", "velocity = { z = -2e-6 }")
    with pytest.raises(InputError, match=r"step 1: body 'up' is free to move as a rigid "
                       r"body \((translation along [xy]|rotation about z)\)") as e:
        _run(tmp_path, monkeypatch, text)
    assert "\n" not in str(e.value)


def test_the_same_block_held_sideways_runs(tmp_path, monkeypatch):
    text = EXAMPLE.read_text().replace("friction = 0.3\n", "").replace(
        "velocity = { x = 2e-5, y = 0.0, z = -2e-6 }", "velocity = { x = 0.0, y = 0.0, z = -2e-6 }")
    text = text.replace("steps = 4", "steps = 1")
    _run(tmp_path, monkeypatch, text)
    assert (tmp_path / "out" / "history.csv").read_text().count("\n") == 2


def test_free_rigid_motion_finds_the_unheld_mode():
    x = np.random.default_rng(0).random((20, 3))
    from tetcontact.solve.base import rigid_body_modes

    B = rigid_body_modes(x)
    # the z components of all nodes: hold z, rotation about x and y; x, y, rz free
    rows = np.eye(60)[2::3]
    v = free_rigid_motion(B, rows)
    assert v is not None and np.linalg.norm(v[[2, 3, 4]]) < 1e-8
    # every DOF held: none free, whatever the row weights (areas [m^2] against units)
    assert free_rigid_motion(B, np.eye(60) * np.r_[1e-6 * np.ones(30), np.ones(30)]) is None
