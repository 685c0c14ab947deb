"""Rigid motions and scaling of a TetMesh (returning new meshes, groups copied)."""

from __future__ import annotations

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.boundary import share_boundary
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["translate", "rotate", "scale", "rotation_matrix"]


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


def translate(mesh: TetMesh, offset) -> TetMesh:
    """Return ``mesh`` moved by ``offset`` [m] ``shape=(3,)``."""
    return _with_points(mesh, mesh.points + _vector3(offset, "offset"))


def rotation_matrix(axis, angle_deg: float) -> np.ndarray:
    """Rotation matrix ``(3, 3)`` about ``axis`` by ``angle_deg`` degrees (right-hand rule).

    Rodrigues: R = I + sin(t) K + (1 - cos(t)) K^2 with K the cross-product matrix of
    the unit axis.
    """
    a = _vector3(axis, "axis")
    norm = np.linalg.norm(a)
    if norm == 0:
        raise InputError("rotation axis must be non-zero")
    kx, ky, kz = a / norm
    k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    t = np.deg2rad(float(angle_deg))
    return np.eye(3) + np.sin(t) * k + (1.0 - np.cos(t)) * (k @ k)


def rotate(mesh: TetMesh, axis, angle_deg: float, center=(0.0, 0.0, 0.0)) -> TetMesh:
    """Return ``mesh`` rotated by ``angle_deg`` [deg] about ``axis`` through ``center`` [m]."""
    c = _vector3(center, "center")
    r = rotation_matrix(axis, angle_deg)
    return _with_points(mesh, (mesh.points - c) @ r.T + c)


def scale(mesh: TetMesh, factor: float, center=(0.0, 0.0, 0.0)) -> TetMesh:
    """Return ``mesh`` scaled by ``factor`` (> 0) about ``center`` [m]."""
    f = float(factor)
    if not np.isfinite(f) or f <= 0:
        raise InputError(f"scale factor must be > 0, got {factor!r}")
    c = _vector3(center, "center")
    return _with_points(mesh, (mesh.points - c) * f + c)
