"""Local contact frames: the tangent plane of a surface normal."""

from __future__ import annotations

import numpy as np

__all__ = ["tangent_basis"]


def tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents t1, t2 ``(k, 3)`` with (n, t1, t2) right-handed orthonormal, for unit
    normals ``n`` ``(k, 3)`` (t1 is n crossed with the axis least aligned with n, so the
    frame is continuous away from the axis switch)."""
    n = np.atleast_2d(n)
    e = np.zeros_like(n)
    e[np.arange(len(n)), np.argmin(np.abs(n), axis=1)] = 1.0
    t1 = np.cross(n, e)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return t1, np.cross(n, t1)
