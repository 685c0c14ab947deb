"""A source pressed through a thin target in one large step must not pass through it.

A hemisphere (R = 20 mm, pole touching a 2 mm plate) is pressed 2.5 mm in one step: more
than the plate's thickness. Before the fix the frictionless stepper projected nodes that
had crossed the plate's mid-plane onto its bottom face and ignored those that had crossed
it entirely: status done, a fraction of the force, max_penetration 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.errors import RunFailure
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_cached
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.paper import PaperStepper
from tetcontact.stepping.setup import Driven

R, PRESS = 0.02, 2.5e-3
MAT = Material(5.0e7, 0.3)


def _hemisphere():
    # flat face at z = R, pole at the origin (touching the plate's top face z = 0)
    return generate_cached("hemisphere", center=(0.0, 0.0, R), radius=R, axis=(0.0, 0.0, -1.0),
                           size=0.005)


def _plate(thickness: float) -> RigidTarget:
    return RigidTarget(generate_cached("box", lower=(-0.03, -0.03, -thickness),
                                       upper=(0.03, 0.03, 0.0), size=0.006,
                                       surface_only=True))


def _driven(src) -> Driven:
    """Flat face driven down in z only; two pins remove the in-plane rigid motions."""
    X = src.points
    flat = src.node_groups["flat"]
    a = flat[np.argmin(np.linalg.norm(X[flat, :2], axis=1))]
    b = flat[np.argmin(np.linalg.norm(X[flat, :2] - [R / 2, 0.0], axis=1))]
    dofs = np.r_[3 * flat + 2, 3 * a, 3 * a + 1, 3 * b + 1]
    vel = np.r_[np.full(flat.size, -1.0), 0.0, 0.0, 0.0]
    o = np.argsort(dofs)
    return Driven(dofs=dofs[o], velocity=vel[o])


def _press(target: RigidTarget, steps: int):
    src = _hemisphere()
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, _driven(src),
                                                       PRESS / steps))
    for _ in range(steps):
        res = st.advance()
    return st, res


def test_frictionless_one_large_step_does_not_pass_through_a_thin_plate():
    st, res = _press(_plate(0.002), 1)
    surf = st.source.surface_nodes
    # no source surface node below the plate's top face (beyond the tolerance)
    assert res.points[surf, 2].min() >= -st.pen_tol
    assert res.max_penetration <= st.pen_tol
    assert res.substeps > 1  # the step was split: 2.5 mm against a 2 mm plate
    # the same force as on a thick plate, or in five steps (a flat target is exact with
    # any facets, and the frictionless solution does not depend on the path)
    _, thick = _press(_plate(0.02), 1)
    _, five = _press(_plate(0.002), 5)
    assert thick.substeps == 1
    assert res.force[2] == pytest.approx(thick.force[2], rel=1e-6)
    assert res.force[2] == pytest.approx(five.force[2], rel=1e-6)
    assert res.force[2] > 100.0


def test_paper_one_large_step_does_not_pass_through_a_thin_plate():
    src = _hemisphere()
    target = _plate(0.002)
    st = PaperStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, _driven(src), PRESS))
    res = st.advance()
    surf = st.source.surface_nodes
    assert res.points[surf, 2].min() >= -st.pen_tol
    assert res.max_penetration <= st.pen_tol


@pytest.mark.parametrize("stepper", ["paper", "frictionless"])
def test_pushed_through_the_far_side_stops_the_run(monkeypatch, stepper):
    # without the step-size rule the nodes past the plate's mid-plane would be projected
    # onto its bottom face: the safety net stops the run instead of reporting it
    from tetcontact.stepping import frictionless, paper

    monkeypatch.setattr(paper, "count_substeps", lambda *a: 1)
    monkeypatch.setattr(frictionless, "count_substeps", lambda *a: 1)
    src = _hemisphere()
    target = _plate(0.002)
    if stepper == "paper":
        st = PaperStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, _driven(src),
                                                    PRESS))
    else:
        st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target,
                                                           _driven(src), PRESS))
    with pytest.raises(RunFailure) as exc:
        st.advance()
    assert "pushed out through the far side of the target" in str(exc.value)
    assert st.step == 0


@pytest.mark.parametrize("stepper", ["paper", "frictionless"])
def test_passing_through_and_out_again_stops_the_run(monkeypatch, stepper):
    # a 1 mm block carried 5 mm down through the 2 mm plate ends wholly below it: no node
    # is inside the target at the end, only the path shows it (step-size rule disabled)
    from tetcontact.mesh.structured import box_tets
    from tetcontact.mesh.tetmesh import TetMesh
    from tetcontact.stepping import frictionless, paper

    monkeypatch.setattr(paper, "count_substeps", lambda *a: 1)
    monkeypatch.setattr(frictionless, "count_substeps", lambda *a: 1)
    pts, cells = box_tets(2, (-0.002, -0.002, 0.001), (0.002, 0.002, 0.002))
    src = TetMesh(pts, cells)
    top = np.flatnonzero(np.isclose(pts[:, 2], 0.002))
    dofs = np.sort(np.concatenate([3 * top + c for c in range(3)]))
    driven = Driven(dofs=dofs, velocity=np.where(dofs % 3 == 2, -0.005, 0.0))
    target = _plate(0.002)
    if stepper == "paper":
        st = PaperStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, driven, 1.0,
                                                    solver="superlu"))
    else:
        st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, driven,
                                                           1.0,
                                                           solver="superlu"))
    with pytest.raises(RunFailure) as exc:
        st.advance()
    assert "passed through the target within one step" in str(exc.value)
    # with the step-size rule a 1.2 mm press is split and the block stops on the plate
    monkeypatch.undo()
    driven = Driven(dofs=dofs, velocity=np.where(dofs % 3 == 2, -0.0012, 0.0))
    st = (PaperStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, driven, 1.0,
                                                 solver="superlu"))
          if stepper == "paper" else
          FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), MAT, target, driven, 1.0,
                                                           solver="superlu")))
    res = st.advance()
    assert res.substeps >= 2 and res.contact_nodes > 0
    assert res.points[st.source.surface_nodes, 2].min() >= -st.pen_tol
