"""The mortar search's ping-pong guard (the contact core's, ``stepping/active_set.py``):
with ``MAX_FLIPS`` lowered to 1 every node that changes state is frozen active, and the
search still ends at the set and forces of the unguarded search, since a frozen node that
pulls is let go before a set is accepted."""

from __future__ import annotations

import textwrap

import numpy as np

from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping import active_set
from tetcontact.stepping.run import run_scenario

# a deformable hemisphere pressed 0.5 mm per step onto a rigid one (4 steps): nodes are
# added and released within its steps
CASE = textwrap.dedent("""
    [run]
    dt = 1.0
    steps = 4

    [[bodies]]
    name = "low"
    kind = "rigid"
    mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0], radius = 0.02, axis = [0.0, 0.0, 1.0], size = 0.006 }

    [[bodies]]
    name = "up"
    kind = "deformable"
    mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0402], radius = 0.02, axis = [0.0, 0.0, -1.0], size = 0.005 }
    material = { E = 2.0e7, nu = 0.45 }

    [[bodies.boundary]]
    select = { group = "flat" }
    velocity = { x = 0.0, y = 0.0, z = -5e-4 }

    [[contact]]
    pair = ["low", "up"]
    formulation = "mortar"
""")  # noqa: E501
COLUMNS = ("low-up_contact_nodes", "low-up_force_x", "low-up_force_y", "low-up_force_z",
           "low-up_tensile_ratio")


def _run(tmp_path, name: str) -> dict:
    path = tmp_path / f"{name}.toml"
    path.write_text(CASE)
    run_scenario(load_scenario(path), tmp_path / name, quiet=True)
    return read_results(tmp_path / name).history


def test_a_frozen_node_that_pulls_is_let_go_before_the_set_is_accepted(tmp_path, monkeypatch):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    free = _run(tmp_path, "free")
    frozen_seen = []
    guard = active_set.guard_flips

    def spy(release, add, flips, frozen, max_flips=None):
        out = guard(release, add, flips, frozen, max_flips)
        frozen_seen.append(int(frozen.sum()))
        return out

    monkeypatch.setattr(active_set, "guard_flips", spy)
    monkeypatch.setattr(active_set, "MAX_FLIPS", 1)
    held = _run(tmp_path, "held")
    assert max(frozen_seen) > 0  # the search ran the guard, and it froze nodes
    assert np.all(free["low-up_contact_nodes"] > 0)
    for c in COLUMNS:
        np.testing.assert_array_equal(held[c], free[c], err_msg=c)
    assert np.all(held["low-up_tensile_ratio"] == 0.0)
