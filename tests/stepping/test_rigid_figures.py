"""Figures of moving rigid bodies and of many pairs: the snapshot figures draw a moving
rigid body at its placement at the snapshot (in the run and in the redraw from the
VTUs), and the force figure plots every contact pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from test_rigid_motion import case, run

import tetcontact.io.figures as figures
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model.rigid import Placement, rotation_matrix
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.snapshots import SnapshotFigures, choose_section, read_snapshot

CENTER = np.array([0.0, 0.0, 0.0205])


class _Writer:
    def __init__(self, out: Path) -> None:
        self.out = out

    def figure_path(self, name: str) -> Path:
        return self.out / name


def test_a_moving_rigid_body_is_drawn_at_its_placement(tmp_path, monkeypatch):
    """The sphere pressed down 0.5 mm, moved 2 mm along x and turned 0.05 rad about x
    per step: the redraw's
    state has its points at the placement of the history's coordinates (1e-15 m), and
    the figures are drawn with them (the scene and the section), with the section plane
    through the contact and along the placed sphere's normal there (not at its start)."""
    motion = ("center = [0.0, 0.0, 0.0205]\n"
              "motion = { velocity = { x = 2e-3, z = -5e-4 }, angular_velocity = { x = 0.05 } }")
    res = run(tmp_path, case(motion, steps=2, extra="").replace(
        "steps = 2", "steps = 2\nsnapshots = [2.0]"), "moving")
    h = res.history
    out = tmp_path / "moving"
    assert (out / "figures" / "state_t002.png").is_file()
    pl = Placement(rotation_matrix([h[f"punch_r{c}"][-1] for c in "xyz"]), CENTER,
                   np.array([h[f"punch_u{c}"][-1] for c in "xyz"]))
    assert abs(h["punch_rx"][-1] - 0.1) < 1e-15 and h["block-punch_contact_nodes"][-1] > 0
    rest = res.body("punch").arrays(0)
    state = read_snapshot(out, 2, 2.0, "block", "punch")
    np.testing.assert_allclose(state.target_points, pl.to_world(rest["points"]), rtol=0,
                               atol=1e-15)
    # the figures of that state: drawn with the placed sphere
    drawn = []
    monkeypatch.setattr(figures, "draw_snapshot_files", lambda *job: drawn.append(job) or True)
    target = RigidTarget(TetMesh(rest["points"], rest["cells"]))
    block = res.body("block").arrays(0)
    source = SourceBody(TetMesh(block["points"], block["cells"]))
    used = SnapshotFigures(target, source).draw(_Writer(tmp_path), state, deferred=[])
    (job,) = drawn
    assert job[2][0] is not target.points
    np.testing.assert_array_equal(job[2][0], state.target_points)  # the scene
    np.testing.assert_array_equal(job[4][3], state.target_points)  # the section
    on = state.contact
    np.testing.assert_allclose(used["point"], state.points[on].mean(axis=0), atol=1e-15)
    # the view towards the target is along the placed sphere's normal at the contact
    # (towards its centre, 4 mm along x; facets of 4 mm: 0.08), not the one at rest
    assert used["rule"] == "contact"
    _, toward, _ = choose_section(target, state)
    centroid = state.points[on].mean(axis=0)
    for c, close in ((pl.point, True), (CENTER, False)):
        d = (c - centroid) / np.linalg.norm(c - centroid)
        assert bool(np.linalg.norm(toward - d) < 0.08) is close


def test_the_force_figure_plots_every_pair(tmp_path):
    """Two pairs: each pair's |F|, components and contact nodes in the legend."""
    t = np.array([0.0, 1.0, 2.0])
    f = {"a-b": np.array([[0.0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]]),
         "b-c": np.array([[0.0, 0, 0], [0, 0, -1.0], [0, 0, -2.5]])}
    n = {"a-b": np.array([0, 3, 4]), "b-c": np.array([0, 2, 5])}
    labels = figures.plot_force(tmp_path / "f.png", t, f, n, "each pair")
    assert labels == ["|F| a-b", "Fz a-b", "|F| b-c", "Fz b-c",
                      "contact nodes a-b (right axis)", "contact nodes b-c (right axis)"]
    assert (tmp_path / "f.png").stat().st_size > 0
    # one pair: the figure as before (no labels added)
    assert figures.plot_force(tmp_path / "g.png", t, f["a-b"], n["a-b"]) == [
        "|F|", "Fz", "contact nodes (right axis)"]
