"""One body set-up for every formulation (stepping/build.py) and the formulations' run
hooks (registry.Formulation.run)."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.model import RIGID, ContactPair, RigidMotion
from tetcontact.scenario import load_scenario
from tetcontact.stepping.build import set_up_bodies
from tetcontact.stepping.common import Timers
from tetcontact.stepping.mortar_problem import MortarRun
from tetcontact.stepping.registry import formulation_names, get_formulation
from tetcontact.stepping.target_problem import TargetRun

PLATE = ('{ shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], '
         'size = 0.01 }')
BLOCK = ('{ shape = "box", lower = [-0.01, -0.01, 0.0005], upper = [0.01, 0.01, 0.0105], '
         'size = 0.01 }')


def _case(tmp_path, formulation: str, motion: str, boundary: bool = True):
    """A rigid plate (``motion``) under a deformable block whose top face is driven
    down (and held across when ``boundary``, else free to slide), one pair written
    plate first, under ``formulation``."""
    held = ('\n[[bodies.boundary]]\nselect = { group = "zmax" }\nvelocity = { '
            + ('x = 0.0, y = 0.0, ' if boundary else '') + 'z = -2e-4 }\n')
    text = f"""[run]
formulation = "{formulation}"
dt = 1.0
steps = 2

[[bodies]]
name = "plate"
kind = "rigid"
mesh = {PLATE}
{motion}

[[bodies]]
name = "block"
kind = "deformable"
mesh = {BLOCK}
material = {{ E = 1.0e7, nu = 0.3 }}
{held}
[[contact]]
pair = ["plate", "block"]
"""
    p = tmp_path / "case.toml"
    p.write_text(text)
    return load_scenario(p)


@pytest.mark.parametrize("name", formulation_names())
def test_every_formulation_names_its_run_hook(name):
    assert callable(get_formulation(name).run_hook())


@pytest.mark.parametrize("formulation, kind, keys", [
    ("frictionless", TargetRun, {"target", "source"}),
    ("mortar", MortarRun, {"plate", "block"})])
def test_one_set_up_gives_every_formulation_its_problem(tmp_path, formulation, kind, keys):
    """The same bodies whatever the formulation: the pair's source is the deformable body
    (the slave), the rigid body's motion a RigidMotion (mortar reads its translation), and
    the run hook of the registry gives the formulation's RunProblem."""
    sc = _case(tmp_path, formulation, "motion = { velocity = { x = 0.0, y = 0.0, z = 1e-4 } }")
    bodies = set_up_bodies(sc, tmp_path, None, None, Timers())
    assert bodies.problem.pairs == (ContactPair("block", "plate", formulation, 0.0),)
    assert bodies.slave_choices == ("the deformable body (the other is rigid)",)
    plate = bodies.problem.body("plate")
    assert plate.kind == RIGID and isinstance(plate.motion, RigidMotion)
    assert plate.translation(2.0).tolist() == [0.0, 0.0, 2e-4] and not plate.is_fixed
    assert set(bodies.mesh_fingerprints()) == keys
    assert set(bodies.surfaces) == {"block"}
    run = bodies.formulation.run_hook()(bodies, None)
    assert isinstance(run, kind) and run.mesh_fingerprints() == bodies.mesh_fingerprints()


def test_a_held_rigid_body_has_no_motion(tmp_path):
    bodies = set_up_bodies(_case(tmp_path, "mortar", ""), tmp_path, None, None, Timers())
    plate = bodies.problem.body("plate")
    assert plate.motion is None and plate.is_fixed and not plate.translation(1.0).any()


def test_only_a_formulation_whose_contact_holds_takes_a_body_held_by_contact(tmp_path):
    """mortar starts the touching nodes active (``contact_holds``); node to surface needs
    driven DOFs that stop the rigid-body motion."""
    bodies = set_up_bodies(_case(tmp_path, "mortar", "", boundary=False), tmp_path, None,
                           None, Timers())
    block = bodies.problem.body("block")
    assert block.driven.dofs.size and np.all(block.driven.dofs % 3 == 2)
    with pytest.raises(InputError, match="leaves a rigid-body motion free"):
        set_up_bodies(_case(tmp_path, "frictionless", "", boundary=False), tmp_path, None,
                      None, Timers())


def test_a_translating_body_is_placed_by_its_velocities_and_tables():
    """``Body.translation``: t v for a constant velocity, a table's integral; a rotating
    or loaded body has no translation in time (the formulations that read it refuse
    those)."""
    from tetcontact.mesh.structured import box_tets
    from tetcontact.mesh.tetmesh import TetMesh
    from tetcontact.model import Body, VelocityProfile

    mesh = TetMesh(*box_tets(1))

    def body(motion):
        return Body("b", RIGID, mesh, mesh.element, motion=motion)

    m = RigidMotion.translating((1.0, -2.0, 0.5))
    assert not m.is_fixed
    assert np.array_equal(body(m).translation(2.0), [2.0, -4.0, 1.0])
    assert body(m).max_speed == pytest.approx(np.sqrt(1.0 + 4.0 + 0.25))
    table = VelocityProfile((0.0, 1.0, 1.0, 3.0), (-1.0, -1.0, 0.5, 0.5))  # down, then up
    tb = body(RigidMotion((0.0, 0.0, 0.0), (None, None, table, None, None, None)))
    np.testing.assert_allclose(tb.translation(3.0), [0.0, 0.0, -1.0 + 1.0], atol=1e-15)
    assert tb.max_speed == 1.0 and np.array_equal(body(None).translation(5.0), np.zeros(3))
    with pytest.raises(ValueError, match="rotates or carries a load"):
        body(RigidMotion((0.0, 0.0, 0.0), (None,) * 5 + (1.0,))).translation(1.0)


def test_a_worker_reads_ahead_only_what_is_cached(tmp_path, monkeypatch):
    """``read_meshes(cached_only=True)`` (a distributed run's worker, before "ready"):
    None while a generated mesh is not in the cache; once it is, the same meshes and
    surfaces as a plain read, which ``set_up_bodies`` then takes as they are."""
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    from tetcontact.stepping.build import read_meshes

    sc = _case(tmp_path, "frictionless", "")
    assert read_meshes(sc, cached_only=True) is None
    meshes, surfaces = read_meshes(sc)
    ahead = read_meshes(sc, cached_only=True)
    assert sorted(ahead[0]) == sorted(meshes) == ["block", "plate"]
    for name, mesh in meshes.items():
        assert np.array_equal(ahead[0][name].points, mesh.points)
        assert np.array_equal(ahead[0][name].cells, mesh.cells)
    assert np.array_equal(ahead[1]["block"].surface_nodes, surfaces["block"].surface_nodes)
    bodies = set_up_bodies(sc, tmp_path, None, None, Timers(), ahead)
    assert bodies.problem.body("block").mesh is ahead[0]["block"]
