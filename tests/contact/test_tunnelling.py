"""The tunnelling test of a node's path over a step (``segments_across``) tells a path that
grazes the target (cuts a rim's corner, runs along a face within the tolerance) from one
that goes through the body (a thin plate crossed, a thick body crossed at its middle).

``segments_through`` (the overlap test at t = 0) counts a cut corner: the path of a node
sliding off a flat punch past its rim, which stopped a flat-punch run at step 1 (exit 3)
before the step's check used ``segments_across``."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.rays import segments_across, segments_through
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.generate import generate_cached

RP, HP = 0.01, 0.02  # the punch's radius and height [m]
TOL = 1e-8  # a penetration tolerance [m], as the steppers pass it


@pytest.fixture(scope="module")
def punch() -> RigidTarget:
    """A rigid flat punch: a cylinder, its face at z = 0, its axis along +z."""
    return RigidTarget(generate_cached("cylinder", base=(0.0, 0.0, 0.0), axis=(0.0, 0.0, HP),
                                       radius=RP, size=0.0025))


@pytest.fixture(scope="module")
def plate() -> RigidTarget:
    """A 2 mm rigid plate, thinner than its element size (a structured grid)."""
    return RigidTarget(generate_cached("box", lower=(-0.03, -0.03, -0.002),
                                       upper=(0.03, 0.03, 0.0), size=0.006,
                                       surface_only=True))


def _rim_vertex(target: RigidTarget) -> np.ndarray:
    """The rim vertex of the punch's face on the +x axis (the circle's seam) [m]."""
    X = target.points
    face = np.flatnonzero(np.abs(X[:, 2]) < 1e-12)
    v = X[face[np.argmax(X[face, 0])]]
    assert v == pytest.approx([RP, 0.0, 0.0], abs=1e-12)
    return v


def test_a_path_cutting_the_rim_is_not_through_the_punch(punch):
    v = _rim_vertex(punch)
    # a node on the face 10 um inside the rim slides 40 um out and rises 0.1 mm (a
    # block's rim node pressed on the punch), or slides 0.1 mm out and rises 40 um: the
    # path cuts the rim's corner, well short of a quarter of the way across the punch
    start = np.array([v - [1e-5, 0.0, 0.0], v - [1e-5, 0.0, 0.0]])
    end = np.array([v + [3e-5, 0.0, 1e-4], v + [9e-5, 0.0, 4e-5]])
    assert not segments_across(punch, start, end, TOL).any()
    # the overlap test counts the cut corner: the false stop of the flat-punch run
    assert segments_through(punch, start, end).all()


def test_a_path_along_the_face_within_tol_is_not_through(punch):
    # across the whole punch, TOL / 2 inside its face, from outside its side to outside;
    # and up along its side TOL / 2 inside it, from below the face to 1 mm above it
    v = _rim_vertex(punch)
    start = np.array([[-1.2 * RP, 0.0, 0.5 * TOL], v + [-0.5 * TOL, 0.0, -1e-3]])
    end = np.array([[1.2 * RP, 0.0, 0.5 * TOL], v + [-0.5 * TOL, 0.0, 1e-3]])
    assert not segments_across(punch, start, end, TOL).any()


def test_a_path_through_the_punch_body_is_through(punch):
    # across the punch at mid-height (half-way across it from the side); along its axis
    # from below the face to above its top (half-way across from the face); then a
    # chord 2 mm inside the face (a tenth of the way across the punch) and a path that
    # cuts 2 mm x 1.5 mm off the rim's corner: not through (the body behind is 20 mm)
    start = np.array([[-1.2 * RP, 0.0, 0.5 * HP], [0.0, 0.0, -1e-3],
                      [-1.2 * RP, 0.0, 2e-3], [0.8 * RP, 0.0, -1e-3]])
    end = np.array([[1.2 * RP, 0.0, 0.5 * HP], [0.0, 0.0, HP + 1e-3],
                    [1.2 * RP, 0.0, 2e-3], [1.2 * RP, 0.0, 2e-3]])
    assert segments_across(punch, start, end, TOL).tolist() == [True, True, False, False]


def test_a_thin_plate_crossed_is_through(plate):
    # straight down through the 2 mm plate, obliquely through it, a long path across it
    # at its mid-plane entering at one side and leaving at the other; then ending inside
    # (a plain penetration, not this test's), above it, along its top face within TOL,
    # and cutting 50 um x 50 um off its edge's corner
    start = np.array([[0.0, 0.0, 1e-3], [0.0, 0.0, 1e-3], [-0.04, 0.0, -1e-3],
                      [0.0, 0.0, 1e-3], [0.01, 0.0, 5e-4], [-0.04, 0.0, -0.5 * TOL],
                      [0.0299, 0.0, 5e-5]])
    end = np.array([[0.0, 0.0, -3e-3], [4e-3, 0.0, -3e-3], [0.04, 0.0, -1e-3],
                    [0.0, 0.0, -1e-3], [0.02, 0.0, 5e-4], [0.04, 0.0, -0.5 * TOL],
                    [0.0301, 0.0, -1.5e-4]])
    assert segments_across(plate, start, end, TOL).tolist() == [
        True, True, True, False, False, False, False]
