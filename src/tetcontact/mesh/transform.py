"""Rigid motions and scaling of a TetMesh (returning new meshes, groups copied).

Directions are normalised safely (scaled by their largest component before the norm, so
an axis of 1e-300 or of 1e308 gives its true direction instead of underflowing to zero
or overflowing to infinity), angles are reduced modulo 360 degrees exactly
(``math.fmod``), and a transform whose coordinates would not be finite is refused.
"""

from __future__ import annotations

import math

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.boundary import share_boundary
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["translate", "rotate", "scale", "rotation_matrix", "unit_vector"]


def _with_points(mesh: TetMesh, points: np.ndarray) -> TetMesh:
    moved = TetMesh(
        points=points,
        cells=mesh.cells.copy(),
        node_groups={k: v.copy() for k, v in mesh.node_groups.items()},
        face_groups={k: v.copy() for k, v in mesh.face_groups.items()},
    )
    # rigid motions and positive scaling keep the cells and their orientation
    share_boundary(mesh, moved)
    return moved


def _vector3(value, what: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise InputError(f"{what} must be 3 finite numbers, got {value!r}")
    return v


def _finite(points: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(points).all():
        raise InputError(f"{what} gives coordinates that are not finite numbers (beyond "
                         "1.8e308 m)")
    return points


def unit_vector(value, what: str = "direction") -> np.ndarray:
    """The unit vector along ``value`` ``shape=(3,)``, for any finite non-zero length.

    The vector is divided by its largest absolute component before the norm is taken, so
    the squares neither underflow (a length of 1e-300) nor overflow (components of 1e308).

    Raises:
        InputError: not 3 finite numbers, or every component zero or subnormal (below
            2.2e-308, where the direction itself has lost its digits).
    """
    v = _vector3(value, what)
    biggest = float(np.max(np.abs(v)))
    if biggest < np.finfo(np.float64).tiny:
        raise InputError(f"{what} is too short to give a direction (largest component "
                         f"{biggest:g}); give a non-zero vector of normal size")
    u = v / biggest
    return u / np.linalg.norm(u)


def translate(mesh: TetMesh, offset) -> TetMesh:
    """Return ``mesh`` moved by ``offset`` [m] ``shape=(3,)``."""
    offset = _vector3(offset, "offset")
    with np.errstate(over="ignore", invalid="ignore"):
        points = mesh.points + offset
    return _with_points(mesh, _finite(points, "the translation"))


def rotation_matrix(axis, angle_deg: float) -> np.ndarray:
    """Rotation matrix ``(3, 3)`` about ``axis`` by ``angle_deg`` degrees (right-hand rule).

    Rodrigues: R = I + sin(t) K + (1 - cos(t)) K^2 with K the cross-product matrix of
    the unit axis (``unit_vector``); the angle is first reduced modulo 360 (exact).

    Raises:
        InputError: the axis is not a direction (see ``unit_vector``) or the angle is not
            finite.
    """
    kx, ky, kz = unit_vector(axis, "rotation axis")
    k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    angle = float(angle_deg)
    if not math.isfinite(angle):
        raise InputError(f"rotation angle must be finite, got {angle_deg!r}")
    t = np.deg2rad(math.fmod(angle, 360.0))
    return np.eye(3) + np.sin(t) * k + (1.0 - np.cos(t)) * (k @ k)


def rotate(mesh: TetMesh, axis, angle_deg: float, center=(0.0, 0.0, 0.0)) -> TetMesh:
    """Return ``mesh`` rotated by ``angle_deg`` [deg] about ``axis`` through ``center`` [m]."""
    c = _vector3(center, "center")
    r = rotation_matrix(axis, angle_deg)
    with np.errstate(over="ignore", invalid="ignore"):
        points = (mesh.points - c) @ r.T + c
    return _with_points(mesh, _finite(points, "the rotation"))


def scale(mesh: TetMesh, factor: float, center=(0.0, 0.0, 0.0)) -> TetMesh:
    """Return ``mesh`` scaled by ``factor`` (> 0) about ``center`` [m]."""
    f = float(factor)
    if not np.isfinite(f) or f <= 0:
        raise InputError(f"scale factor must be > 0, got {factor!r}")
    c = _vector3(center, "center")
    with np.errstate(over="ignore", invalid="ignore"):
        points = (mesh.points - c) * f + c
    return _with_points(mesh, _finite(points, "the scaling"))
