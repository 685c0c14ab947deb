"""The temperature of every deformable body, step by step, coupled across the contact
pairs (docs/method.md, "Thermomechanical contact").

Each body carries one temperature per node (the displacement's nodes and shapes). The
heat equation (``fem/heat.py``) of all bodies is one system, numbered body after body:

    steady:     (K + K_c + H) T = f
    transient:  (C / dt + K + K_c + H) T^{n+1} = C / dt T^n + f     (backward Euler)

with K, C each body's conduction and capacity on its reference shape (small strain),
H and f the convection and flux conditions, and K_c the contact, every pair's own: a
mortar pair's ``contact.conductance.mortar_conductance`` on the multipliers of the
pressure (a rigid master at a fixed temperature T_r: its nodes are no unknowns, the
slave's block of K_c in A and minus the slave-master block times T_r in f), a
deformable body against a rigid body at a fixed temperature T_r by the node-to-surface
operator ``h int_A N_a N_b dA`` on the facets in contact (and ``h T_r int_A N_a dA`` in
f). Heat crosses only where the mechanics found contact: the conductance of a node that
is not active is zero. Friction against a rigid body is a heat source: the nodal power
q_j [W] of :class:`SurfaceContact` (``frictional_power``), of which the part
``heat_partition`` enters the body's f (the rest goes to the isothermal rigid body,
which absorbs it); so is friction in a mortar pair, the power at the slave's multiplier
nodes (:class:`MortarContact`): the part ``heat_partition`` on the slave's nodes, the rest
on the master's through the pair's M / D (``contact.conductance.mortar_heat_source``; a
rigid master absorbs it). Both split by :func:`frictional_shares`. Prescribed
temperatures are removed from the unknowns; a steady body whose temperature nothing
fixes (no prescribed temperature, convection or contact with a body that has one) is
refused. The system is solved by a sparse LU (SuperLU): the temperature has a third of
the displacement's unknowns and one factorisation per step.

A distributed run (``mpirun``, docs/scaling.md) gives the field a :class:`HeatShare`,
the mechanics' partition: each rank assembles K and C over its own elements, the
convection and flux terms over its own boundary facets and the node-to-surface contact
over its own facets in contact (a facet to the part holding most of its corners, as an
element), a mortar pair's K_c with the conductance of its own multiplier nodes (the
slave node's part; K_c and the heat flow are linear in h, so the parts sum to the
whole) and the frictional heat of its own nodes. The Dirichlet reduction's right-hand
side is summed over the ranks, the reduced parts go to PETSc by COO
(``PetscSolver.factor_sum``, one unknown per node: rank r owns the temperatures of part
r's nodes), CG + GAMG to :data:`SHARED_RTOL`, and every rank gets every temperature. The
heat flows are summed over the ranks; the heat flux is computed on the rank's own cells
(its VTU piece's). The decisions (the steady check, the fixed nodes) are taken from what
every rank holds whole: the contact state and the conditions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.contact.conductance import (
    mortar_conductance,
    mortar_heat_flow,
    mortar_heat_source,
)
from tetcontact.contact.mortar import MortarCoupling
from tetcontact.elements import element_for_faces
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.heat import (
    boundary_flux,
    capacity_matrix,
    conduction_matrix,
    convection,
    face_mass,
)
from tetcontact.fem.kinematics import shape_gradients_at
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model.load import value_at
from tetcontact.model.thermal import Conductance, ThermalBoundary, ThermalProperties
from tetcontact.solve.distributed import element_owners

__all__ = ["MODES", "SHARED_RTOL", "HeatShare", "MortarContact", "SurfaceContact",
           "ThermalBody", "ThermalField", "ThermalResult", "frictional_shares"]

MODES = ("steady", "transient")

#: the relative residual ``||b - A T|| / ||b||`` of a distributed run's heat solve (CG +
#: GAMG): far below the agreement with SuperLU asked of the temperatures (1e-8)
SHARED_RTOL = 1e-13


@dataclass(frozen=True)
class ThermalBody:
    """A deformable body as the heat equation sees it.

    Attributes:
        name: The body's name. mesh: Its mesh (reference shape).
        properties: :class:`~tetcontact.model.thermal.ThermalProperties`.
        boundaries: Its thermal conditions.
    """

    name: str
    mesh: TetMesh
    properties: ThermalProperties
    boundaries: tuple[ThermalBoundary, ...] = ()


@dataclass(frozen=True)
class HeatShare:
    """This rank's share of the heat equation in a distributed run: the mechanics'
    partition (``solve.distributed``) in the field's numbering.

    Attributes:
        share: The mechanics' ``ElementShare`` (its ``rank``, ``sum``).
        node_part: Part (rank) of every node of the field, body after body ``(n,)``.
        cells: By body name, the indices of this rank's own cells in its mesh.
    """

    share: Any
    node_part: np.ndarray
    cells: dict[str, np.ndarray]


@dataclass(frozen=True)
class MortarContact:
    """A mortar pair's contact state after the mechanics of a step.

    Attributes:
        name: The pair's name (``first-second``). slave, master: Body names.
        coupling: The mortar integrals of the step's solution.
        active: Which multiplier nodes (``coupling.nodes``) are in contact ``(s,)``.
        pressure: Their multipliers [Pa] ``(s,)``.
        conductance: The pair's :class:`~tetcontact.model.thermal.Conductance`.
        slave_first: The slave is the pair's first body (the heat flow is reported from
            the first body to the second).
        master_temperature: A rigid master's fixed temperature T_r [K] (an isothermal
            body: its nodes are no unknowns); None: the master is deformable.
        frictional_power: The frictional power generated at each multiplier node over
            the step [W] ``(s,)`` (``thermomechanics.frictional_power``); None: no
            friction.
        heat_partition: The part of it that enters the slave [-] in [0, 1] (the rest:
            the master).
    """

    name: str
    slave: str
    master: str
    coupling: MortarCoupling
    active: np.ndarray
    pressure: np.ndarray
    conductance: Conductance
    slave_first: bool = True
    master_temperature: float | None = None
    frictional_power: np.ndarray | None = None
    heat_partition: float = 0.5


@dataclass(frozen=True)
class SurfaceContact:
    """A deformable body against a rigid body at a fixed temperature (node to surface).

    Attributes:
        name: The pair's name. body: The deformable body.
        faces: Its boundary facets that may touch ``(k, 3|6)``.
        active: Its nodes in contact ``(n,)`` bool. pressure: Nodal pressure [Pa] ``(n,)``.
        temperature: The rigid body's temperature T_r [K].
        conductance: The pair's conductance.
        body_first: The deformable body is the pair's first body.
        frictional_power: The frictional power generated at each node over the step,
            |f_t| times the slip increment over dt [W] ``(n,)`` (``frictional_power``);
            None: no friction.
        heat_partition: The part of it that enters the body [-] in [0, 1].
    """

    name: str
    body: str
    faces: np.ndarray
    active: np.ndarray
    pressure: np.ndarray
    temperature: float
    conductance: Conductance
    body_first: bool = True
    frictional_power: np.ndarray | None = None
    heat_partition: float = 0.5


def frictional_shares(power: np.ndarray, partition: float) -> tuple[np.ndarray, np.ndarray]:
    """The frictional power ``(n,)`` [W] split between a pair's two bodies: the part
    ``partition`` [-] (the deformable body of a node-to-surface pair, a mortar pair's
    slave) and the rest (the rigid body, the master)."""
    return partition * power, (1.0 - partition) * power


@dataclass(frozen=True)
class ThermalResult:
    """The temperatures of one step.

    Attributes:
        temperature: By body name, nodal [K] ``(n,)``.
        heat_flux: By body name, per cell at its strain point, ``-k grad T`` [W/m^2]
            ``(m, 3)``.
        heat_flow: By pair name, the heat [W] flowing from the pair's first body into
            its second.
        frictional_heat: By pair name, the frictional power generated in the pair [W]
            (0 without friction).
    """

    temperature: dict[str, np.ndarray]
    heat_flux: dict[str, np.ndarray]
    heat_flow: dict[str, float]
    frictional_heat: dict[str, float] = field(default_factory=dict)


class ThermalField:
    """The heat equation of every deformable body (module text).

    Args:
        bodies: The deformable bodies, in the order of their unknowns.
        mode: ``"steady"`` or ``"transient"``.
        dt: The run's step [s] (transient).
        share: A distributed run's :class:`HeatShare`; None: serial (every element).
    """

    def __init__(self, bodies: Sequence[ThermalBody], mode: str, dt: float,
                 share: HeatShare | None = None):
        if mode not in MODES:
            raise InputError(f"run.thermal must be one of {', '.join(MODES)}, not {mode!r}")
        self.bodies = tuple(bodies)
        self.mode = mode
        self.dt = float(dt)
        sizes = [b.mesh.n_points for b in self.bodies]
        self.offsets = dict(zip([b.name for b in self.bodies],
                                np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int),
                                strict=True))
        self.n = int(sum(sizes))
        self._sizes = {b.name: b.mesh.n_points for b in self.bodies}
        self.share = share
        #: each body's cells this rank assembles and computes the heat flux of ``(m_r, nn)``
        self.cells = {b.name: b.mesh.cells if share is None else
                      b.mesh.cells[share.cells[b.name]] for b in self.bodies}
        self._solver = None  # a distributed run's PetscSolver, made at the first solve
        self.K = sp.block_diag([conduction_matrix(b.mesh.points, self.cells[b.name],
                                                  b.properties.conductivity)
                                for b in self.bodies], format="csr")
        self.C = None
        if mode == "transient":
            for b in self.bodies:
                if not (b.properties.density > 0 and b.properties.heat_capacity > 0):
                    raise InputError(f"body {b.name!r}: a transient thermal run needs the "
                                     "material's density and heat_capacity (> 0)")
            self.C = sp.block_diag([capacity_matrix(
                b.mesh.points, self.cells[b.name],
                b.properties.density * b.properties.heat_capacity)
                for b in self.bodies], format="csr")
        self.T = np.concatenate([np.full(b.mesh.n_points, b.properties.temperature0)
                                 for b in self.bodies])
        # the face mass of each flux and convection condition (a distributed run: of this
        # rank's own facets), on the reference shape: the same at every step and pass
        self._mass = {id(bc): face_mass(b.mesh.points,
                                        bc.faces[self._own_faces(b.name, bc.faces)])
                      for b in self.bodies for bc in b.boundaries if bc.kind != "temperature"}
        # gradients at each cell's strain point (the centroid): the heat flux output
        self._grads = {b.name: shape_gradients_at(b.mesh.points, self.cells[b.name],
                                                  b.mesh.element,
                                                  b.mesh.element.strain_point)[0][:, 0]
                       for b in self.bodies}

    def temperatures(self) -> dict[str, np.ndarray]:
        """The current nodal temperatures [K] by body name (views)."""
        return {b.name: self.T[o:o + b.mesh.n_points]
                for b, o in zip(self.bodies, self.offsets.values(), strict=True)}

    def _global(self, name: str, nodes: np.ndarray) -> np.ndarray:
        return self.offsets[name] + np.asarray(nodes, dtype=np.int64)

    def _own_faces(self, name: str, faces: np.ndarray) -> np.ndarray:
        """Which of body ``name``'s facets ``faces (k, 3|6)`` this rank assembles ``(k,)``
        bool: every one serially, else those of its part (the part holding most of
        their corners, as an element's)."""
        if self.share is None:
            return np.ones(len(faces), dtype=bool)
        o = self.offsets[name]
        body = self.share.node_part[o:o + self._sizes[name]]
        return element_owners(faces, body, corners=3) == self.share.share.rank

    def _own_nodes(self, name: str, nodes: np.ndarray) -> np.ndarray:
        """Which of body ``name``'s ``nodes`` are this rank's ``(k,)`` bool (every one
        serially)."""
        if self.share is None:
            return np.ones(len(nodes), dtype=bool)
        return self.share.node_part[self._global(name, nodes)] == self.share.share.rank

    def solve(self, t: float, contacts: Sequence[MortarContact | SurfaceContact],
              previous: np.ndarray | None = None) -> ThermalResult:
        """The temperatures at time ``t`` [s] on the contact state ``contacts``, from the
        temperatures ``previous`` ``(n,)`` of the last step (transient; default: the
        current ones). Does not change the field: :meth:`accept` does."""
        T_prev = self.T if previous is None else previous
        A = self.K.copy()
        f = np.zeros(self.n)
        fixed, values = [], []
        held = np.zeros(len(self.bodies), dtype=bool)  # something fixes its temperature
        index = {b.name: i for i, b in enumerate(self.bodies)}
        for b in self.bodies:
            for bc in b.boundaries:
                nodes = np.unique(bc.faces)
                v = value_at(bc.value, t)
                if bc.kind == "temperature":
                    fixed.append(self._global(b.name, nodes))
                    values.append(np.full(nodes.size, v))
                    held[index[b.name]] = True
                elif bc.kind == "flux":
                    fb = boundary_flux(b.mesh.points, bc.faces, v, self._mass[id(bc)])
                    f[self._global(b.name, np.arange(b.mesh.n_points))] += fb
                else:
                    H, fc = convection(b.mesh.points, bc.faces, v, value_at(bc.t_inf, t),
                                       self._mass[id(bc)])
                    A = A + _embed(H, self.offsets[b.name], self.n)
                    f[self._global(b.name, np.arange(b.mesh.n_points))] += fc
                    held[index[b.name]] |= v > 0
        flows: dict[str, tuple] = {}
        heat = {c.name: 0.0 for c in contacts}  # frictional power [W] by pair
        links = []
        for c in contacts:
            if isinstance(c, MortarContact):
                cp = c.coupling
                if not cp.nodes.size:
                    flows[c.name] = ("mortar", c, None)
                    continue
                h_all = np.where(c.active, c.conductance.at(c.pressure), 0.0)
                # this rank's multiplier nodes' (K_c and the flow are linear in h)
                h = np.where(self._own_nodes(c.slave, cp.nodes), h_all, 0.0)
                Kc = mortar_conductance(cp, h)  # on [slave; master] nodes
                ns = cp.D_full.shape[1]
                flows[c.name] = ("mortar", c, h)
                if c.frictional_power is not None:
                    # this rank's multiplier nodes' power (the heat below: all of it)
                    own = np.where(self._own_nodes(c.slave, cp.nodes), c.frictional_power,
                                   0.0)
                    qs, qm = mortar_heat_source(cp, *frictional_shares(own,
                                                                       c.heat_partition))
                    f[self._global(c.slave, np.arange(ns))] += qs
                    if c.master_temperature is None:  # (an isothermal master absorbs it)
                        f[self._global(c.master, np.arange(qm.size))] += qm
                    heat[c.name] = float(c.frictional_power.sum())
                if c.master_temperature is not None:
                    # an isothermal rigid master: its block of K_c times T_r into f
                    Kc = Kc.tocsr()
                    Kss, Ksm = Kc[:ns, :ns], Kc[:ns, ns:]
                    A = A + _embed(Kss, self.offsets[c.slave], self.n)
                    f[self._global(c.slave, np.arange(ns))] -= c.master_temperature * \
                        np.asarray(Ksm.sum(axis=1)).ravel()
                    held[index[c.slave]] |= bool((h_all > 0).any())
                    continue
                idx = np.concatenate([self._global(c.slave, np.arange(ns)),
                                      self._global(c.master, np.arange(cp.M.shape[1]))])
                A = A + _embed_indexed(Kc, idx, self.n)
                if (h_all > 0).any():
                    links.append((index[c.slave], index[c.master]))
            else:
                Hs, fs, touching = self._surface_terms(c)
                A = A + _embed(Hs, self.offsets[c.body], self.n)
                f[self._global(c.body, np.arange(len(fs)))] += fs
                flows[c.name] = ("surface", c, Hs)
                held[index[c.body]] |= touching
                if c.frictional_power is not None:
                    power = frictional_shares(c.frictional_power, c.heat_partition)[0]
                    if self.share is not None:  # this rank's own nodes'
                        power = np.where(self._own_nodes(c.body, np.arange(len(fs))),
                                         power, 0.0)
                    f[self._global(c.body, np.arange(len(fs)))] += power
                    heat[c.name] = float(c.frictional_power.sum())
        if self.mode == "steady":
            self._check_held(held, links)
            b = f
        else:
            A = A + self.C / self.dt
            b = f + self.C @ T_prev / self.dt
        fixed_a = np.concatenate(fixed) if fixed else np.zeros(0, np.int64)
        vals_a = np.concatenate(values) if values else np.zeros(0)
        fixed_a, first = np.unique(fixed_a, return_index=True)
        vals_a = vals_a[first]
        T = np.zeros(self.n)
        T[fixed_a] = vals_a
        free = np.ones(self.n, dtype=bool)
        free[fixed_a] = False
        A = A.tocsr()
        Af = A[free][:, free]
        rhs = b[free] - A[free][:, fixed_a] @ vals_a
        singular = (f"the heat equation is singular at t = {t:g} s: a body's "
                    "temperature is fixed by nothing")
        if self.share is None:
            try:
                T[free] = spla.splu(Af.tocsc()).solve(rhs)
            except RuntimeError:
                raise RunFailure(singular) from None
        else:  # this rank's parts, summed by PETSc (the rhs here)
            T[free] = self._solve_shared(Af, self.share.share.sum(rhs), free, singular)
        if not np.all(np.isfinite(T)):
            raise RunFailure(f"the heat equation gave non-finite temperatures at t = {t:g} s")
        temps = {bd.name: T[self.offsets[bd.name]:self.offsets[bd.name] + bd.mesh.n_points]
                 for bd in self.bodies}
        return ThermalResult(temps, self._fluxes(temps), self._flows(flows, temps), heat)

    def _solve_shared(self, A_part: sp.csr_matrix, rhs: np.ndarray, free: np.ndarray,
                      singular: str) -> np.ndarray:
        """The free temperatures ``(n_free,)`` [K] of the system summed over the ranks
        (``A_part``: this rank's part of the reduced matrix, ``rhs``: the summed
        right-hand side) by PETSc, rank r owning the rows of part r's nodes (the
        mechanics' partition); every rank, every temperature."""
        from tetcontact.solve.interface import SingularSystemError
        from tetcontact.solve.petsc import PetscSolver

        if self._solver is None:
            self._solver = PetscSolver(rtol=SHARED_RTOL, dofs=1)
        try:
            self._solver.factor_sum(A_part, None, self.share.node_part[free])
            x = self._solver.solve(rhs)
        except SingularSystemError:
            raise RunFailure(singular) from None
        self._solver.reset()  # collective: PETSc's objects freed on every rank, now
        return x

    def accept(self, result: ThermalResult) -> None:
        """Make ``result`` the current temperatures (the end of a step)."""
        self.T = np.concatenate([result.temperature[b.name] for b in self.bodies])

    def _surface_terms(self, c: SurfaceContact
                       ) -> tuple[sp.csr_matrix, np.ndarray, bool]:
        """``h int_A N_a N_b dA`` and ``h T_r int_A N_a dA`` on the facets in contact (all
        their pressure nodes active; a distributed run: this rank's own ones), h per
        facet the mean of its pressure nodes' h; and whether the rigid body's
        temperature reaches the body (a facet in contact with h > 0 and T_r != 0: the
        steady check, from the whole contact state)."""
        body = next(b for b in self.bodies if b.name == c.body)
        n = body.mesh.n_points
        facet = element_for_faces(c.faces)
        pn = c.faces[:, facet.pressure_nodes]
        on = c.active[pn].all(axis=1)
        touching = bool(on.any()) and c.temperature != 0.0 and bool(
            (c.conductance.at(c.pressure[pn[on]]).mean(axis=1) > 0).any())
        on &= self._own_faces(c.body, c.faces)
        if not on.any():
            return sp.csr_matrix((n, n)), np.zeros(n), touching
        faces = c.faces[on]
        h = c.conductance.at(c.pressure[pn[on]]).mean(axis=1)
        hf = face_mass(body.mesh.points, faces, h)
        return hf, c.temperature * np.asarray(hf.sum(axis=1)).ravel(), touching

    def _check_held(self, held: np.ndarray, links: list[tuple[int, int]]) -> None:
        """Steady: every body's temperature fixed by its own conditions or through
        contact with one whose temperature is."""
        changed = True
        while changed:
            changed = False
            for a, b in links:
                if held[a] != held[b]:
                    held[a] = held[b] = True
                    changed = True
        if not held.all():
            name = self.bodies[int(np.flatnonzero(~held)[0])].name
            raise RunFailure(f"body {name!r}: nothing fixes its temperature in a steady "
                             "thermal run (no temperature, convection or contact with a "
                             "body that has one); give it a [[bodies.thermal]] condition")

    def _fluxes(self, temps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {}
        for b in self.bodies:
            g = self._grads[b.name]  # (m, nn, 3)
            out[b.name] = -b.properties.conductivity * np.einsum(
                "mai,ma->mi", g, temps[b.name][self.cells[b.name]])
        return out

    def _flows(self, flows: dict[str, tuple], temps: dict[str, np.ndarray]
               ) -> dict[str, float]:
        """Every pair's heat flow [W] by name (a distributed run: every rank's part of
        the operators, summed over the ranks)."""
        out = self._part_flows(flows, temps)
        if self.share is None or not out:
            return out
        total = self.share.share.sum(np.array(list(out.values())))
        return {name: float(v) + 0.0 for name, v in zip(out, total, strict=True)}

    def _part_flows(self, flows: dict[str, tuple], temps: dict[str, np.ndarray]
                    ) -> dict[str, float]:
        out = {}
        for name, (kind, c, h) in flows.items():
            if kind == "mortar":
                if h is None:
                    out[name] = 0.0
                    continue
                t_m = (temps[c.master] if c.master_temperature is None
                       else np.full(c.coupling.M.shape[1], c.master_temperature))
                # from the master into the slave
                q = float(mortar_heat_flow(c.coupling, h, temps[c.slave], t_m).sum())
                out[name] = (-q if c.slave_first else q) + 0.0  # no -0.0
            else:
                Tb = temps[c.body]
                q = float(c.temperature * h.sum() - (h @ Tb).sum())  # rigid -> body
                out[name] = -q if c.body_first else q
        return out


def _embed(M: sp.spmatrix, offset: int, n: int) -> sp.csr_matrix:
    """``M (k, k)`` placed at rows and columns ``offset ...`` of an ``(n, n)`` matrix."""
    M = M.tocoo()
    return sp.csr_matrix((M.data, (M.row + offset, M.col + offset)), shape=(n, n))


def _embed_indexed(M: sp.spmatrix, idx: np.ndarray, n: int) -> sp.csr_matrix:
    """``M (k, k)`` on the global indices ``idx (k,)`` of an ``(n, n)`` matrix."""
    M = M.tocoo()
    return sp.csr_matrix((M.data, (idx[M.row], idx[M.col])), shape=(n, n))
