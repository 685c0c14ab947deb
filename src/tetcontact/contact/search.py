"""Exact fixed-radius neighbour search on a ``cKDTree`` returning flat (query, item) pairs.

``cKDTree.query_ball_point`` returns Python lists per query; a k-nearest query with
``distance_upper_bound`` returns arrays, and escalating ``k`` for the rows that came back
full makes it exact (the same pairs as the ball query), with array-only post-processing.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["ball_pairs"]

# Queries whose radii differ by less than this factor share one tree call (the tree takes
# one scalar bound per call; pairs beyond each query's own radius are filtered exactly).
_RADIUS_BIN_FACTOR = 1.25


def ball_pairs(
    tree: cKDTree, q: np.ndarray, radius: np.ndarray | float, k0: int = 32
) -> tuple[np.ndarray, np.ndarray]:
    """All (query, tree point) pairs with ``|q[qi] - tree.data[ti]| <= radius[qi]``.

    Args:
        tree: KD-tree over ``n`` points.
        q: Query points [m] ``shape=(k, 3)``.
        radius: Search radius [m], scalar or ``shape=(k,)``.
        k0: Neighbours asked for in the first round (multiplied by 4 for rows that fill).

    Returns:
        ``(qi, ti)`` int64 arrays of equal length, grouped by query (ascending ``qi``):
        exactly the pairs of a brute-force distance test, no more, no fewer.
    """
    q = np.asarray(q, dtype=np.float64)
    k = q.shape[0]
    rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (k,))
    if k == 0 or tree.n == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    out_q: list[np.ndarray] = []
    out_t: list[np.ndarray] = []
    # Bin the queries by radius (a handful of bins, not a loop over points).
    order = np.argsort(rad, kind="stable")
    r_sorted = rad[order]
    start = 0
    while start < k:
        limit = max(r_sorted[start] * _RADIUS_BIN_FACTOR, r_sorted[start] + 1e-300)
        stop = int(np.searchsorted(r_sorted, limit, side="right"))
        stop = max(stop, start + 1)
        idx = order[start:stop]
        qi, ti = _pairs_fixed_bound(tree, q[idx], rad[idx], float(r_sorted[stop - 1]), k0)
        out_q.append(idx[qi])
        out_t.append(ti)
        start = stop
    qi = np.concatenate(out_q)
    ti = np.concatenate(out_t)
    srt = np.argsort(qi, kind="stable")
    return qi[srt], ti[srt]


def _pairs_fixed_bound(
    tree: cKDTree, q: np.ndarray, rad: np.ndarray, bound: float, k0: int
) -> tuple[np.ndarray, np.ndarray]:
    n = tree.n
    # distance_upper_bound is a strict '<'; widen slightly and filter exactly below.
    upper = bound * (1.0 + 1e-12) + 1e-300
    pending = np.arange(q.shape[0])
    kk = max(1, min(k0, n))
    out_q: list[np.ndarray] = []
    out_t: list[np.ndarray] = []
    while pending.size:
        kk = min(kk, n)
        d, j = tree.query(q[pending], k=kk, distance_upper_bound=upper)
        d = d.reshape(pending.size, kk)
        j = j.reshape(pending.size, kk)
        # A row is complete when its last slot is empty (fewer than kk within the bound).
        done = ~np.isfinite(d[:, -1]) | (kk == n)
        dd, jj = d[done], j[done]
        valid = dd <= rad[pending[done]][:, None]  # inf (empty slot) fails too
        out_q.append(np.repeat(pending[done], valid.sum(axis=1)))
        out_t.append(jj[valid])
        pending = pending[~done]
        kk *= 4
    return np.concatenate(out_q).astype(np.int64), np.concatenate(out_t).astype(np.int64)
