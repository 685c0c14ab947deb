"""Frictionless dual mortar contact between two bodies (small strain), step by step.

The bodies of a :class:`~tetcontact.model.Problem` (two deformable bodies, or one
deformable and one rigid) are one system: the block-diagonal stiffness of the deformable
bodies (``DofMap.assemble_block_diagonal``, each K assembled once on its initial
coordinates X), the driven DOFs with their cumulative values ``u_d = t v``. One pair is
in contact: a *slave* surface carrying the multipliers and a *master* surface (a rigid
master is a master without DOFs whose nodes move with its velocity).

At every active-set iteration the mortar integrals are computed on the current
positions x = X + u (``contact.mortar.mortar_coupling``: d_j, D_jk, M_jk, the slave
nodal normals n_j) and the weighted gap of multiplier node j (a slave corner),

    g_j(u) = n_j . (sum_k M_jk x_k^master - sum_k D_jk x_k^slave)   [m^3],

is linear in u for fixed integrals: ``g = c - C u`` with ``C_j = n_j^T (D_j. on the slave
DOFs, -M_j. on the master DOFs)`` and ``c_j = n_j . (M X^m - D X^s)`` (the rigid master's
positions in c). The Signorini conditions are ``g_j >= 0``, ``lambda_j >= 0``,
``lambda_j g_j = 0`` with lambda_j the contact pressure [Pa]; the equilibrium is
``K u + C^T lambda = 0`` on the free DOFs: the master pushes slave node k with
``-sum_j lambda_j D_jk n_j`` and the slave pushes master node k with
``+sum_j lambda_j M_jk n_j``; as ``sum_k M_jk = d_j = sum_k D_jk`` the two sum to zero.

Primal-dual active set (as the frictionless formulation): solve with ``C_A u = c_A`` on
the active set A, recompute the integrals at the new positions, release active nodes
whose pressure pulls (``lambda_j < -1e-10 max |lambda|``), add inactive nodes whose gap
``g_j / d_j`` is below ``-pen_tol`` (1e-6 of the smaller mean edge length), until A is
unchanged and every active node's gap, re-evaluated with the integrals at the solution
itself, is within ``pen_tol``. With the AMG backend the solves of the search run at
``rtol = 1e-6`` (``_LOOSE_RTOL``) and, from the first iteration whose set is unchanged
on, at the backend's own 1e-10: the error of a loose solve (measured at step 21 of the
two-balls example: successive solutions 1.7e-6 m apart with the set unchanged, the gaps
stuck at 3.7-4.4e-7 m) is far above ``pen_tol``, so a search that waited for the gaps at
the loose tolerance never ended. Large sliding is a fixed point in the positions (solve
with the integrals of the last solution, recompute them); when, with the set unchanged,
the largest active-node gap falls by less than ``_CYCLE_RATIO`` from one solve to the
next (the iteration alternates between two configurations), the next integrals are
taken at the midpoint of the last two solutions (the fixed point relaxed by 1/2), which
changes the path only: the accepted solution still meets ``pen_tol`` with its own
integrals. Otherwise ``RunFailure`` after ``max_active_set_iterations``. Multiplier nodes whose
overlap weight d_j is not positive enough (``d_j <= 1e-3`` of the mean, a sliver of the
overlap at the edge of the master) and slave nodes with a driven DOF are never active.

Two ways to impose ``C_A u = c_A`` (:data:`METHODS`):

- ``"eliminate"`` (the default; tet4 slaves: D diagonal; tet10 slaves: diagonal in the
  hierarchical basis ``u = H u_hat``, ``_hierarchical``): every active slave node's DOFs
  are expressed in its frame (n_j, t1, t2), ``u = H R u'``; its normal DOF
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

Resume is bitwise: the state holds u, the active set and the pressures; the solver is
reset at every step (AMG reuses its hierarchy and warm start only within a step).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.contact.mortar import MortarCoupling, mortar_coupling
from tetcontact.elements import element_for_faces
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.stress import element_strains, element_stresses, von_mises
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.model import DEFORMABLE, Problem
from tetcontact.solve.base import SingularSystemError, choose_backend, rigid_body_modes
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.solve.hints import SolverHints, frames_matrix
from tetcontact.solve.rigid import RigidMotionFree
from tetcontact.stepping.base import StepperState
from tetcontact.stepping.certificate import (
    CertificateTolerances,
    StepCertificate,
    equilibrium_residual,
    force_floor,
    tensile_ratio,
)
from tetcontact.stepping.common import Timers, check_inversion, mean_edge_length

__all__ = ["METHODS", "MortarOptions", "MortarStepper", "BodyResult", "MortarStepResult"]

METHODS = ("auto", "eliminate", "saddle")

# multiplier nodes with d_j below this fraction of the mean d are never active
_D_MIN = 1e-3

# CG tolerance of the active-set iterations before the set settles (AMG backend); the
# accepted solution is always one at the backend's own tolerance
_LOOSE_RTOL = 1e-6

# a settled set whose largest active-node gap falls by less than this factor from one
# tight solve to the next is taken as an alternating re-projection (relaxed, module text)
_CYCLE_RATIO = 0.9


@dataclass(frozen=True)
class MortarOptions:
    """Options of the mortar stepper.

    Attributes:
        max_active_set_iterations: Active-set iterations per step before ``RunFailure``.
        method: How the constraints are imposed (:data:`METHODS`, module text).
    """

    max_active_set_iterations: int = 50
    method: str = "auto"


@dataclass(frozen=True)
class BodyResult:
    """One body after a step (deformable: its nodes; rigid: moved nodes only).

    Attributes:
        points: Current coordinates ``(n, 3)`` [m].
        displacement: ``(n, 3)`` [m] from the initial configuration.
        von_mises: ``(m,)`` [Pa] (zeros for a rigid body).
        stress: Voigt stresses ``(m, 6)`` [Pa] (xx, yy, zz, yz, xz, xy).
        contact_force: Contact force on each node ``(n, 3)`` [N] (the slave: from the
            multipliers; the master: from the multipliers through M).
        contact_pressure: ``(n,)`` [Pa]: the multiplier at the slave's active nodes, zero
            elsewhere (master: zero).
        gap: ``(n,)`` [m]: ``g_j / d_j`` at the slave's multiplier nodes, NaN elsewhere.
        reaction_force: Sum over the body's non-driven nodes of its own internal force
            ``K u`` ``(3,)`` [N] (the contact force it receives, from its own stiffness).
    """

    points: np.ndarray
    displacement: np.ndarray
    von_mises: np.ndarray
    stress: np.ndarray
    contact_force: np.ndarray
    contact_pressure: np.ndarray
    gap: np.ndarray
    reaction_force: np.ndarray


@dataclass(frozen=True)
class MortarStepResult:
    """One completed step.

    Attributes:
        step, time: Completed steps and time [s].
        bodies: :class:`BodyResult` by body name.
        force: Contact force on the slave ``(3,)`` [N] (the master gets ``-force``).
        contact_nodes: Active slave multiplier nodes.
        max_penetration: Largest ``-g_j / d_j`` over the multiplier nodes, 0 if none [m].
        contact_area: Area [m^2] of the slave facets whose corners are all active.
        solve_seconds: Linear solves [s]. iterations: active-set iterations.
        certificate: The step certificate (``stepping/certificate.py``; its penetration
            is ``max_penetration``; frictionless: no cone, no stick slip).
        contact: The slave's active multiplier nodes ``(n_slave,)`` bool.
    """

    step: int
    time: float
    bodies: dict[str, BodyResult]
    force: np.ndarray
    contact_nodes: int
    max_penetration: float
    contact_area: float
    solve_seconds: float
    iterations: int
    certificate: StepCertificate | None = None
    contact: np.ndarray | None = None

    @property
    def points(self) -> np.ndarray:
        """Every body's current coordinates, body after body ``(sum n, 3)`` [m] (what a
        distributed run's ranks compare after the step, with ``contact``)."""
        return np.vstack([b.points for b in self.bodies.values()])


class MortarStepper:
    """Two bodies in frictionless dual mortar contact (module text).

    Args:
        problem: The bodies (``Problem.from_bodies``): the two of the pair, at least one
            deformable; driven DOFs per body (``Body.driven``, ``u_d(t) = t v``).
        slave: Name of the slave body (deformable). master: Name of the master body.
        dt: Step [s].
        solver: Backend for the ``eliminate`` method (``"auto"``: by system size).
        options: :class:`MortarOptions`.
        timers: Phase timers to add to (None: its own).
    """

    formulation = "mortar"

    def __init__(self, problem: Problem, slave: str, master: str, dt: float,
                 solver: str = "auto", options: MortarOptions | None = None,
                 timers: Timers | None = None, share=None):
        options = options or MortarOptions()
        if options.method not in METHODS:
            raise InputError(f"mortar method must be one of {', '.join(METHODS)}, not "
                             f"{options.method!r}")
        if share is not None and options.method == "saddle":
            raise InputError("mortar method 'saddle' runs on one process only (SuperLU on "
                             "the whole system); use 'eliminate' under mpirun")
        # a distributed run (solve.distributed.share_bodies): K is this rank's part (its
        # own elements of every deformable body); what needs all of K is summed
        self.share = share
        self._sum = (lambda a: a) if share is None else share.sum
        self.problem = problem
        self.sb, self.mb = problem.body(slave), problem.body(master)
        if self.sb.kind != DEFORMABLE:
            raise InputError(f"mortar slave body {slave!r} must be deformable")
        self.dt = float(dt)
        self.max_iter = int(options.max_active_set_iterations)
        self.timers = timers or Timers()
        dm = problem.dofmap
        self.N = dm.n_dofs
        # faces: the whole boundary of each body (the search keeps the near ones)
        self.fs = np.asarray(boundary_faces(self.sb.mesh), dtype=np.int64)
        self.fm = np.asarray(boundary_faces(self.mb.mesh), dtype=np.int64)
        self.slave_quadratic = element_for_faces(self.fs).order == 2
        method = options.method
        self.method = "eliminate" if method == "auto" else method
        with self.timers.phase("assembly"):
            blocks, first = [], 0
            for b in problem.bodies:
                cells = b.mesh.cells
                if b.kind == DEFORMABLE and share is not None:
                    cells = cells[share.elements_between(first, first + len(cells))]
                    first += len(b.mesh.cells)
                blocks.append(StiffnessAssembler(cells, b.mesh.n_points).assemble(
                    b.mesh.points, b.material) if b.kind == DEFORMABLE else None)
            self.K = dm.assemble_block_diagonal(blocks)
        # driven DOFs (global) and velocities
        dofs, vel = [], []
        for b in problem.bodies:
            if b.kind == DEFORMABLE and b.driven is not None and b.driven.dofs.size:
                dofs.append(dm.to_global(b.name, b.driven.dofs))
                vel.append(np.asarray(b.driven.velocity, dtype=np.float64))
        self.d_dofs = np.concatenate(dofs) if dofs else np.zeros(0, np.int64)
        self.d_vel = np.concatenate(vel) if vel else np.zeros(0)
        order = np.argsort(self.d_dofs)
        self.d_dofs, self.d_vel = self.d_dofs[order], self.d_vel[order]
        ns = self.sb.mesh.n_points
        counts = np.zeros(ns, np.int64)
        if self.sb.driven is not None:
            np.add.at(counts, self.sb.driven.dofs // 3, 1)
        self.eligible = counts == 0  # slave nodes that may carry a multiplier
        # slave facets that may touch: none of their nodes has a driven DOF
        self.fs = self.fs[self.eligible[self.fs].all(axis=1)]
        self.H = self._hierarchical()
        self.h = min(mean_edge_length(self.sb.mesh.points, self.sb.mesh.cells[:, :4]),
                     mean_edge_length(self.mb.mesh.points, self.mb.mesh.cells[:, :4]))
        self.pen_tol = 1e-6 * self.h
        self.certificate_tolerances = CertificateTolerances(self.pen_tol, self.pen_tol)
        vmax = max([float(np.abs(self.d_vel).max()) if self.d_vel.size else 0.0,
                    float(np.linalg.norm(self.mb.velocity)),
                    float(np.linalg.norm(self.sb.velocity))])
        self.search = 2.0 * self.h + 2.0 * vmax * self.dt
        self.requested = solver
        self.backend_name = choose_backend(self.N) if solver == "auto" else solver
        # rigid-body modes of each deformable body, zero elsewhere (AMG near-null space)
        self._modes: np.ndarray | None = None
        # one DirichletSolver over all nodes of the deformable bodies (global numbering)
        pts = [b.mesh.points for b in problem.bodies if b.kind == DEFORMABLE]
        self.solver = DirichletSolver(np.vstack(pts), self.backend_name, share=share)
        # state
        self.u = np.zeros(self.N)
        self.active = np.zeros(ns, dtype=bool)
        self.lam = np.zeros(ns)
        self.step = 0
        self.time = 0.0
        self.substeps_total = 0
        self.contact_iterations_total = 0
        self.relaxations_total = 0  # relaxed re-projections (module text), all steps
        self.last_relaxations = 0  # relaxed re-projections in the last step
        self.last_coupling: MortarCoupling | None = None  # of the last solve
        self.final_coupling: MortarCoupling | None = None  # at the final positions
        self._check_initial_gap()

    def _check_initial_gap(self) -> None:
        """Refuse bodies that interpenetrate at t = 0, in both directions: a slave surface
        node inside the master, or a master surface node inside the slave, by more than
        pen_tol (exact closest point on the other body's corner triangles). The weighted
        gaps are not used here: on curved surfaces that touch they are negative without
        any penetration (psi_j is negative near the far edges of j's facets, where a
        convex gap is largest)."""
        xs, xm = self._positions(self.u, 0.0)
        self._check_inside(np.unique(self.fs[:, :3]), xs, self.sb.name, self.mb, xm)
        # and the master nodes in the slave (a coarse slave facet can lie over a master
        # node that pokes into it while no slave node is inside the master)
        self._check_inside(np.unique(self.fm[:, :3]), xm, self.mb.name, self.sb, xs)

    def _check_inside(self, nodes: np.ndarray, x: np.ndarray, name: str, other,
                      x_other: np.ndarray) -> None:
        """InputError if a node ``nodes`` of body ``name`` (positions ``x`` ``(n, 3)`` [m])
        lies inside body ``other`` (positions ``x_other``) by more than pen_tol."""
        from tetcontact.contact.project import project_to_surface
        from tetcontact.contact.surface import ContactSurface
        from tetcontact.mesh.tetmesh import TetMesh

        if not nodes.size:
            return
        mesh = other.mesh if not np.any(x_other - other.mesh.points) else \
            TetMesh(x_other, other.mesh.cells)
        lo, hi = x_other.min(axis=0) - self.pen_tol, x_other.max(axis=0) + self.pen_tol
        near = nodes[np.all((x[nodes] >= lo) & (x[nodes] <= hi), axis=1)]
        if not near.size:
            return
        g = project_to_surface(ContactSurface(mesh, name=other.name), x[near]).signed_distance
        if g.min() < -self.pen_tol:
            k = int(np.argmin(g))
            raise InputError(
                f"bodies {self.sb.name!r} and {self.mb.name!r} interpenetrate at t = 0: "
                f"{int((g < -self.pen_tol).sum())} surface node(s) of {name!r} are "
                f"inside {other.name!r}, the deepest (node {int(near[k])}) by "
                f"{-g[k] * 1e3:.4g} mm; move the bodies apart")

    # ------------------------------------------------------------------ state (resume)
    def state(self) -> StepperState:
        return StepperState(
            "mortar", self.step, self.time,
            {"substeps_total": self.substeps_total,
             "contact_iterations_total": self.contact_iterations_total,
             "relaxations_total": self.relaxations_total},
            {"u": self.u, "active": self.active, "lam": self.lam})

    def load_state(self, s: StepperState) -> None:
        s.require("mortar", ("substeps_total", "contact_iterations_total"),
                  ("u", "active", "lam"))
        a = s.arrays
        if a["u"].shape != self.u.shape or a["active"].shape != self.active.shape:
            raise ValueError("the saved mortar state is of other meshes")
        self.u = np.array(a["u"], dtype=np.float64)
        self.active = np.array(a["active"], dtype=bool)
        self.lam = np.array(a["lam"], dtype=np.float64)
        self.step, self.time = int(s.step), float(s.time)
        self.substeps_total = s.counters["substeps_total"]
        self.contact_iterations_total = s.counters["contact_iterations_total"]
        # states saved before the relaxed re-projection existed have none
        self.relaxations_total = s.counters.get("relaxations_total", 0)

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry: None (frictionless)."""
        return None

    def reset_solver_state(self) -> None:
        """Drop the backend (its AMG hierarchy, warm start); every step also starts with
        a new one, so a step depends only on the saved state."""
        self.solver.reset(backend=True)

    def _hierarchical(self) -> sp.csr_matrix:
        """``u = H u_hat`` ``(N, N)``: identity, except that each mid-edge node m of a
        tri6 slave facet has ``u_m = u_hat_m + (u_hat_a + u_hat_b) / 2`` (a, b the corners of
        its edge): the bubble value. Identity for tri3 slaves."""
        H = sp.identity(self.N, format="csr")
        if not self.slave_quadratic or not self.fs.size:
            return H
        dm = self.problem.dofmap
        e = np.array([[0, 1], [1, 2], [2, 0]])
        mid = self.fs[:, 3:].ravel()
        ends = self.fs[:, e.ravel()].reshape(-1, 2)
        mid, first = np.unique(mid, return_index=True)
        ends = ends[first]
        rows, cols = [], []
        for comp in range(3):
            gm = dm.to_global(self.sb.name, 3 * mid + comp)
            for k in range(2):
                rows.append(gm)
                cols.append(dm.to_global(self.sb.name, 3 * ends[:, k] + comp))
        r, c = np.concatenate(rows), np.concatenate(cols)
        return (H + sp.csr_matrix((np.full(r.size, 0.5), (r, c)), shape=H.shape)).tocsr()

    # ------------------------------------------------------------------ geometry
    def _positions(self, u: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        parts = self.problem.dofmap.split(u)
        out = []
        for b in (self.sb, self.mb):
            if b.kind == DEFORMABLE:
                out.append(b.mesh.points + parts[b.name].reshape(-1, 3))
            else:
                out.append(b.mesh.points + t * np.asarray(b.velocity, dtype=np.float64))
        return out[0], out[1]

    def coupling(self, u: np.ndarray, t: float) -> MortarCoupling:
        """The mortar integrals at the positions of ``u`` ``(N,)`` [m] at time ``t``."""
        xs, xm = self._positions(u, t)
        with self.timers.phase("mortar"):
            return mortar_coupling(xs, self.fs, xm, self.fm, self.search)

    def _usable(self, c: MortarCoupling) -> np.ndarray:
        """Mask over ``c.nodes``: eligible nodes with a sufficient overlap weight."""
        if not c.nodes.size:
            return np.zeros(0, dtype=bool)
        dmean = float(np.abs(c.d).mean())
        return self.eligible[c.nodes] & (c.d > _D_MIN * dmean)

    def _constraints(self, c: MortarCoupling, rows: np.ndarray, t: float,
                     hierarchical: bool = False) -> tuple[sp.csr_matrix, np.ndarray]:
        """``C (a, N)`` and ``c (a,)`` [m^3] of the multiplier rows ``rows`` of ``c``;
        ``hierarchical``: C in the slave's hierarchical DOFs (``C H``, :meth:`_hierarchical`)."""
        dm = self.problem.dofmap
        n = c.normals[rows]
        Ds = (c.D_hier if hierarchical else c.D_full)[rows].tocoo()
        Mm = c.M[rows].tocoo()
        X_s, X_m = self.sb.mesh.points, self.mb.mesh.points
        xm_rigid = X_m + t * np.asarray(self.mb.velocity, dtype=np.float64)
        ri, ci, vi = [], [], []
        for comp in range(3):
            ri.append(Ds.row)
            ci.append(dm.to_global(self.sb.name, 3 * Ds.col + comp))
            vi.append(Ds.data * n[Ds.row, comp])
            if self.mb.kind == DEFORMABLE:
                ri.append(Mm.row)
                ci.append(dm.to_global(self.mb.name, 3 * Mm.col + comp))
                vi.append(-Mm.data * n[Mm.row, comp])
        C = sp.csr_matrix((np.concatenate(vi), (np.concatenate(ri), np.concatenate(ci))),
                          shape=(rows.size, self.N))
        Xm = X_m if self.mb.kind == DEFORMABLE else xm_rigid
        cv = np.einsum("ij,ij->i", n, c.M[rows] @ Xm - c.D_full[rows] @ X_s)
        return C, cv

    # ------------------------------------------------------------------ solves
    def _rigid_modes(self) -> np.ndarray:
        if self._modes is None:
            B = np.zeros((self.N, 6 * len(self.problem.bodies)))
            for i, b in enumerate(self.problem.bodies):
                if b.kind == DEFORMABLE:
                    B[b.dofs.start:b.dofs.stop, 6 * i:6 * i + 6] = rigid_body_modes(
                        b.mesh.points)
            self._modes = B[:, np.abs(B).sum(axis=0) > 0]
        return self._modes

    def _solve_eliminate(self, C: sp.csr_matrix, cv: np.ndarray, nodes: np.ndarray,
                         normals: np.ndarray, d: np.ndarray, ud: np.ndarray,
                         rtol: float | None = None, f_ext: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Solve by eliminating the active slave normal DOFs (module text), with the
        nodal loads ``f_ext`` [N] ``(N,)`` (None: none); returns ``(u (N,), lambda (a,))``."""
        dm = self.problem.dofmap
        blocks = np.tile(np.eye(3), (self.N // 3, 1, 1))
        gnodes = (dm.to_global(self.sb.name, 3 * nodes)) // 3
        if nodes.size:
            from tetcontact.contact.frames import tangent_basis

            t1, t2 = tangent_basis(normals)
            blocks[gnodes] = np.stack([normals, t1, t2], axis=2)
        R = frames_matrix(blocks)
        H = self.H
        Cr = (C @ R).tocsr()  # C is in the hierarchical DOFs already
        e = 3 * gnodes  # eliminated (rotated normal) DOFs
        keep = np.ones(self.N, dtype=bool)
        keep[e] = False
        Cc = Cr.tocoo()
        diag = np.zeros(nodes.size)
        on_e = Cc.col == e[Cc.row]
        np.add.at(diag, Cc.row[on_e], Cc.data[on_e])
        if nodes.size and not np.allclose(diag, d, rtol=1e-12, atol=0.0):
            raise RunFailure("mortar elimination: an active slave normal DOF has a "
                             "coupling to another active node (D not diagonal)")
        rest = ~on_e
        if np.any(~keep[Cc.col[rest]]):
            raise RunFailure("mortar elimination: a constraint row holds another "
                             "eliminated DOF (a master node is an active slave node)")
        # T (N, N): identity, and row e_j = -C'_j,rest / d_j besides its 1; u' = T w with
        # w_e = c_j / d_j prescribed: u'_e = (c_j - C'_j,rest w_rest) / d_j
        Ti = np.concatenate([np.arange(self.N), e[Cc.row[rest]]])
        Tj = np.concatenate([np.arange(self.N), Cc.col[rest]])
        Tv = np.concatenate([np.ones(self.N), -Cc.data[rest] / d[Cc.row[rest]]])
        T = sp.csr_matrix((Tv, (Ti, Tj)), shape=(self.N, self.N))
        HR = (H @ R).tocsr()
        A = (T.T @ (HR.T @ self.K @ HR) @ T).tocsr()
        # driven DOFs: never at an active slave node or a mid-edge node of a slave
        # facet, so neither rotated nor transformed
        fixed = np.concatenate([self.d_dofs, e])
        vals = np.concatenate([ud, cv / d])
        B = self._rigid_modes()
        # near-null space in the H-transformed DOFs (the solver rotates it by R and cuts
        # it to its rows): H^-1 = 2 I - H ((H - I) maps corners to mid-edge nodes only)
        hints = SolverHints(near_null_space=lambda: 2.0 * B - H @ B, nodal_frames=R,
                            rtol=rtol)
        try:
            # the loads in the solved DOFs w (u = H R T w): T^T (H R)^T f
            forces = None if f_ext is None else T.T @ (HR.T @ f_ext)
            res = self.solver.solve(A, fixed, vals, hints=hints, forces=forces)
        except (RigidMotionFree, SingularSystemError):
            raise InputError(
                f"the mortar system is singular at step {self.step + 1}: a body is not held "
                "against rigid-body motion by its driven DOFs and the active contact; "
                "prescribe more components or nodes") from None
        u = HR @ (T @ res.u)
        lam = -res.reactions[self.d_dofs.size:] / d  # the eliminated DOFs' reactions
        return u, lam

    #: Nodal forces ``(N,)`` [N] in the global DOFs added to the external force (the
    #: bodies' thermal strains, set by ``stepping/thermomechanics.py`` before each step);
    #: None: nothing added.
    thermal_force: np.ndarray | None = None

    def external_force(self, t: float) -> np.ndarray | None:
        """The bodies' surface loads at ``t`` [s] as nodal forces [N] ``(N,)`` in the
        global DOFs (reference faces, small strain) plus :attr:`thermal_force`; None when
        no body has a load and there is no thermal force."""
        loaded = [b for b in self.problem.bodies if b.load is not None]
        if not loaded:
            return self.thermal_force
        f = np.zeros(self.N)
        for b in loaded:
            f[self.problem.dofmap.to_global(b.name, np.arange(b.n_dofs))] = b.load.forces(t)
        return f if self.thermal_force is None else f + self.thermal_force

    def _solve_saddle(self, C: sp.csr_matrix, cv: np.ndarray, ud: np.ndarray,
                      f_ext: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The saddle-point system by SuperLU; returns ``(u (N,), lambda (a,))``."""
        free = np.ones(self.N, dtype=bool)
        free[self.d_dofs] = False
        u = np.zeros(self.N)
        u[self.d_dofs] = ud
        Kf = self.K[free][:, free]
        Cf = C[:, free]
        a = C.shape[0]
        A = sp.bmat([[Kf, Cf.T], [Cf, None]], format="csc")
        rhs = np.concatenate([-(self.K @ u)[free], cv - C @ u])
        if f_ext is not None:
            rhs[:Kf.shape[0]] += f_ext[free]
        try:
            x = spla.splu(A, permc_spec="MMD_AT_PLUS_A").solve(rhs)
        except RuntimeError:
            raise InputError(
                f"the mortar system is singular at step {self.step + 1}: a body is not held "
                "against rigid-body motion by its driven DOFs and the active contact, or "
                "two constraints coincide; prescribe more components or nodes") from None
        if not np.all(np.isfinite(x)):
            raise InputError(f"the mortar system is singular at step {self.step + 1}")
        u[free] = x[:free.sum()]
        return u, x[free.sum():free.sum() + a]

    def _solve(self, c: MortarCoupling, rows: np.ndarray, t: float,
               rtol: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        C, cv = self._constraints(c, rows, t, hierarchical=self.method == "eliminate")
        ud = t * self.d_vel
        f_ext = self.external_force(t)
        t0 = time.perf_counter()
        with self.timers.phase("solve"):
            if self.method == "eliminate":
                u, lam = self._solve_eliminate(C, cv, c.nodes[rows], c.normals[rows],
                                               c.d[rows], ud, rtol, f_ext)
            else:
                u, lam = self._solve_saddle(C, cv, ud, f_ext)
        return u, lam, time.perf_counter() - t0

    # ------------------------------------------------------------------ the step
    def advance(self) -> MortarStepResult:
        """Solve the contact problem at t = (step + 1) dt."""
        t = (self.step + 1) * self.dt
        solve_s, it = self._solve_at(t)
        self.step += 1
        self.time = t
        self.substeps_total += 1
        self.contact_iterations_total += it
        self.relaxations_total += self.last_relaxations
        return self._result(solve_s, it)

    def _solve_at(self, t: float) -> tuple[float, int]:
        self.solver.reset(backend=True)
        active = self.active.copy()
        u = self.u
        c = self.coupling(u, t)
        solve_s = 0.0
        # iterative backends: the active-set search at a loose tolerance; once the set is
        # unchanged, solves at the backend's own tolerance (1e-10) until the gaps at the
        # solution's own integrals are within pen_tol; once tight, tight
        tight = self.backend_name != "amg"
        geo_prev, u_prev = np.inf, None
        self.last_relaxations = 0
        for it in range(1, self.max_iter + 1):  # noqa: B007 - returned after the loop
            usable = self._usable(c)
            rows = np.flatnonzero(usable & active[c.nodes])
            # active nodes that lost their overlap are released
            keep = np.zeros_like(active)
            keep[c.nodes[rows]] = True
            active &= keep
            u, lam_rows, s = self._solve(c, rows, t, None if tight else _LOOSE_RTOL)
            c_solved = c
            solve_s += s
            lam = np.zeros_like(self.lam)
            lam[c.nodes[rows]] = lam_rows
            # the new configuration: integrals, gaps, the set's changes
            c = self.coupling(u, t)
            xs, xm = self._positions(u, t)
            usable = self._usable(c)
            g = np.full(active.size, np.inf)
            if c.nodes.size:
                gap = np.einsum("ij,ij->i", c.normals, c.M @ xm - c.D_full @ xs) / c.d
                g[c.nodes[usable]] = gap[usable]
            ltol = 1e-10 * max(float(np.abs(lam).max()), 1e-300)
            release = np.flatnonzero(active & (lam < -ltol))
            add = np.flatnonzero(~active & (g < -self.pen_tol))
            on = active & np.isfinite(g)
            geo = float(np.abs(g[on]).max()) if on.any() else 0.0
            settled = release.size == 0 and add.size == 0
            if settled and tight and geo <= self.pen_tol:
                break
            if settled and not tight:
                # the loose solves cannot bring the gaps below pen_tol (their error is
                # above it): from here on every solve is at the full tolerance
                tight = True
            elif settled and geo > _CYCLE_RATIO * geo_prev:
                # the re-projection does not contract (it alternates between two
                # configurations): the next integrals at the midpoint of the last two
                # solutions (a fixed-point iteration relaxed by 1/2); the accepted
                # solution is still one whose own integrals give gaps within pen_tol
                c = self.coupling(0.5 * (u + u_prev), t)
                self.last_relaxations += 1
            geo_prev = geo if settled and tight else np.inf
            u_prev = u
            active[release] = False
            active[add] = True
        else:
            pen = float(max(0.0, -g[np.isfinite(g)].min())) if np.isfinite(g).any() else 0.0
            raise RunFailure(
                f"mortar active set did not converge at step {self.step + 1} (t = {t:g} s) "
                f"after {self.max_iter} iterations: {add.size} node(s) penetrating (max "
                f"{pen:.3g} m), {release.size} pulling, active-node gap {geo:.3g} m; raise "
                "run.max_active_set_iterations or use smaller steps")
        for b, x in zip((self.sb, self.mb), self._positions(u, t), strict=True):
            if b.kind == DEFORMABLE:
                check_inversion(x, b.mesh.cells, self.step + 1)
        self.u, self.active, self.lam = u, active, lam
        # forces and pressures from the integrals of the solve (its equilibrium), gaps
        # from those at the final positions
        self.last_coupling = c_solved
        self.final_coupling = c
        self.time = t
        return solve_s, it

    # ------------------------------------------------------------------ results
    def _result(self, solve_s: float, iters: int) -> MortarStepResult:
        t = self.time
        c = self.last_coupling
        cf = self.final_coupling
        xs, xm = self._positions(self.u, t)
        parts = self.problem.dofmap.split(self.u)
        r = self._sum(self.K @ self.u)  # every rank's elements
        f_ext = self.external_force(t)
        if f_ext is not None:  # the driven DOFs' reactions: what the load does not carry
            r = r - f_ext
        rparts = self.problem.dofmap.split(r)
        ns, nm = len(xs), len(xm)
        pos = np.searchsorted(c.nodes, np.flatnonzero(self.active))
        lam_c = np.zeros(c.nodes.size)
        lam_c[pos] = self.lam[self.active]
        # contact forces from the multipliers: slave -D^T (lam n), master +M^T (lam n)
        ln = lam_c[:, None] * c.normals
        f_s = -(c.D_full.T @ ln)
        f_m = c.M.T @ ln
        gap = np.full(ns, np.nan)
        if cf.nodes.size:
            g = np.einsum("ij,ij->i", cf.normals, cf.M @ xm - cf.D_full @ xs)
            ok = cf.d > 0
            gap[cf.nodes[ok]] = g[ok] / cf.d[ok]
        usable = np.zeros(ns, dtype=bool)
        usable[cf.nodes[self._usable(cf)]] = True
        pen = np.where(usable, -np.nan_to_num(gap, nan=np.inf), -np.inf)
        max_pen = float(max(0.0, pen.max())) if ns else 0.0
        pressure = np.where(self.active, self.lam, 0.0)
        bodies = {}
        for b, x, fc, pr, gp in ((self.sb, xs, f_s, pressure, gap),
                                 (self.mb, xm, f_m, np.zeros(nm), np.full(nm, np.nan))):
            if b.kind == DEFORMABLE:
                ub = parts[b.name]
                stress = element_stresses(element_strains(b.mesh.points, b.mesh.cells, ub),
                                          b.material)
                rb = rparts[b.name].reshape(-1, 3).copy()
                if b.driven is not None:
                    rb[b.driven.nodes] = 0.0
                reaction = rb.sum(axis=0)
            else:
                stress = np.zeros((len(b.mesh.cells), 6))
                reaction = np.full(3, np.nan)
            bodies[b.name] = BodyResult(
                points=x, displacement=x - b.mesh.points, von_mises=von_mises(stress),
                stress=stress, contact_force=fc, contact_pressure=pr, gap=gp,
                reaction_force=reaction)
        # the certificate: normal forces lambda_j d_j; equilibrium K u = contact forces
        dm = self.problem.dofmap
        f_c = np.zeros(self.N)
        f_c[dm.to_global(self.sb.name, np.arange(3 * ns))] = f_s.ravel()
        if self.mb.kind == DEFORMABLE:
            f_c[dm.to_global(self.mb.name, np.arange(3 * nm))] = f_m.ravel()
        cert = StepCertificate(
            penetration=max_pen, tensile=tensile_ratio(lam_c * c.d, self.active[c.nodes]),
            residual=equilibrium_residual(r, f_c, self.d_dofs,
                                          force_floor(self._sum(self.K.diagonal()), self.u)))
        return MortarStepResult(
            step=self.step, time=t, bodies=bodies, force=f_s.sum(axis=0),
            contact_nodes=int(self.active.sum()), max_penetration=max_pen,
            contact_area=self._contact_area(xs), solve_seconds=solve_s, iterations=iters,
            certificate=cert, contact=self.active.copy())

    def _contact_area(self, xs: np.ndarray) -> float:
        tri = self.fs[:, :3]
        full = self.active[tri].all(axis=1)
        if not full.any():
            return 0.0
        p = xs[tri[full]]
        return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                                          axis=1).sum())
