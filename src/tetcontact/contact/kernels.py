"""Compiled pair filter of the projection (Numba), with the NumPy formula as fallback.

:func:`~tetcontact.contact.project.project_to_surface` draws (point, triangle) pairs
from a KD-tree ball and keeps those whose lower bound can beat the point's upper bound
``d*``. For points far from a curved surface the ball holds ~110 triangles a point and
the bound keeps ~7 of them: the filter itself is then the cost. The kernel evaluates the
bound pair by pair, without the eight (pairs, 3) temporaries of the NumPy formula
(381 000 pairs of the two-balls output step: 41 ms with NumPy, 2.2 ms compiled).
The kernel is pair-parallel (``prange``; no reduction, so the same bits for any thread
count); ``workers()`` gives the KD-tree queries the same thread count.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HAVE_NUMBA", "facet_lower_bound_keep", "workers"]

try:  # contact/ sits beside fem/, not above it: its own check (docs/architecture.md)
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

if HAVE_NUMBA:

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _keep_kernel(x, qi, ti, centroids, normals, radii, bound):  # pragma: no cover
        keep = np.empty(qi.size, np.bool_)
        for p in numba.prange(qi.size):
            i = qi[p]
            j = ti[p]
            a0 = x[i, 0] - centroids[j, 0]
            a1 = x[i, 1] - centroids[j, 1]
            a2 = x[i, 2] - centroids[j, 2]
            h = a0 * normals[j, 0] + a1 * normals[j, 1] + a2 * normals[j, 2]
            b0 = a0 - h * normals[j, 0]
            b1 = a1 - h * normals[j, 1]
            b2 = a2 - h * normals[j, 2]
            lateral = max(np.sqrt(b0 * b0 + b1 * b1 + b2 * b2) - radii[j], 0.0)
            keep[p] = not (np.sqrt(h * h + lateral * lateral) > bound[i])
        return keep


# below this many queries a KD-tree call stays on one thread (SciPy starts its threads
# per call)
_MIN_QUERIES_PER_THREAD = 1024


def workers(n_queries: int) -> int:
    """Threads for a SciPy KD-tree query of ``n_queries`` points (``workers=``): Numba's
    current count (set by the run, ``solve/threads.py``), at most one per
    ``_MIN_QUERIES_PER_THREAD`` queries; 1 without Numba. Each query's result is computed
    by one thread, so the answers do not depend on it."""
    if not HAVE_NUMBA:  # pragma: no cover
        return 1
    return max(1, min(numba.get_num_threads(), n_queries // _MIN_QUERIES_PER_THREAD))


def _keep_numpy(x, qi, ti, centroids, normals, radii, bound) -> np.ndarray:
    xc = x[qi] - centroids[ti]
    nt = normals[ti]
    h = np.einsum("ij,ij->i", xc, nt)
    rho = np.sqrt(((xc - h[:, None] * nt) ** 2).sum(axis=1))
    lateral = np.maximum(rho - radii[ti], 0.0)
    return ~(np.sqrt(h * h + lateral * lateral) > bound[qi])


def facet_lower_bound_keep(x: np.ndarray, qi: np.ndarray, ti: np.ndarray,
                           centroids: np.ndarray, normals: np.ndarray, radii: np.ndarray,
                           bound: np.ndarray) -> np.ndarray:
    """Which pairs ``(x[qi], triangle ti)`` may be closer than ``bound[qi]``.

    A triangle lies in its plane within ``r_T`` of its centroid ``c``; with ``h`` and
    ``rho`` the normal and in-plane parts of ``x - c``, its distance is at least
    ``sqrt(h^2 + max(0, rho - r_T)^2)`` (never below ``|x - c| - r_T``). A pair is dropped
    only when that bound exceeds ``bound``; a NaN bound (a flat facet) keeps it.

    Args:
        x: Query points [m] ``shape=(k, 3)``.
        qi, ti: Pairs, point and triangle indices, ``shape=(p,)`` int64.
        centroids: Triangle centroids [m] ``shape=(f, 3)``.
        normals: Unit triangle normals ``shape=(f, 3)``.
        radii: Largest centroid-to-corner distance of each triangle [m] ``shape=(f,)``.
        bound: Upper bound on each point's distance (with its tolerance) [m] ``(k,)``.

    Returns:
        ``shape=(p,)`` bool.
    """
    args = (np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(qi, np.int64),
            np.ascontiguousarray(ti, np.int64), centroids, normals, radii,
            np.ascontiguousarray(bound, dtype=np.float64))
    if HAVE_NUMBA:  # else the same bound with NumPy (tests/contact/test_surface.py)
        return _keep_kernel(*args)
    return _keep_numpy(*args)
