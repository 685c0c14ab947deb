"""The linear system of a dual mortar step: the bodies' stiffness with the active
multiplier rows (and friction's stick rows) as constraints ``C u = c``
(``stepping/mortar.py``'s module text has the method; this module solves one system).

Two ways to impose ``C_A u = c_A`` (:data:`METHODS`):

- ``"eliminate"`` (the default; tet4 slaves: D diagonal; tet10 slaves: diagonal in the
  hierarchical basis ``u = H u_hat``, :func:`hierarchical_basis`): every active slave
  node's DOFs are expressed in its frame (n_j, t1, t2), ``u = H R u'``; its normal DOF
  ``u'_jn = (c_j - C'_j,rest u'_rest) / d_j`` depends on master DOFs (and its facets'
  bubbles) only, no other active node's normal DOF, so ``u' = T w`` with T the identity
  plus the row ``-C'_j,rest / d_j`` at the eliminated DOF and ``w_e = c_j / d_j``
  prescribed. ``T^T R^T H^T K H R T`` is solved by ``DirichletSolver`` (prescribed: the
  driven DOFs and the w_e; nodal frames R), whose free block is symmetric positive
  definite: every backend applies. The AMG near-null space is the rigid-body modes of
  each deformable body (6 per body, zero on the other bodies) in the H-transformed DOFs,
  which the solver rotates by R and cuts to its free rows. The pressure is the reaction
  of the prescribed w_e over d_j.
- ``"saddle"`` (a cross-check): the saddle-point system
  ``[[K_ff, C_f^T], [C_f, 0]] [u_f, lambda] = [-K_fd u_d, c - C_d u_d]`` with the nodal
  D by a sparse LU (SuperLU, symmetric indefinite: no AMG); the same answers to
  round-off (tested). ``"auto"`` is ``eliminate``.

A node active as slave in two pairs (its normal DOF would be eliminated twice), or a
master node of one pair that is an eliminated slave node of another (a constraint row
would hold another eliminated DOF), stops the run with ``RunFailure``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.contact.mortar import MortarCoupling
from tetcontact.errors import InputError, RunFailure
from tetcontact.model import DEFORMABLE, Problem
from tetcontact.solve.base import SingularSystemError, rigid_body_modes
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.solve.hints import SolverHints, frames_matrix
from tetcontact.solve.rigid import MODE_NAMES, RigidMotionFree, free_rigid_motion
from tetcontact.stepping.mortar_pair import MortarPair

__all__ = ["METHODS", "MortarSystem", "hierarchical_basis"]

METHODS = ("auto", "eliminate", "saddle")


def _congruence(K: sp.csr_matrix, Q: sp.csr_matrix) -> sp.csr_matrix:
    """``Q^T K Q`` ``(N, N)`` for symmetric ``K`` and a ``Q`` that differs from the identity
    in few rows (the active slave nodes' frames and eliminated rows, the hierarchical
    mid-edge nodes): with E = Q - I, ``K + K E + (K E)^T + E^T K E``, where each product
    has a factor of few rows or columns, instead of four general products of N x N
    matrices (docs/performance.md, "One near-null space for all bodies ...", 6)."""
    E = (Q - sp.identity(Q.shape[0], format="csr")).tocsr()
    E.eliminate_zeros()
    KE = (K @ E).tocsr()
    return (K + (KE + KE.T + E.T @ KE)).tocsr()  # one addition of K's size


def hierarchical_basis(problem: Problem, pairs: Sequence[MortarPair]
                   ) -> tuple[sp.csr_matrix, set[str]]:
    """``u = H u_hat`` ``(N, N)``: identity, except that each mid-edge node m of a
    slave facet (of any of ``pairs``; tri6) has ``u_m = u_hat_m + (u_hat_a + u_hat_b) / 2``
    (a, b the corners of its edge): the bubble value. Identity for slave facets without
    mid-edge nodes (tri3). Also the names of the bodies with such nodes."""
    H = sp.identity(problem.dofmap.n_dofs, format="csr")
    dm = problem.dofmap
    rows, cols, seen, bodies = [], [], set(), set()
    for p in pairs:
        fac = p.slave_facet
        if not fac.edge_nodes.size or not p.fs.size or p.sb.name in seen:
            continue  # a body's slave facets are the same in each of its pairs
        seen.add(p.sb.name)
        bodies.add(p.sb.name)
        mid = p.fs[:, fac.edge_nodes].ravel()
        ends = p.fs[:, fac.edges.ravel()].reshape(-1, 2)
        mid, first = np.unique(mid, return_index=True)
        ends = ends[first]
        for comp in range(3):
            gm = dm.to_global(p.sb.name, 3 * mid + comp)
            for k in range(2):
                rows.append(gm)
                cols.append(dm.to_global(p.sb.name, 3 * ends[:, k] + comp))
    if not rows:
        return H, bodies
    r, c = np.concatenate(rows), np.concatenate(cols)
    return (H + sp.csr_matrix((np.full(r.size, 0.5), (r, c)), shape=H.shape)).tocsr(), \
        bodies


class MortarSystem:
    """The constrained system of the mortar stepper's pairs (module text).

    Args:
        problem: The stepper's problem (its ``dofmap``: the global DOFs, ``N`` of them).
        pairs: The stepper's pairs, in its order.
        d_dofs: The driven global DOFs, sorted ``(n_d,)``.
        method: ``"eliminate"`` or ``"saddle"`` (module text).
        backend: The linear solver of ``"eliminate"`` (``solve.base.choose_backend``).
        share: A distributed run's share of the bodies (None: one process).
        held: Names of the deformable bodies held by contact only (their six rigid-body
            modes are checked at every solve: :meth:`check_held`).

    Attributes:
        H: The hierarchical basis ``u = H u_hat`` ``(N, N)`` (:func:`hierarchical_basis`).
        h_bodies: The names of the bodies with hierarchical DOFs.
        solver: The ``DirichletSolver`` over every deformable body's nodes (global
            numbering) of the ``eliminate`` method.
    """

    def __init__(self, problem: Problem, pairs: Sequence[MortarPair], d_dofs: np.ndarray,
                 method: str, backend: str, share=None, held: set[str] | frozenset = frozenset(),
                 carried_frames: bool = False):
        self.problem = problem
        # the active nodes' tangents carried from solve to solve within a step
        # (``tangents``; frictionless only: friction's stick rows are in tangent_basis's
        # frames)
        self.carried_frames = carried_frames
        self._frames: tuple[np.ndarray, np.ndarray] | None = None  # (nodes, t1) last solve
        self.pairs = list(pairs)
        self.N = problem.dofmap.n_dofs
        self.d_dofs = d_dofs
        self.method = method
        self.backend = backend
        # the rigid-body modes of the bodies held by contact only, with the bodies'
        # names; None: every body held by its driven DOFs
        self.held_modes = self._modes_of([b.name for b in problem.bodies if b.name in held]) \
            if held else None
        self.H, self.h_bodies = hierarchical_basis(problem, self.pairs)
        # the AMG near-null space (``rigid_modes``), built at the first hierarchy
        self._modes: np.ndarray | None = None
        pts = [b.mesh.points for b in problem.bodies if b.kind == DEFORMABLE]
        self.solver = DirichletSolver(np.vstack(pts), backend, share=share)

    def reset(self) -> None:
        """Drop the backend (its AMG hierarchy, warm start) and the carried frames."""
        self.solver.reset(backend=True)
        self._frames = None

    def constraints(self, cs: list[MortarCoupling], rows: list[np.ndarray], t: float,
                    hierarchical: bool = False) -> tuple[sp.csr_matrix, np.ndarray]:
        """``C (a, N)`` and ``c (a,)`` [m^3] of the multiplier rows ``rows[k]`` of each
        pair's ``cs[k]``, pair after pair; ``hierarchical``: C in the hierarchical DOFs
        (``C H``, :func:`hierarchical_basis`)."""
        dm = self.problem.dofmap
        ri, ci, vi = [], [], []  # the entries in C's own DOFs
        mi, mj, mv = [], [], []  # master entries on hierarchical DOFs (times H below)
        cvs = []
        start = 0
        for p, c, r in zip(self.pairs, cs, rows, strict=True):
            n = c.normals[r]
            Ds = (c.D_hier if hierarchical else c.D_full)[r].tocoo()
            Mm = c.M[r].tocoo()
            X_s, X_m = p.sb.mesh.points, p.mb.mesh.points
            xm_rigid = X_m + p.mb.translation(t)
            on_h = hierarchical and p.mb.name in self.h_bodies
            for comp in range(3):
                ri.append(start + Ds.row)
                ci.append(dm.to_global(p.sb.name, 3 * Ds.col + comp))
                vi.append(Ds.data * n[Ds.row, comp])
                if p.mb.kind == DEFORMABLE:
                    (mi if on_h else ri).append(start + Mm.row)
                    (mj if on_h else ci).append(dm.to_global(p.mb.name, 3 * Mm.col + comp))
                    (mv if on_h else vi).append(-Mm.data * n[Mm.row, comp])
            Xm = X_m if p.mb.kind == DEFORMABLE else xm_rigid
            cvs.append(np.einsum("ij,ij->i", n, c.M[r] @ Xm - c.D_full[r] @ X_s))
            start += r.size
        C = sp.csr_matrix((np.concatenate(vi), (np.concatenate(ri), np.concatenate(ci))),
                          shape=(start, self.N))
        if mi:  # a master that is a tri6 slave of another pair: its DOFs are hierarchical
            Cm = sp.csr_matrix((np.concatenate(mv), (np.concatenate(mi), np.concatenate(mj))),
                               shape=(start, self.N))
            C = (C + Cm @ self.H).tocsr()
        return C, np.concatenate(cvs)

    def _modes_of(self, names: list[str]) -> tuple[np.ndarray, list[str]]:
        """The six rigid-body modes of each body in ``names`` ``(N, 6 k)`` (zero off the
        body) and the names."""
        B = np.zeros((self.N, 6 * len(names)))
        for i, name in enumerate(names):
            b = self.problem.body(name)
            B[b.dofs.start:b.dofs.stop, 6 * i:6 * i + 6] = rigid_body_modes(b.mesh.points)
        return B, list(names)

    def check_held(self, C: sp.csr_matrix, step: int, frictional: bool) -> None:
        """Refuse a system that leaves a body held by contact only free to move as a rigid
        body: its driven DOFs and the constraint rows ``C`` (the active normal rows, and
        friction's stick rows) must hold all six of its modes. A frictionless or slipping
        contact holds the normal direction only; without this check the iterative solve
        of the singular system returns one of its solutions, a drift from step to step.

        ``step``: the step solved (its number in the message); ``frictional``: whether a
        pair has friction (said in the message).

        Raises:
            InputError: a free rigid-body motion (one line naming the body and the motion).
        """
        B, names = self.held_modes
        # the rows of C are in the hierarchical DOFs: u = H u_hat, H^-1 = 2 I - H
        Bh = 2.0 * B - self.H @ B if (self.h_bodies and self.method == "eliminate") else B
        n_d = self.d_dofs.size
        S = sp.csr_matrix((np.ones(n_d), (np.arange(n_d), self.d_dofs)), shape=(n_d, self.N))
        v = free_rigid_motion(Bh, sp.vstack([S, C], format="csr"))
        if v is None:
            return
        k = int(np.argmax([np.linalg.norm(v[6 * i:6 * i + 6]) for i in range(len(names))]))
        mode = MODE_NAMES[int(np.argmax(np.abs(v[6 * k:6 * k + 6])))]
        raise InputError(
            f"the mortar system is singular at step {step}: body '{names[k]}' is "
            f"free to move as a rigid body ({mode}): neither its driven DOFs nor the active "
            "contact hold it (a frictionless or slipping contact holds the normal direction "
            f"only); prescribe that motion in a [[bodies.boundary]] entry of '{names[k]}'"
            + ("" if not frictional else " (a body held sideways by friction alone is "
               "not available yet: nodes that come into contact start slipping)"))

    def rigid_modes(self) -> np.ndarray:
        """The AMG near-null space ``(N, 6)``: the rigid-body modes of the deformable bodies
        taken as one (centred and scaled over all their points; zero on a rigid body's
        DOFs). Six columns, not six per body: an aggregate lies in one body or straddles a
        contact whose eliminated rows tie the two, and either way six modes span its
        rigid motions; six per body gave every coarse block six zero rows and columns
        (a singular diagonal block, so pyamg's pseudo-inverse sweep on a level of four
        times the entries: docs/performance.md, "One near-null space for all bodies").
        The PETSc backend keeps six per body ``(N, 6 k)`` (below)."""
        if self._modes is None and self.backend == "petsc":
            # GAMG aggregates across bodies (it takes no parts): six modes per body, as
            # its aggregates that straddle a contact need both bodies' (with the six
            # modes of the bodies as one its preconditioner of a frictional system came
            # out indefinite, KSP reason -8)
            self._modes = self._modes_of(
                [b.name for b in self.problem.bodies if b.kind == DEFORMABLE])[0]
        if self._modes is None:
            # the solver's points: every deformable body's, in the problem's order
            modes = rigid_body_modes(self.solver.points)
            B = np.zeros((self.N, 6))
            row = 0
            for b in self.problem.of_kind(DEFORMABLE):
                n = b.dofs.stop - b.dofs.start
                B[b.dofs.start:b.dofs.stop] = modes[row:row + n]
                row += n
            self._modes = B
        return self._modes

    def eliminate(self, K: sp.csr_matrix, C: sp.csr_matrix, cv: np.ndarray, gnodes: np.ndarray,
                  normals: np.ndarray, d: np.ndarray, ud: np.ndarray, step: int,
                  rtol: float | None = None, f_ext: np.ndarray | None = None,
                  tangential: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Solve by eliminating the active slave normal DOFs (module text) at the global
        nodes ``gnodes (a,)``, with the nodal loads ``f_ext`` [N] ``(N,)`` (None: none)
        and the stiffness ``K`` ``(N, N)``, at step ``step``; ``tangential``: the rows of C after
        the a normal ones eliminate these rotated DOFs, with these weights d (friction's
        stick rows, stepping/mortar_friction.py); returns ``(u (N,), lambda (a + rows,))``."""
        blocks = np.tile(np.eye(3), (self.N // 3, 1, 1))
        uniq, counts = np.unique(gnodes, return_counts=True)
        if uniq.size != gnodes.size:
            raise RunFailure(f"mortar elimination at step {step}: "
                             f"{self.collision(uniq[counts > 1])} is active as a slave node "
                             "in two contact pairs; its normal DOF cannot be eliminated twice "
                             "(a body pressed from two sides at one node, or thinner than the "
                             "contact search, two element sizes plus the step's travel, which "
                             "pairs a face with the far side of the other body: refine its "
                             "mesh)")
        if gnodes.size:
            t1, t2 = self.tangents(gnodes, normals)
            blocks[gnodes] = np.stack([normals, t1, t2], axis=2)
        R = frames_matrix(blocks)
        H = self.H
        Cr = (C @ R).tocsr()  # C is in the hierarchical DOFs already
        e = 3 * gnodes  # eliminated (rotated normal) DOFs
        if tangential is not None:
            e, d = np.concatenate([e, tangential[0]]), np.concatenate([d, tangential[1]])
        keep = np.ones(self.N, dtype=bool)
        keep[e] = False
        Cc = Cr.tocoo()
        diag = np.zeros(e.size)
        on_e = Cc.col == e[Cc.row]
        np.add.at(diag, Cc.row[on_e], Cc.data[on_e])
        if gnodes.size and not np.allclose(diag, d, rtol=1e-12, atol=0.0):
            raise RunFailure("mortar elimination: an active slave normal DOF has a "
                             "coupling to another active node (D not diagonal)")
        rest = ~on_e
        if tangential is not None:
            # n . t_a round-off between the rows and DOFs of one node
            rest &= ~((Cc.col // 3 == e[Cc.row] // 3) & ~keep[Cc.col])
        if np.any(~keep[Cc.col[rest]]):
            clash = np.unique(Cc.col[rest][~keep[Cc.col[rest]]] // 3)
            raise RunFailure(
                f"mortar elimination at step {step}: a constraint row holds "
                f"another eliminated DOF ({self.collision(clash)} is a master node of one "
                "pair and an active slave node of another); give one of the pairs the other "
                "body as slave")
        # T (N, N): identity, and row e_j = -C'_j,rest / d_j besides its 1; u' = T w with
        # w_e = c_j / d_j prescribed: u'_e = (c_j - C'_j,rest w_rest) / d_j
        Ti = np.concatenate([np.arange(self.N), e[Cc.row[rest]]])
        Tj = np.concatenate([np.arange(self.N), Cc.col[rest]])
        Tv = np.concatenate([np.ones(self.N), -Cc.data[rest] / d[Cc.row[rest]]])
        T = sp.csr_matrix((Tv, (Ti, Tj)), shape=(self.N, self.N))
        HR = (H @ R).tocsr()
        A = _congruence(K, (HR @ T).tocsr())
        # driven DOFs: never at an active slave node or a mid-edge node of a slave
        # facet, so neither rotated nor transformed
        fixed = np.concatenate([self.d_dofs, e])
        vals = np.concatenate([ud, cv / d])
        B = self.rigid_modes()
        # near-null space in the H-transformed DOFs (the solver rotates it by R and cuts
        # it to its rows): H^-1 = 2 I - H ((H - I) maps corners to mid-edge nodes only)
        hints = SolverHints(near_null_space=lambda: 2.0 * B - H @ B, nodal_frames=R,
                            rtol=rtol, parts=self.parts)
        try:
            # the loads in the solved DOFs w (u = H R T w): T^T (H R)^T f
            forces = None if f_ext is None else T.T @ (HR.T @ f_ext)
            res = self.solver.solve(A, fixed, vals, hints=hints, forces=forces)
        except (RigidMotionFree, SingularSystemError):
            raise InputError(
                f"the mortar system is singular at step {step}: a body is not held "
                "against rigid-body motion by its driven DOFs and the active contact; "
                "prescribe more components or nodes") from None
        u = HR @ (T @ res.u)
        lam = -res.reactions[self.d_dofs.size:] / d  # the eliminated DOFs' reactions
        return u, lam

    def tangents(self, gnodes: np.ndarray, normals: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The tangents t1, t2 ``(a, 3)`` of the active nodes ``gnodes (a,)`` with unit
        ``normals (a, 3)``: ``tangent_basis``'s, or with ``carried_frames`` the last
        solve's t1 of a node active then, made orthogonal to its new normal. The axis
        ``tangent_basis`` picks switches where two components of n are equal (about any
        axis near the pole of two balls pressed along x), turning t1 by 90 degrees between
        two solves of one set: the rotated system then changes far more than the
        geometry, and a kept AMG hierarchy no longer fits it (docs/performance.md, "One
        near-null space for all bodies ...", 3)."""
        from tetcontact.contact.frames import tangent_basis

        t1, t2 = tangent_basis(normals)
        if not self.carried_frames:
            return t1, t2
        if self._frames is not None and self._frames[0].size:
            nodes, prev = self._frames
            at = np.minimum(np.searchsorted(nodes, gnodes), nodes.size - 1)
            had = nodes[at] == gnodes
            c = prev[at[had]]
            c = c - np.sum(c * normals[had], axis=1)[:, None] * normals[had]
            size = np.linalg.norm(c, axis=1)
            ok = size > 0.5  # (the normal turned by less than 60 degrees)
            idx = np.flatnonzero(had)[ok]
            t1[idx] = c[ok] / size[ok][:, None]
            t2[idx] = np.cross(normals[idx], t1[idx])
        order = np.argsort(gnodes)
        self._frames = (gnodes[order], t1[order])
        return t1, t2

    def parts(self) -> np.ndarray:
        """The body of each DOF ``(N,)`` int32 (its index in the problem): the AMG
        aggregates within a body (``SolverHints.parts``)."""
        parts = np.zeros(self.N, dtype=np.int32)
        for i, b in enumerate(self.problem.bodies):
            parts[b.dofs.start:b.dofs.stop] = i
        return parts

    def collision(self, gnodes: np.ndarray) -> str:
        """'node K of body NAME' of the first of the global nodes ``gnodes``."""
        body, local = self.problem.dofmap.to_local(3 * np.asarray(gnodes[:1]))
        return (f"node {int(local[0]) // 3} of body "
                f"{self.problem.bodies[int(body[0])].name!r}")

    def saddle(self, K: sp.csr_matrix, C: sp.csr_matrix, cv: np.ndarray, ud: np.ndarray,
               step: int, f_ext: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The saddle-point system by SuperLU with the stiffness ``K`` ``(N, N)`` at step
        ``step``; returns ``(u (N,), lambda (a,))``."""
        free = np.ones(self.N, dtype=bool)
        free[self.d_dofs] = False
        u = np.zeros(self.N)
        u[self.d_dofs] = ud
        Kf = K[free][:, free]
        Cf = C[:, free]
        a = C.shape[0]
        A = sp.bmat([[Kf, Cf.T], [Cf, None]], format="csc")
        rhs = np.concatenate([-(K @ u)[free], cv - C @ u])
        if f_ext is not None:
            rhs[:Kf.shape[0]] += f_ext[free]
        try:
            x = spla.splu(A, permc_spec="MMD_AT_PLUS_A").solve(rhs)
        except RuntimeError:
            raise InputError(
                f"the mortar system is singular at step {step}: a body is not held "
                "against rigid-body motion by its driven DOFs and the active contact, or "
                "two constraints coincide; prescribe more components or nodes") from None
        if not np.all(np.isfinite(x)):
            raise InputError(f"the mortar system is singular at step {step}")
        u[free] = x[:free.sum()]
        return u, x[free.sum():free.sum() + a]
