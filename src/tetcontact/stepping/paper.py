"""The paper's incremental scheme (formulation ``"paper"``), §3 of the method.

Each step (or sub-step) of length dt, on the current coordinates x:

1. trial positions x~ = x + dt v (the whole source translated; when the boundary entries
   prescribe different motions, x~ = x + du0 with du0 the solution of the step without
   contact);
2. collision nodes: source surface nodes whose trial position lies inside a target
   tetrahedron (eq. 11);
3. prescribed increments: driven DOFs dt v; a collision node c gets du_c = p(x~_c) - x_c,
   p the closest point on the target surface (the move perpendicular onto the surface);
4. solve K(x) du = B for the other DOFs (K assembled on x, eqs. 7-10);
5. inner contact iteration (beyond the paper): surface nodes of x + du that now penetrate
   are added with du_c = p(x_c + du_c) - x_c and the step is solved again, until none
   penetrates (``max_contact_iterations = 1`` is the paper's single pass);
6. x <- x + du.

Forces and stresses are incremental: each step's reaction increment dR = K(x) du is
added to a per-node accumulator r, and each element's stress increment D eps(du) to an
accumulated stress. The contact force on the source is the sum of r over the nodes in
contact at the end of the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.contact.detect import penetration_depth
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.stress import element_strains, element_stresses, von_mises
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.stepping.base import StepperContext, StepperState
from tetcontact.stepping.certificate import (
    CertificateTolerances,
    StepCertificate,
    equilibrium_residual,
    force_floor,
    penetration,
    tensile_ratio,
)
from tetcontact.stepping.common import (
    StepResult,
    Timers,
    check_inversion,
    check_passed_through,
    check_projection_side,
    collided_nodes,
    contact_area,
    count_substeps,
    mean_edge_length,
    own_cells,
    own_max_strain,
    project_nodes,
)
from tetcontact.stepping.state_io import Count, Layout, Saved, restore, save

__all__ = ["STATE", "PaperOptions", "PaperStepper"]


def _stress(st: PaperStepper) -> np.ndarray:
    """Every element's stress: a distributed run's rows gathered (rank 0; the other
    ranks keep their own)."""
    if st.share is None:
        return st.stress
    whole = st.share.gather_cells(st.stress)
    return st.stress if whole is None else whole


def _put_stress(st: PaperStepper, stress: np.ndarray) -> None:
    # every element's (a distributed run's own rows)
    st.stress = stress if st.share is None else stress[st.share.elements]


def _put_du_prev(st: PaperStepper, du: np.ndarray) -> None:
    st._du_prev = du if du.size else None


#: The saved state (``stepping/state_io.py``): positions, radii, stresses, contact set,
#: the warm start of the contact-free trial solve (several boundary motions; empty: none)
#: and the run totals.
STATE = Layout(
    (Saved("x", dtype=None), Saved("r", dtype=None),
     Saved("stress", dtype=None, get=_stress, put=_put_stress),
     Saved("contact", dtype=bool),
     Saved("du_prev", dtype=None, put=_put_du_prev,
           get=lambda st: np.zeros(0) if st._du_prev is None else st._du_prev)),
    (Count("substeps_total"), Count("contact_iterations_total")))


@dataclass(frozen=True)
class PaperOptions:
    """Options of formulation ``"paper"``.

    Attributes:
        max_contact_iterations: Passes of detection + solve per (sub-)step (1: the
            paper's single pass).
    """

    max_contact_iterations: int = 20


class PaperStepper:
    """Runs the paper's scheme step by step; its state can be saved and restored (resume).

    Args:
        context: Source, material, target, driven DOFs and velocities [m/s], dt [s], the
            common translation velocity (3,) [m/s] when the trial step is a rigid
            translation (else None: trial predicted by a contact-free solve), solver
            backend name, timers.
        options: :class:`PaperOptions`.
    """

    def __init__(self, context: StepperContext, options: PaperOptions | None = None):
        options = options or PaperOptions()
        source, target, driven = context.source, context.target, context.driven
        if driven.profiles:  # the scenario refuses them first, naming the key
            raise InputError("formulation 'paper' takes constant velocities only, not "
                             "velocity tables; use formulation 'frictionless'")
        # a moving rigid body: refused by the registry (Formulation.rigid_refusal)
        self.source = source
        self.material = context.material
        self.target = target
        self.driven = driven
        self.dt = context.dt
        self.translation = context.translation
        self.max_iter = options.max_contact_iterations
        self.timers = context.timers or Timers()
        self.load = context.load
        solver = context.solver
        mesh = source.mesh
        self.n = mesh.n_points
        # a distributed run: K of this rank's elements only (its part of the sum)
        self.share = context.share
        own = own_cells(self.share, mesh.cells)
        if self.share is not None and mesh.n_points <= np.iinfo(np.int32).max:
            own = own.astype(np.int32)  # the rank's own copy at half the bytes
        self.assembler = StiffnessAssembler(own, mesh.n_points)
        self.solver = DirichletSolver(mesh.points, solver, cells=mesh.cells, share=self.share)
        # penetration tolerance: 1e-6 of the element size (issue contract)
        self.pen_tol = 1e-6 * min(source.h, mean_edge_length(target.points, target.tets))
        # the scheme keeps pulling nodes (its reactions are accumulated, never released by
        # sign), and its single pass does not detect again: recorded, not checked
        self.certificate_tolerances = CertificateTolerances(
            self.pen_tol, self.pen_tol,
            unchecked=("tensile",) + (("penetration",) if self.max_iter == 1 else ()))
        self._residual = 0.0  # the worst increment residual of the step's sub-steps
        # free nodes for collisions: a fully driven node keeps its prescribed motion
        counts = np.bincount(driven.dofs // 3, minlength=self.n)
        self._candidates = source.surface_nodes[counts[source.surface_nodes] < 3]
        self._driven_mask = np.zeros(3 * self.n, dtype=bool)
        self._driven_mask[driven.dofs] = True
        # partly driven nodes: collision nodes that move only in their free components
        self._partial = (counts > 0) & (counts < 3)
        # surface nodes that are never collision nodes (every component prescribed)
        self._fixed_surface = counts[source.surface_nodes] == 3
        # state
        self.x = mesh.points.copy()
        self.r = np.zeros(3 * self.n)
        # the accumulated stresses of this rank's own elements (every element serially)
        self.stress = np.zeros((len(own), 6))
        self.step = 0
        self.time = 0.0
        self.substeps_total = 0
        self.contact_iterations_total = 0
        self._du_prev: np.ndarray | None = None
        self.contact = np.zeros(self.n, dtype=bool)

    # ------------------------------------------------------------------ state (resume)
    def state(self) -> StepperState:
        """The state saved after a step (:data:`STATE`). A distributed run saves every
        element's stress (rank 0 writes the state): collective, every rank calls it at
        each save (the stresses gathered onto rank 0, ``ElementShare.gather_cells``; the
        others' states hold their own rows and are not saved)."""
        return save(self, "paper", STATE)

    def load_state(self, s: StepperState) -> None:
        restore(self, s, "paper", STATE)

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry: None (frictionless)."""
        return None

    def reset_solver_state(self) -> None:
        """Drop solver state carried between steps (AMG hierarchy, warm start).

        Called at every step start, so a step depends only on the state saved at step
        boundaries and a resumed run is bitwise identical to an uninterrupted one.
        """
        self.solver.reset()

    # ------------------------------------------------------------------ the step
    def n_substeps(self, motion: np.ndarray | None = None) -> int:
        """Sub-steps of the next step by the step-size rule (docs/method.md).

        Args:
            motion: Trial motion of every node over the whole step [m] ``shape=(n, 3)``;
                default the rigid translation ``dt v`` (the paper's trial step).
        """
        surf = self.source.surface_nodes
        if motion is None:
            motion = np.broadcast_to(self.dt * self.translation, (surf.size, 3))
        else:
            motion = motion[surf]
        return count_substeps(self.x[surf], motion, self.target, True, self.step + 1)

    def advance(self) -> StepResult:
        """Run the next step (split into sub-steps when the step-size rule asks).

        The rule measures the trial step: the translation ``dt v``, or, with several
        boundary motions, the contact-free solve of the whole step (every node, free ones
        included), which is then the first trial when no split is needed.
        """
        pre = None
        solve_s = 0.0
        if self.translation is not None:
            nsub = self.n_substeps()
        else:
            pre = self._trial(self.dt)
            nsub = self.n_substeps(pre[1].reshape(-1, 3))
            if nsub > 1:
                solve_s += pre[2]  # the measuring solve; each sub-step solves its own trial
                pre = None
        iters = 0
        self._residual = 0.0
        for k in range(nsub):
            s, it = self._substep(self.dt / nsub, pre, self.time + k * self.dt / nsub)
            solve_s += s
            iters += it
        self.step += 1
        self.time = self.step * self.dt
        self.substeps_total += nsub
        self.contact_iterations_total += iters
        return self._result(solve_s, nsub, iters)

    def _trial(self, dt: float):
        """K on the current coordinates and the contact-free increment of a step ``dt``:
        ``(K, du0 (3n,) [m], solve seconds)``."""
        K = self._assemble()
        self.solver.reset()
        self.solver.set_points(self.x)
        res = self._solve(K, self.driven.dofs, dt * self.driven.velocity, self._du_prev,
                          self._load_increment(self.time, self.time + dt))
        return K, res.u, res.seconds

    def _load_increment(self, t0: float, t1: float) -> np.ndarray | None:
        """The surface loads' nodal force increment from ``t0`` to ``t1`` [s] [N]
        ``(3n,)`` on the reference faces (the scheme is incremental); None: no load."""
        if self.load is None:
            return None
        return self.load.forces(t1) - self.load.forces(t0)

    def _assemble(self):
        with self.timers.phase("assembly"):
            return self.assembler.assemble(self.x, self.material)

    def _detect(self, y: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
        """Candidate surface nodes whose position ``y[node]`` is inside the target."""
        cand = self._candidates
        if exclude is not None:
            cand = cand[~exclude[cand]]
        with self.timers.phase("detection"):
            hits = collided_nodes(self.share, self.target, cand, y[cand])
        return cand[hits]

    def _project(self, nodes: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Where collision ``nodes`` at positions ``y (k, 3)`` go [m] ``shape=(k, 3)``.

        A free node goes to the closest point on the target surface. A partly driven node
        keeps its prescribed components and moves in its free ones F only: by the
        smallest move within F onto the tangent plane at that closest point,
        ``-g P_F n / |P_F n|^2`` (g the signed distance, n the normal): exact on a flat
        facet, repeated by the inner iteration on curved ones.
        """
        with self.timers.phase("projection"):
            proj = project_nodes(self.share, self.target, nodes, y)
        out = proj.points
        part = self._partial[nodes]
        if part.any():
            out = out.copy()
            free = ~self._driven_mask.reshape(-1, 3)[nodes[part]]
            n = proj.normals[part] * free
            nn = (n * n).sum(axis=1)
            stuck = nn < 1e-2  # the move would exceed ten times the depth
            if stuck.any():
                node = int(nodes[part][stuck][0])
                raise RunFailure(
                    f"source node {node} is inside the target at step {self.step + 1}, and "
                    "its free components cannot move it out (the target's normal there lies "
                    f"in its prescribed components); {int(stuck.sum())} node(s) in all; "
                    "prescribe fewer components near the contact (source.boundary)")
            out[part] = y[part] - (proj.signed_distance[part] / nn)[:, None] * n
        return out

    def _solve(self, K, dofs, values, x0, forces=None):
        with self.timers.phase("solve"):
            return self.solver.solve(K, dofs, values, x0=x0, forces=forces)

    def _substep(self, dt: float, pre=None, t0: float = 0.0) -> tuple[float, int]:
        # A fresh AMG hierarchy per (sub-)step, reused by its inner iterations only while
        # the constrained set is unchanged: a step depends only on the state saved at
        # step boundaries, so a resumed run is bitwise identical (docs/performance.md).
        # ``pre``: (K, du0, seconds) of ``_trial(dt)`` already done for this sub-step.
        if pre is None:
            K = self._assemble()
            self.solver.reset()
            self.solver.set_points(self.x)
        else:
            K = pre[0]
        d_dofs = self.driven.dofs
        d_vals = dt * self.driven.velocity
        df = self._load_increment(t0, t0 + dt)  # ``t0``: the sub-step's start [s]
        solve_s = 0.0
        x = self.x
        # 1. trial positions
        if self.translation is not None:
            trial = x + dt * self.translation
            du0 = np.tile(dt * self.translation, self.n)
        elif pre is None:
            res = self._solve(K, d_dofs, d_vals, self._du_prev, df)
            solve_s += res.seconds
            du0 = res.u
            trial = x + du0.reshape(-1, 3)
        else:
            du0 = pre[1]
            solve_s += pre[2]
            trial = x + du0.reshape(-1, 3)
        # 2. detection
        collided = self._detect(trial)
        in_contact = np.zeros(self.n, dtype=bool)
        in_contact[collided] = True
        target_pos = np.zeros((self.n, 3))
        if collided.size:
            target_pos[collided] = self._project(collided, trial[collided])
            check_projection_side(x[collided], trial[collided], target_pos[collided],
                                  self.target, self.step + 1)
        iters = 0
        du = du0
        while True:
            iters += 1
            # 3. boundary conditions: driven DOFs, then the free DOFs of collision nodes
            nodes = np.flatnonzero(in_contact)
            c_dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
            c_vals = (target_pos[nodes] - x[nodes]).ravel()
            free = ~self._driven_mask[c_dofs]
            dofs = np.concatenate([d_dofs, c_dofs[free]])
            vals = np.concatenate([d_vals, c_vals[free]])
            # 4. solve
            res = self._solve(K, dofs, vals, du, df)
            solve_s += res.seconds
            du = res.u
            y = x + du.reshape(-1, 3)
            if iters >= self.max_iter and self.max_iter == 1:
                break  # the paper's single pass
            # 5. inner iteration: nodes that now penetrate
            new = self._detect(y, exclude=in_contact)
            depth = np.zeros(0)
            if new.size:
                depth = penetration_depth(self.target, y[new])
                keep = depth > self.pen_tol
                new, depth = new[keep], depth[keep]
            # partly driven collision nodes that moved only part of the way out
            redo = np.flatnonzero(in_contact & self._partial)
            if redo.size:
                d_redo = penetration_depth(self.target, y[redo])
                keep = d_redo > self.pen_tol
                redo, depth = redo[keep], np.r_[depth, d_redo[keep]]
            if new.size == 0 and redo.size == 0:
                break
            if iters >= self.max_iter:
                raise RunFailure(
                    f"contact iteration did not converge at step {self.step + 1}: "
                    f"{new.size + redo.size} node(s) still penetrating (max "
                    f"{depth.max():.3g} m) after {iters} iterations; raise "
                    "run.max_contact_iterations or use smaller steps")
            in_contact[new] = True
            if new.size:
                target_pos[new] = self._project(new, y[new])
                check_projection_side(x[new], y[new], target_pos[new],
                                      self.target, self.step + 1)
            if redo.size:
                target_pos[redo] = self._project(redo, y[redo])
        if self.share is not None:  # PETSc's matrix and hierarchy freed before the stresses
            self.solver.reset()
        free = self._candidates[~in_contact[self._candidates]]
        check_passed_through(self.target, x[free], y[free], free, self.step + 1, self.pen_tol)
        check_inversion(y, self.source.mesh.cells, self.step + 1, self.share)
        # reactions and stresses of this increment, on the configuration x
        dR = K @ du if self.share is None else self.share.sum(K @ du)
        if df is not None:  # the reactions carry what the load does not
            dR = dR - df
        self.r += dR
        # the certificate's residual: the increment's equilibrium K(x) du = dR (free DOFs)
        diag = K.diagonal() if self.share is None else self.share.sum(K.diagonal())
        self._residual = max(self._residual, equilibrium_residual(
            dR, np.zeros_like(dR), dofs, force_floor(diag, du)))
        strain = element_strains(x, self.assembler.cells, du)  # (the own cells)
        self.stress += element_stresses(strain, self.material)
        # 6. update
        self.x = y
        self.contact = in_contact
        self._du_prev = du
        return solve_s, iters

    def _result(self, solve_s: float, nsub: int, iters: int) -> StepResult:
        c = self.contact
        r = self.r.reshape(-1, 3)
        cf = np.where(c[:, None], r, 0.0)
        surf = self.source.surface_nodes
        with self.timers.phase("detection"):
            depth = penetration_depth(self.target, self.x[surf])
        fixed = depth[self._fixed_surface]
        nodes = np.flatnonzero(c)
        with self.timers.phase("projection"):
            normals = project_nodes(self.share, self.target, nodes, self.x[nodes]).normals
        force_n = np.zeros(self.n)
        force_n[nodes] = np.einsum("ij,ij->i", r[nodes], normals)
        cert = StepCertificate(penetration=penetration(-depth[~self._fixed_surface]),
                               tensile=tensile_ratio(force_n, c), residual=self._residual)
        return StepResult(
            step=self.step,
            time=self.time,
            points=self.x.copy(),
            displacement=self.x - self.source.mesh.points,
            contact=c.copy(),
            contact_force=cf,
            von_mises=von_mises(self.stress),
            force=cf.sum(axis=0),
            max_penetration=float(depth.max()) if depth.size else 0.0,
            contact_area=contact_area(self.x, self.source.surface_tris, c),
            solve_seconds=solve_s,
            substeps=nsub,
            iterations=iters,
            driven_penetration=float(fixed.max()) if fixed.size else 0.0,
            driven_penetrating=int((fixed > self.pen_tol).sum()),
            certificate=cert,
            cells=None if self.share is None else self.share.elements,
            max_strain=own_max_strain(self.share, self.source.mesh.points,
                                      self.source.mesh.cells, self.x - self.source.mesh.points),
        )
