"""Coulomb friction in dual mortar pairs (linear and Neo-Hookean bodies): the tangential
law of the :class:`~tetcontact.stepping.mortar.MortarStepper`, called at four points of
its step (the stick rows and slip forces of a solve, the update after it, the set
changes, the commit) and by its results.

Per pair a friction coefficient mu (``[[contact]] friction``; 0: the pair is
frictionless and none of this runs for it; every pair 0: the stepper has no
:class:`MortarFriction` at all, its path is the frictionless one bit for bit). tet4
slaves only (the lumped D is diagonal in the nodal basis; a tet10 slave's is diagonal in
the hierarchical one, which the tangential rows do not follow: refused).

Weighted relative slip increment of multiplier node j over the step, with the integrals
of the solve (the same D, M as the normal gap), u0 / w0 the displacements at the start of
the step (a rigid master's: its translation over the step, ``Body.translation``):

    s_j = P_j (sum_k D_jk (u_k - u0_k)^slave - sum_k M_jk (w_k - w0_k)^master)  [m^3],

and the nodal slip ``s_j / d_j`` [m]. The contact multiplier of node j is
``Lambda_j = lambda_j n_j + lambda_t,j`` [Pa]: the slave receives ``-D^T Lambda``, the
master ``+M^T Lambda`` (so a pair's forces sum to zero). Coulomb's law at an active node:
``|lambda_t,j| <= mu lambda_j``; stick: ``s_j = 0``; slip: ``lambda_t,j = mu lambda_j
s_j / |s_j|`` (the slave's force opposes its slip).

- Stick nodes: the two rows ``t_a . (D u^s - M w^m) = t_a . (D u0^s - M w0^m)`` (a = 1,
  2; t1, t2 the tangents of the node's frame, ``contact.frames.tangent_basis`` of the
  normal the elimination uses) join the normal rows: with D diagonal their eliminated
  DOFs are the node's two rotated tangential DOFs, expressed in the master DOFs as the
  normal one is (``MortarStepper._solve_eliminate``); the saddle method takes them as
  further multiplier rows. Their multipliers are ``lambda_t``.
- Slip nodes: ``lambda_t,j = g_j d_j`` with the slip bound g_j = mu lambda_j [Pa] of the
  previous iterate and d_j the slip direction of the previous iterate, applied as nodal
  forces (slave ``-D^T``, master ``+M^T``) beside the loads, plus their linearization in
  the nodal slip as node-to-surface (``tangential.slip_block``): with
  ``B_j = [t1; t2] (D_j. on the slave DOFs, -M_j. on the master DOFs) / d_j`` (the nodal
  slip ``s_j = B_j u - b_j``, b_j its value at the step's start), the stiffness
  ``B_j^T k_j (I - d_j d_j^T) B_j`` joins K and ``B_j^T k_j (I - d_j d_j^T) b_j`` the
  forces (k_j = c_j G_j / |s_j| [N/m], G_j = d_j g_j the nodal bound, damped and capped by
  ``update_stick_slip`` at ``SPRING_CAP`` times the slave node's stiffness): symmetric
  positive semi-definite, coupling the slave node to its master nodes, zero at the fixed
  point (s_j parallel to d_j). Without it the directions were a plain fixed point and a
  stick zone ringed by slipping nodes (nu = 0.3 blocks moved 0.1 mm sideways) flipped its
  rim between stick and slip until exit 3; with it that step takes 21 solves in 10 outer
  iterations (docs/validation_mortar.md).

The iteration is the node-to-surface Coulomb one (stepping/coulomb.py) flattened into the
mortar active-set loop: after every solve the stick/slip sets are updated by the shared
rules (``tangential.update_stick_slip``, in nodal forces ``d_j lambda`` [N] and nodal
slips [m]: the hysteresis band ``STICK_BAND``, slip nodes at rest on the cone, slip
reversing -> stick, stick beyond the band -> slip); a node added to the normal set
sticks, a released one is neither. The bound is updated after every solve, so that it
converges with the sets and the gaps (docs/validation_mortar.md); a solve after which
the normal set, the gaps (within ``pen_tol``) and the stick/slip sets are unchanged
counts as an outer iteration, and the step is accepted there when the bound changed by at most
``BOUND_TOL`` of its largest value and no slip direction by more than
``DIRECTION_TOL``. The loop runs at most ``max_active_set_iterations +
MAX_OUTER_ITERATIONS`` solves, then one ``RunFailure`` that says so. (The normal set's
ping-pong guard is the search's, ``stepping/mortar.py``: a frozen node that pulls is let
go before the step is accepted.) The certificate adds the cone and stick-slip conditions
of every frictional pair (``certificate.certify_mortar``).

Finite strain (a Neo-Hookean body in the system, ``stepping/mortar_bodies.py``). Every
solve of the search is Newton's method at fixed integrals; the stick rows are rows of its
constraints C (each correction meets them exactly), the slip forces part of its f_ext and
their stiffness ``B^T k (I - d d^T) B`` the ``spring`` of ``MortarBodies.newton`` (in the
residual as ``-E u`` and in every tangent K_T(u) + E). The slip is measured as the
node-to-surface finite-strain friction measures it (stepping/finite_friction.py): the
motion of the slave's material point against the master's material point it was on at
the start of the (sub-)step (its anchor), in the current tangent plane. The anchor of
node j is the master point ``A_j x^m`` with ``A_j = M0_j / d0_j``, the integrals at the
start's positions (``_anchor_weights``; nodes without overlap there: the current
``M_j / d_j``), carried by the master as it deforms and moves:

    s_j = P_j ((u_j - u0_j) - A_j (w - w0)^master)   [m]  (the weights W_j = d_j A_j)

Under a rigid motion superposed on both bodies (rotation R) it is R times the slip
without it (tested: 0.3 rad), while the small-strain measure above weights the master's
motion at the current integrals, ``M_j / d_j``: the master points under j *now*, so a
slip delta reads ``P delta`` instead of ``R delta``. (For a rigid master, which
translates, both are the same translation.) The rows keep the current D, M (the
forces reach the master through the current integrals, as the normal ones and the
results' forces do), so the step's start value of a row becomes
``t . (D u0^s - M w0 + (W - M)(w_lag - w0))``, with w_lag the master displacement of the
last solve (the integrals of a solve are those of the last solution): at the accepted
solution the rows are ``t . W``-exact, ``s_j = 0`` at a stick node. As in the small-strain
law, a node that touches within the step counts the whole step's tangential motion.
Sub-steps (cut-backs) are steps here: each begins, iterates and commits the friction
(``outer`` holds one entry per sub-step). A failed Newton solve is cut back (below the
smallest sub-step: ``RunFailure``, exit 3); a friction that does not settle within the
solves of :meth:`MortarFriction.limit` stops the run at once (``RunFailure``, exit 3:
as the frictionless search's failure, ``finite_strain.cut_back`` does not retry it).

State (resume): one :class:`~tetcontact.stepping.tangential.FrictionState` over every
pair's slave nodes, pair after pair (anchors: the slave displacement of the last step;
frictionless pairs: empty rows); the step's start u0 is the stepper's u (finite strain:
the anchor weights are the integrals at u0, recomputed at every (sub-)step's start, so
the resume is bitwise).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from tetcontact.contact.frames import tangent_basis
from tetcontact.errors import InputError, RunFailure
from tetcontact.io.history import PAIR_FRICTION_COLUMNS
from tetcontact.model import DEFORMABLE
from tetcontact.stepping.tangential import (
    BOUND_TOL,
    DIRECTION_TOL,
    MAX_OUTER_ITERATIONS,
    SPRING_CAP,
    FrictionState,
    friction_summary,
    settled_stick,
    slip_block,
    tangential_part,
    update_stick_slip,
)

__all__ = ["FRICTION_COLUMNS", "MortarFriction", "PairFriction"]

#: A frictional pair's history columns (after every pair's own, ``PAIR_`` prefixed;
#: defined beside the reader's, io/history.py).
FRICTION_COLUMNS = PAIR_FRICTION_COLUMNS


class PairFriction(NamedTuple):
    """One frictional pair after a step (:data:`FRICTION_COLUMNS`).

    Attributes:
        stick_nodes, slip_nodes: Active slave nodes that stick / slip.
        normal_force: ``|sum_j lambda_j d_j n_j|`` on the slave [N].
        tangential_force: ``|sum_j d_j lambda_t,j|`` on the slave [N].
        cone_violation: The pair's cone condition (``certificate.cone_violation``) [-].
        stick_slip: Largest nodal slip ``|s_j| / d_j`` of a stick node [m].
    """

    stick_nodes: int
    slip_nodes: int
    normal_force: float
    tangential_force: float
    cone_violation: float
    stick_slip: float


class MortarFriction:
    """Coulomb friction of the frictional pairs of a mortar stepper (module text).

    Args:
        st: The stepper (its pairs, DOF map and stiffness set up).
        mu: Friction coefficient of every pair, in the stepper's order.
    """

    def __init__(self, st, mu: Sequence[float]):
        self.mu = [float(m) for m in mu]
        if len(self.mu) != len(st.pairs):
            raise InputError(f"{len(self.mu)} friction coefficients for {len(st.pairs)} "
                             "mortar pairs")
        if st.hierarchical_bodies:
            raise InputError("Coulomb friction in a mortar pair needs tet4 slave bodies (a "
                             "tet10 slave's lumped D is diagonal only in the hierarchical "
                             "basis); use element = \"tet4\" or friction = 0")
        self.frictional = [k for k, m in enumerate(self.mu) if m > 0.0]
        sizes = [p.n for p in st.pairs]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.state = FrictionState(int(self.offsets[-1]))
        # each slave node's stiffness [N/m], at the first step: the sum over the ranks
        # of a distributed run is a collective, which the constructor (each rank builds
        # its stepper on its own, before the ranks meet at the first step) must not call
        self.k_node: list[np.ndarray] | None = None
        # a finite-strain system: the master's motion weighted at the anchors (module
        # text, "Finite strain")
        self.finite = not st.bodies.linear
        self.anchor_w: dict[int, sp.csr_matrix] = {}
        self.has_anchor: dict[int, np.ndarray] = {}

    def _node_stiffness(self, st) -> list[np.ndarray]:
        """Each pair's slave nodes' mean diagonal stiffness ``(n,)`` [N/m] (every rank's
        elements)."""
        dm = st.problem.dofmap
        diag = st.sum_ranks(st.K.diagonal())
        return [diag[dm.to_global(p.sb.name, np.arange(3 * p.n))].reshape(-1, 3)
                .mean(axis=1) for p in st.pairs]

    # ------------------------------------------------------------------ per step
    def begin(self, st, t: float, active: list[np.ndarray]) -> None:
        """The step's start: u0, the lagged bound g = mu lambda [Pa], the sets."""
        if self.k_node is None:
            self.k_node = self._node_stiffness(st)
        self.u0, self.t0, self.t = st.u.copy(), float(st.time), float(t)
        self.k = {}
        if self.finite:
            self._anchor_weights(st)
            self.u_lag = self.u0
        for k in self.frictional:
            p, sl = st.pairs[k], self._slice(k)
            n = p.n
            self.k[k] = {
                "stick": self.state.stick[sl] & active[k],
                "direction": self.state.direction[sl].copy(),
                "g": np.where(p.active, self.mu[k] * np.maximum(p.lam, 0.0), 0.0),
                "spring": self.state.initial_springs(SPRING_CAP * self.k_node[k], sl),
                "damp": np.ones(n),
                "last_dd": np.full(n, np.inf), "lam_t": np.zeros((n, 3)),
                "slip": np.zeros((n, 3)), "ft": np.zeros((n, 3)), "ftol": 0.0}
            # touching nodes the stepper starts active stick where they touch
            self.k[k]["stick"] |= active[k] & ~p.active
        self.outer, self.d_change, self.flips = 0, 0.0, 0
        self.change, self.scale = np.inf, 0.0

    def _anchor_weights(self, st) -> None:
        """Each frictional pair's anchor weights ``A_j = M0_j / d0_j`` ``(n_slave,
        n_master)`` (rows of the slave nodes that overlap the master at the (sub-)step's
        start, integrals at the start's positions) and which nodes have one ``(n_slave,)``
        (a deformable master only: a rigid master's rows of A and of M / d give the same
        translation)."""
        self.anchor_w, self.has_anchor = {}, {}
        frictional = [k for k in self.frictional if st.pairs[k].mb.kind == DEFORMABLE]
        if not frictional:
            return
        starts = st.couplings(st.u, st.time)
        for k in frictional:
            p, c0 = st.pairs[k], starts[k]
            ok = c0.d > 0.0
            A = (sp.diags(1.0 / c0.d[ok]) @ c0.M[ok]).tocoo()
            self.anchor_w[k] = sp.csr_matrix((A.data, (c0.nodes[ok][A.row], A.col)),
                                             shape=(p.n, p.mb.mesh.n_points))
            has = np.zeros(p.n, dtype=bool)
            has[c0.nodes[ok]] = True
            self.has_anchor[k] = has

    def _master_weights(self, k: int, c, r: np.ndarray | None = None) -> sp.csr_matrix:
        """The weights ``(r.size, n_master)`` [m^2] of the master's motion in the slip of
        pair k's rows ``r`` of the integrals ``c`` (None: every row): ``d_j A_j`` at a
        node with an anchor in a finite-strain system, else (and always at small strain)
        ``M_j``."""
        if k not in self.anchor_w:
            return c.M if r is None else c.M[r]
        r = np.arange(c.nodes.size) if r is None else r
        M = c.M[r]
        nodes = c.nodes[r]
        has = self.has_anchor[k][nodes]
        return (sp.diags(np.where(has, c.d[r], 0.0)) @ self.anchor_w[k][nodes]
                + sp.diags((~has).astype(np.float64)) @ M).tocsr()

    def limit(self, max_iter: int) -> int:
        """Solves per step before ``RunFailure`` (module text)."""
        self.max_iter = max_iter
        return max_iter + MAX_OUTER_ITERATIONS

    def limit_note(self, max_iter: int) -> str:
        """What :meth:`limit` is made of, for the failure message."""
        return (f" (run.max_active_set_iterations = {max_iter} plus {MAX_OUTER_ITERATIONS} "
                "for the friction's outer iterations)")

    def _slice(self, k: int) -> slice:
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def _master_motion(self, st, k: int, u: np.ndarray) -> np.ndarray:
        """Pair k's master displacement over the step ``(n_master, 3)`` [m] at ``u``."""
        p = st.pairs[k]
        if p.mb.kind != DEFORMABLE:
            return np.broadcast_to(p.mb.translation(self.t) - p.mb.translation(self.t0),
                                   p.mb.mesh.points.shape)
        dm = st.problem.dofmap
        return dm.split(u - self.u0)[p.mb.name].reshape(-1, 3)

    def _tangent_rows(self, st, k: int, c, r: np.ndarray, tv: np.ndarray
                      ) -> tuple[sp.csr_matrix, np.ndarray]:
        """The rows ``t . (D u^s - M w^m)`` of pair k's multiplier rows ``r`` ``(m,)``
        with the integrals ``c`` and tangents ``tv`` ``(m, 3)``: ``B (m, N)`` [m^2] and
        their value at the step's start ``t . (D u0^s - M w0^m)`` ``(m,)`` [m^3] (a rigid
        master: ``t . (D u0^s + M (t - t0) v)``, its motion being no DOF)."""
        dm = st.problem.dofmap
        p = st.pairs[k]
        Ds, Mm = c.D_full[r].tocoo(), c.M[r].tocoo()
        ri, ci, vi = [], [], []
        for comp in range(3):
            ri.append(Ds.row)
            ci.append(dm.to_global(p.sb.name, 3 * Ds.col + comp))
            vi.append(Ds.data * tv[Ds.row, comp])
            if p.mb.kind == DEFORMABLE:
                ri.append(Mm.row)
                ci.append(dm.to_global(p.mb.name, 3 * Mm.col + comp))
                vi.append(-Mm.data * tv[Mm.row, comp])
        B = sp.csr_matrix((np.concatenate(vi), (np.concatenate(ri), np.concatenate(ci))),
                          shape=(r.size, st.N))
        u0s = dm.split(self.u0)[p.sb.name].reshape(-1, 3)
        wm = self._master_motion(st, k, np.zeros(st.N) if p.mb.kind == DEFORMABLE else None)
        # deformable master: wm = -u0m; rigid: wm = (t - t0) v
        b = c.D_full[r] @ u0s + c.M[r] @ wm
        if k in self.anchor_w:
            # finite strain: the master's motion at the anchors, (W - M) lagged at the
            # last solve (module text, "Finite strain")
            b = b + (self._master_weights(k, c, r) - c.M[r]) @ self._master_motion(
                st, k, self.u_lag)
        return B, np.einsum("ij,ij->i", tv, b)

    def terms(self, st, cs, rows: list[np.ndarray], t: float
              ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                         sp.csr_matrix]:
        """The stick rows, slip forces and slip stiffness of a solve with the integrals
        ``cs`` and the normal rows ``rows``: ``C_t (2 s, N)``, ``c_t (2 s,)`` [m^3], their
        eliminated (rotated) global DOFs ``(2 s,)`` and weights d ``(2 s,)`` [m^2], the
        slip nodes' nodal forces ``(N,)`` [N] and their linearized slip stiffness
        ``(N, N)`` [N/m] (module text: ``B^T k (I - d d^T) B`` over the slip nodes, its
        constant part in the forces)."""
        dm = st.problem.dofmap
        Cs, cvs, es, ds = [], [], [], []
        f = np.zeros(st.N)
        E = sp.csr_matrix((st.N, st.N))
        for k in self.frictional:
            c, r, a, p = cs[k], rows[k], self.k[k], st.pairs[k]
            nodes = c.nodes[r]
            stick = a["stick"][nodes]
            t1, t2 = tangent_basis(c.normals[r]) if r.size else (np.zeros((0, 3)),) * 2
            # the applied tangential multipliers: stick from the solve, slip g d
            a["lam_t"][:] = 0.0
            sl = r[~stick]
            lt = a["g"][c.nodes[sl], None] * a["direction"][c.nodes[sl]]
            a["lam_t"][c.nodes[sl]] = lt
            Dsl, Msl = c.D_full[sl], c.M[sl]
            fs = -(Dsl.T @ lt)
            f[dm.to_global(p.sb.name, np.arange(3 * p.n))] += fs.ravel()
            if p.mb.kind == DEFORMABLE:
                f[dm.to_global(p.mb.name, np.arange(3 * p.mb.mesh.n_points))] += \
                    (Msl.T @ lt).ravel()
            if sl.size:
                # the slip force -g d linearized in the nodal slip s = (B u - b) / d_j
                # (tangential.slip_block: k (I - d d^T) in (t1, t2), zero at the fixed
                # point): stiffness B'^T k (I - d d^T) B', force B'^T k (I - d d^T) b'
                sn = c.nodes[sl]
                T1, T2 = np.zeros((p.n, 3)), np.zeros((p.n, 3))
                T1[sn], T2[sn] = t1[~stick], t2[~stick]
                blk = slip_block(sn, T1, T2, a["direction"], a["spring"], p.n)
                inv = sp.diags(1.0 / c.d[sl])
                B1, b1 = self._tangent_rows(st, k, c, sl, t1[~stick])
                B2, b2 = self._tangent_rows(st, k, c, sl, t2[~stick])
                B1, B2, b1, b2 = inv @ B1, inv @ B2, b1 / c.d[sl], b2 / c.d[sl]
                m11, m12, m22 = sp.diags(blk.m11), sp.diags(blk.m12), sp.diags(blk.m22)
                E = E + (B1.T @ (m11 @ B1 + m12 @ B2) + B2.T @ (m12 @ B1 + m22 @ B2))
                f += B1.T @ (blk.m11 * b1 + blk.m12 * b2) + B2.T @ (blk.m12 * b1
                                                                    + blk.m22 * b2)
            st_rows = r[stick]
            if not st_rows.size:
                continue
            for tv, off in ((t1[stick], 1), (t2[stick], 2)):
                B, b = self._tangent_rows(st, k, c, st_rows, tv)
                Cs.append(B)
                cvs.append(b)
                es.append(dm.to_global(p.sb.name, 3 * nodes[stick]) + off)
                ds.append(c.d[st_rows])
        E = E.tocsr()
        if not Cs:
            z = np.zeros(0)
            return sp.csr_matrix((0, st.N)), z, z.astype(np.int64), z, f, E
        return (sp.vstack(Cs, format="csr"), np.concatenate(cvs),
                np.concatenate(es).astype(np.int64), np.concatenate(ds), f, E)

    def after_solve(self, st, cs, rows: list[np.ndarray], u: np.ndarray,
                    lam: list[np.ndarray], lam_t: np.ndarray) -> bool:
        """The stick/slip update after a solve with the integrals ``cs`` (its stick
        multipliers ``lam_t``, t1 rows then t2 rows per pair, [Pa]); whether a set
        changed."""
        dm = st.problem.dofmap
        parts = dm.split(u - self.u0)
        changed = False
        start = 0
        self.d_change, self.flips = 0.0, 0
        for k in self.frictional:
            c, r, a, p = cs[k], rows[k], self.k[k], st.pairs[k]
            n = p.n
            nodes = c.nodes[r]
            stick = a["stick"][nodes]
            m = int(stick.sum())
            if m:
                t1, t2 = tangent_basis(c.normals[r[stick]])
                l1, l2 = lam_t[start:start + m], lam_t[start + m:start + 2 * m]
                a["lam_t"][nodes[stick]] = l1[:, None] * t1 + l2[:, None] * t2
                start += 2 * m
            d = np.zeros(n)
            d[c.nodes] = c.d
            # the nodal slip over the step [m] at the integrals of the solve
            ws = c.D_full @ parts[p.sb.name].reshape(-1, 3) - self._master_weights(
                k, c) @ self._master_motion(st, k, u)
            s = np.zeros((n, 3))
            ok = c.d > 0
            s[c.nodes[ok]] = tangential_part(ws[ok], c.normals[ok]) / c.d[ok, None]
            ft = -d[:, None] * a["lam_t"]  # the tangential nodal force on the slave [N]
            sn, sl = nodes[stick], nodes[~stick]
            ss = update_stick_slip(sn, sl, ft, a["g"] * d, lam[k] * d, s, self.k_node[k],
                                   SPRING_CAP * self.k_node[k], a["stick"], a["direction"],
                                   a["spring"], a["damp"], a["last_dd"])
            a["slip"], a["ft"], a["ftol"] = s, ft, ss.ftol
            self.d_change = max(self.d_change, ss.d_change)
            changed = changed or ss.changed
            self.flips += ss.to_slip.size + ss.to_stick.size
        if self.finite:
            self.u_lag = u
        return changed

    def set_change(self, k: int, release: np.ndarray, add: np.ndarray) -> None:
        """Pair k's normal set changes: a released node is neither stick nor slip; an
        added one has no bound yet: it slips along its slip of the last solve (frictionless
        until the next bound; held at its start it pulled the edge of a sliding block off
        and back in every other solve), or sticks when it has not moved."""
        a = self.k.get(k)
        if a is None:
            return
        a["stick"][release] = False
        a["direction"][release] = 0.0
        s = a["slip"][add]
        mag = np.linalg.norm(s, axis=1)
        moved = mag > 0.0
        a["stick"][add] = ~moved
        a["direction"][add] = np.where(moved[:, None], s / np.where(moved, mag, 1.0)[:, None],
                                       0.0)
        a["g"][add] = 0.0

    def bound_settled(self, st, active: list[np.ndarray], lam: list[np.ndarray],
                      outer: bool = True) -> bool:
        """The bound g = mu lambda updated after a solve (``outer``: the sets and gaps
        had settled, an outer iteration, counted); whether it and the directions meet
        ``BOUND_TOL``, ``DIRECTION_TOL``."""
        self.outer += int(outer)
        change = scale = 0.0
        for k in self.frictional:
            a = self.k[k]
            g = np.where(active[k], self.mu[k] * np.maximum(lam[k], 0.0), 0.0)
            change = max(change, float(np.abs(g - a["g"]).max()))
            scale = max(scale, float(g.max()))
            a["g"] = g
            if outer:  # a settled set's new bound: the directions' changes start afresh
                a["last_dd"][:] = np.inf
        self.change, self.scale = change, scale
        return change <= BOUND_TOL * scale and self.d_change <= DIRECTION_TOL

    def failure(self, step: int, t: float, solves: int) -> RunFailure:
        """The step's ``RunFailure`` after ``solves`` solves, the sets settled but not
        the friction."""
        bound = ("the sets and gaps never settled" if not self.outer else
                 f"the slip bound still changes by {self.change:.3g} Pa "
                 f"({self.change / max(self.scale, 1e-300):.3g} of its largest value)")
        return RunFailure(
            f"mortar Coulomb friction did not settle at step {step} (t = {t:g} s) after "
            f"{solves} solves{self.limit_note(self.max_iter)} and {self.outer} outer "
            f"iterations: {bound}, {self.flips} node(s) changing between stick and slip in "
            f"the last solve, slip directions by {self.d_change:.3g}; use smaller steps")

    def commit(self, st, active: list[np.ndarray]) -> None:
        """The accepted step into the state (stick: ``tangential.settled_stick``)."""
        n = int(self.offsets[-1])
        on = np.zeros(n, dtype=bool)
        stick = np.zeros(n, dtype=bool)
        slip = np.zeros((n, 3))
        bound = np.zeros(n)
        direction = np.zeros((n, 3))
        ft = np.zeros((n, 3))
        anchor = np.zeros((n, 3))
        parts = st.problem.dofmap.split(st.u)
        for k in self.frictional:
            a, sl, p = self.k[k], self._slice(k), st.pairs[k]
            c = p.last_coupling
            d = np.zeros(p.n)
            d[c.nodes] = c.d
            a["stick"] = settled_stick(a["stick"], active[k], a["slip"], self.k_node[k],
                                       a["ftol"])
            on[sl], stick[sl], slip[sl] = active[k], a["stick"], a["slip"]
            bound[sl], direction[sl], ft[sl] = a["g"] * d, a["direction"], a["ft"]
            anchor[sl] = parts[p.sb.name].reshape(-1, 3)
        self.state.commit(on, stick, slip, bound, direction, ft, anchor)
        self.state.outer = np.append(self.state.outer, self.outer)
        self.active = on

    # ------------------------------------------------------------------ results
    def multipliers(self, k: int, c) -> np.ndarray | None:
        """Pair k's tangential multipliers at ``c.nodes`` ``(s, 3)`` [Pa] (None:
        frictionless pair)."""
        if k not in self.frictional:
            return None
        return self.k[k]["lam_t"][c.nodes]

    def record(self, k: int, c, lam_c: np.ndarray, active: np.ndarray, floor: float
               ) -> tuple[PairFriction | None, dict | None]:
        """Pair k's :class:`PairFriction` and its certificate arrays (None: frictionless)."""
        if k not in self.frictional:
            return None, None
        from tetcontact.stepping.certificate import cone_violation, stick_slip

        a = self.k[k]
        fn = lam_c * c.d  # [N]
        ft = a["ft"][c.nodes]
        on = active[c.nodes]
        stick = a["stick"][c.nodes] & on
        cert = {"tangential": ft, "force_n": fn, "mu": self.mu[k], "active": on,
                "slip": a["slip"][c.nodes], "stick": stick}
        rec = PairFriction(
            int(stick.sum()), int((on & ~stick).sum()),
            float(np.linalg.norm((fn[:, None] * c.normals)[on].sum(axis=0))),
            float(np.linalg.norm(ft[on].sum(axis=0))),
            cone_violation(ft, fn, self.mu[k], on, floor),
            stick_slip(a["slip"][c.nodes], stick))
        return rec, cert

    def point_data(self, st) -> dict[str, dict[str, np.ndarray]]:
        """The VTU point data of each frictional pair's slave after the accepted step, by
        body, with the node-to-surface run's names and units (docs/scenario.md):
        ``contact_traction`` ``(n, 3)`` [Pa], the master's traction on the slave
        ``-(lambda_j n_j + lambda_t,j)`` at the active nodes (its ``contact_force`` over
        d_j, D being diagonal), zero elsewhere; ``stick`` ``(n,)`` int8, 1 at the active
        nodes that stick; ``slip`` ``(n,)`` [m], each node's accumulated slip (the
        state's, sum of ``|s_j| / d_j`` over its slipping steps). A body slave in two
        frictional pairs: the sum of theirs (``stick``: either)."""
        out: dict[str, dict[str, np.ndarray]] = {}
        for k in self.frictional:
            p, sl = st.pairs[k], self._slice(k)
            c = p.last_coupling
            on = p.active[c.nodes]
            traction = np.zeros((p.n, 3))
            traction[c.nodes[on]] = -(p.lam[c.nodes[on], None] * c.normals[on]
                                      + self.k[k]["lam_t"][c.nodes[on]])
            fields = {"contact_traction": traction,
                      "stick": (self.state.stick[sl] & p.active).astype(np.int8),
                      "slip": self.state.slip[sl].copy()}
            if p.sb.name in out:
                prev = out[p.sb.name]
                fields = {"contact_traction": prev["contact_traction"] + traction,
                          "stick": np.maximum(prev["stick"], fields["stick"]),
                          "slip": prev["slip"] + fields["slip"]}
            out[p.sb.name] = fields
        return out

    def summary(self, labels: Sequence[str]) -> dict:
        """summary.json's ``friction`` (``tangential.friction_summary`` over every
        frictional pair, mu the first's; ``pairs``: each frictional pair's mu, stick and
        slip nodes)."""
        on = getattr(self, "active", np.zeros(int(self.offsets[-1]), dtype=bool))
        out = friction_summary(self.state, self.mu[self.frictional[0]], on)
        fr = self.state
        out["pairs"] = [{"pair": labels[k], "mu": self.mu[k],
                         "stick_nodes": int((fr.stick & on)[self._slice(k)].sum()),
                         "slip_nodes": int((~fr.stick & on)[self._slice(k)].sum())}
                        for k in self.frictional]
        return out

    # ------------------------------------------------------------------ state
    def activate(self, active: np.ndarray) -> None:
        """After a resume (the state itself, :attr:`state`, is loaded by the stepper's
        layout, ``tangential.FRICTION_STATE``): the frictional pairs' nodes of the saved
        active set ``(n,)`` bool."""
        self.active = active & np.isin(np.arange(active.size), np.concatenate(
            [np.arange(self.offsets[k], self.offsets[k + 1]) for k in self.frictional]))
