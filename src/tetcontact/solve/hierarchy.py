"""Smoothed-aggregation AMG hierarchy from pyamg's building blocks.

The same method as ``pyamg.smoothed_aggregation_solver(A, B, strength=("symmetric",
{"theta": 0.0}), smooth="jacobi", improve_candidates=None)``: symmetric strength of
connection, standard aggregation, tentative prolongator fitted to the near-null space B,
one damped-Jacobi smoothing step P = (I - omega/rho D^-1 A) T with omega = 4/3, Galerkin
coarse operators R A P with R = P^T, levels until ``max_coarse`` block rows.

One step differs: rho(D^-1 A) comes from a 15-step Lanczos iteration on the symmetric
D^-1/2 A D^-1/2 from a fixed start vector, instead of pyamg's non-symmetric Arnoldi with
up to five restarts from a random vector. That estimate was ~60 % of the setup on the
two-balls source (docs/performance.md); the hierarchy is now a deterministic function of
A (no global random state to seed).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import element_for_cells

#: The coarsest level's direct solve: SuperLU in its symmetric mode (the coarse operators
#: are Galerkin products of SPD matrices), the MMD ordering of A^T + A and the diagonal
#: as pivot; pyamg's default (COLAMD, partial pivoting) factors with 30 % more fill
#: (docs/performance.md, "The coarse solve").
COARSE_SOLVER = ("splu", {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0,
                          "options": {"SymmetricMode": True}})

__all__ = ["COARSE_SOLVER", "smoothed_aggregation", "spectral_radius_dinv_a", "p1_interpolation",
           "p1_dof_interpolation", "with_p_coarsening", "install_smoothers"]

#: pyamg's smoother of every level unless the caller names one (pyamg's own default)
DEFAULT_SMOOTHER = ("block_gauss_seidel", {"sweep": "symmetric"})


def spectral_radius_dinv_a(A: sp.spmatrix, dinv: np.ndarray, steps: int = 15) -> float:
    """Largest eigenvalue of D^-1 A (A SPD, ``dinv`` = 1/diag(A)) by Lanczos on
    D^-1/2 A D^-1/2: the largest Ritz value of ``steps`` steps (a lower bound, within
    ~1 % at 15 steps on elasticity matrices), from a fixed pseudo-random start."""
    n = A.shape[0]
    s = np.sqrt(dinv)
    v = np.random.default_rng(12345).random(n)
    v /= np.linalg.norm(v)
    v_prev = np.zeros(n)
    alpha: list[float] = []
    beta: list[float] = []
    b = 0.0
    for _ in range(min(steps, n)):
        w = s * (A @ (s * v)) - b * v_prev
        a = float(w @ v)
        w -= a * v
        alpha.append(a)
        b = float(np.linalg.norm(w))
        if b <= 1e-12 * abs(a):
            break
        beta.append(b)
        v_prev, v = v, w / b
    k = len(alpha)
    T = np.diag(alpha) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
    return float(np.linalg.eigvalsh(T)[-1])


def smoothed_aggregation(A: sp.spmatrix, B: np.ndarray, max_coarse: int = 300,
                         max_levels: int = 10, presmoother=None, postsmoother=None,
                         smoothers: bool = True, parts: np.ndarray | None = None):
    """A pyamg ``MultilevelSolver`` (coarse grid solved by ``COARSE_SOLVER``) for SPD ``A``.

    Args:
        A: CSR or BSR (square blocks: aggregation on block rows, e.g. nodes).
        B: Near-null space ``(N, k)`` (rigid-body modes for elasticity).
        max_coarse: Stop coarsening at this many block rows.
        presmoother, postsmoother: pyamg smoother specifications (default symmetric
            block Gauss-Seidel, as pyamg's).
        smoothers: Set pyamg's smoothers up now; False: only when
            ``install_smoothers`` is called (a caller with its own compiled sweeps
            skips pyamg's inverses of every diagonal block).
        parts: The part (body) of each row of ``A`` ``(N,)`` int, or None: the strength
            graph keeps only connections within a part, at every level (an aggregate is
            of one part, so is its coarse row), as bodies tied by frictionless contact
            rows slide relative to each other and an aggregate across them cannot
            represent that (docs/performance.md, "One near-null space for all bodies").
    """
    from pyamg.aggregation import fit_candidates, standard_aggregation
    from pyamg.multilevel import MultilevelSolver
    from pyamg.strength import symmetric_strength_of_connection

    def blocks(M) -> int:
        return M.blocksize[0] if M.format == "bsr" else 1

    A.symmetry = "symmetric"
    B = np.asarray(B, dtype=np.float64).reshape(A.shape[0], -1)
    levels = [MultilevelSolver.Level()]
    levels[-1].A, levels[-1].B = A, B
    # the part of each block row of the level
    labels = None if parts is None else np.asarray(parts)[::blocks(A)]
    while len(levels) < max_levels and A.shape[0] // blocks(A) > max_coarse:
        C = symmetric_strength_of_connection(A, theta=0.0)
        if labels is not None:
            C = _within_parts(C, labels)
        AggOp, _ = standard_aggregation(C)
        if AggOp.shape[1] == 0 or AggOp.shape[1] == AggOp.shape[0]:
            break  # nothing to coarsen
        if labels is not None:
            labels = _aggregate_parts(AggOp, labels)
        T, B = fit_candidates(AggOp, B)
        d = A.diagonal()
        dinv = np.where(d != 0, 1.0 / np.where(d != 0, d, 1.0), 0.0)
        rho = spectral_radius_dinv_a(A, dinv)
        DinvA = sp.diags(dinv) @ A
        if A.format == "bsr":
            DinvA = DinvA.tobsr(blocksize=A.blocksize)
        P = T - (4.0 / 3.0 / rho) * (DinvA @ T)
        if T.format == "bsr":
            P = P.tobsr(blocksize=T.blocksize)
        R = P.T
        if R.format == "bsr" and P.format == "bsr":
            R = R.tobsr(blocksize=(P.blocksize[1], P.blocksize[0]))
        levels[-1].P, levels[-1].R, levels[-1].AggOp = P, R, AggOp
        A = R @ A @ P
        if A.format != "bsr" and T.format == "bsr":
            A = A.tobsr(blocksize=(T.blocksize[1], T.blocksize[1]))
        A.symmetry = "symmetric"
        levels.append(MultilevelSolver.Level())
        levels[-1].A, levels[-1].B = A, B
    ml = MultilevelSolver(levels, coarse_solver=COARSE_SOLVER)
    return _with_smoothers(ml, presmoother, postsmoother, smoothers)


def _within_parts(C: sp.csr_matrix, labels: np.ndarray) -> sp.csr_matrix:
    """The strength graph ``C`` ``(n, n)`` without its entries between rows of
    different ``labels`` ``(n,)``."""
    C = C.tocsr()
    rows = np.repeat(np.arange(C.shape[0]), np.diff(C.indptr))
    keep = labels[rows] == labels[C.indices]
    if keep.all():
        return C
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=C.shape[0]))])
    return sp.csr_matrix((C.data[keep], C.indices[keep], indptr), shape=C.shape)


def _aggregate_parts(AggOp: sp.csr_matrix, labels: np.ndarray) -> np.ndarray:
    """The part of each aggregate ``(AggOp.shape[1],)`` from its rows' ``labels``
    (one part per aggregate, as the strength graph was cut by parts; an aggregate with no
    row, if any, gets part 0)."""
    AggOp = AggOp.tocsr()
    rows = np.repeat(np.arange(AggOp.shape[0]), np.diff(AggOp.indptr))
    out = np.zeros(AggOp.shape[1], dtype=np.asarray(labels).dtype)
    out[AggOp.indices] = labels[rows]
    return out


def _with_smoothers(ml, presmoother, postsmoother, now: bool):
    """``ml`` with its smoother specifications recorded, installed if ``now``."""
    ml.smoother_specs = (presmoother or DEFAULT_SMOOTHER, postsmoother or DEFAULT_SMOOTHER)
    ml.smoothers_installed = False
    if now:
        install_smoothers(ml)
    return ml


def install_smoothers(ml) -> None:
    """pyamg's smoothers on every level of a hierarchy of this module, from the
    specifications it was built with (once; a no-op for one pyamg built itself)."""
    from pyamg.relaxation.smoothing import change_smoothers

    if getattr(ml, "smoother_specs", None) is None or ml.smoothers_installed:
        return
    change_smoothers(ml, *ml.smoother_specs)
    ml.smoothers_installed = True


def p1_interpolation(cells: np.ndarray, n_nodes: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """Node interpolation from the corner nodes of a mesh with mid-edge nodes (tet10) to
    all its nodes.

    Returns ``(Pn, corners)``: ``corners`` the sorted corner-node indices ``(n1,)``, and
    ``Pn`` ``(n_nodes, n1)`` with a 1 from each corner to itself and 1/2 from the two
    end corners of each mid-edge node (the element's ``edges`` and ``edge_nodes``): the
    linear (tet4) field of the corners. Nodes in no element get empty rows.
    """
    cells = np.asarray(cells)
    element = element_for_cells(cells)
    corners = np.unique(cells[:, :element.n_corners])
    coarse = np.full(n_nodes, -1, dtype=np.int64)
    coarse[corners] = np.arange(corners.size)
    mids = cells[:, element.edge_nodes].ravel()
    # (m * edges, 2), same order as mids
    ends = cells[:, element.edges[:element.edge_nodes.size]].reshape(-1, 2)
    mids, first = np.unique(mids, return_index=True)
    ends = ends[first]
    rows = np.r_[corners, mids, mids]
    cols = np.r_[coarse[corners], coarse[ends[:, 0]], coarse[ends[:, 1]]]
    vals = np.r_[np.ones(corners.size), np.full(2 * mids.size, 0.5)]
    Pn = sp.csr_matrix((vals, (rows, cols)), shape=(n_nodes, corners.size))
    return Pn, corners


def p1_dof_interpolation(cells: np.ndarray, n_nodes: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """``p1_interpolation`` on DOFs: ``(P (3 n_nodes, 3 n1), cdofs (3 n1,))``, the same
    weights for each of the three components, ``cdofs`` the corner nodes' DOFs."""
    Pn, corners = p1_interpolation(cells, n_nodes)
    cdofs = (3 * corners[:, None] + np.arange(3)).ravel()
    return sp.kron(Pn, np.eye(3), format="csr"), cdofs


def with_p_coarsening(A: sp.bsr_matrix, P: sp.spmatrix, B_coarse: np.ndarray,
                      max_coarse: int = 300, presmoother=None, postsmoother=None,
                      smoothers: bool = True, parts: np.ndarray | None = None):
    """A hierarchy for quadratic elements: the first coarsening is the fixed
    interpolation ``P`` from the linear (corner-node) field, the rest is
    ``smoothed_aggregation`` of the Galerkin operator P^T A P with the near-null space
    ``B_coarse`` (rigid-body modes of the corner nodes). Smoothed aggregation applied to
    tet10 directly aggregates corner and mid-edge nodes alike and needs several times the
    CG iterations (docs/performance.md). ``smoothers``, ``parts`` (of A's rows): as
    ``smoothed_aggregation``'s."""
    from pyamg.multilevel import MultilevelSolver

    parts_c = None
    if parts is not None:  # a coarse DOF's part: that of a fine DOF it interpolates to
        Pc = sp.coo_matrix(P)
        parts_c = np.zeros(P.shape[1], dtype=np.asarray(parts).dtype)
        parts_c[Pc.col] = np.asarray(parts)[Pc.row]

    P = sp.bsr_matrix(P).tobsr(blocksize=(3, 3)) if P.shape[1] % 3 == 0 else sp.csr_matrix(P)
    R = P.T.tobsr(blocksize=(3, 3)) if P.format == "bsr" else P.T.tocsr()
    A.symmetry = "symmetric"
    Ac = R @ A @ P
    if Ac.format != "bsr":
        Ac = sp.bsr_matrix(Ac).tobsr(blocksize=(3, 3))
    Ac.sort_indices()
    sub = smoothed_aggregation(Ac, B_coarse, max_coarse, smoothers=False, parts=parts_c)
    top = MultilevelSolver.Level()
    top.A, top.P, top.R = A, P, R
    ml = MultilevelSolver([top] + list(sub.levels), coarse_solver=COARSE_SOLVER)
    return _with_smoothers(ml, presmoother, postsmoother, smoothers)
