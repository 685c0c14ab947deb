"""Thermal contact cases with closed forms: two blocks in series across a gap
conductance, and two bars brought into perfect thermal contact (the semi-infinite
solids' interface temperature).

Both solve the heat equation of ``fem/heat.py`` on each body and couple the bodies by
the mortar conductance of ``contact/conductance.py`` on non-matching meshes; the contact
is closed over the whole interface (two flat faces pressed together), so every multiplier
node carries the conductance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.contact.conductance import mortar_conductance, mortar_heat_flow
from tetcontact.contact.mortar import mortar_coupling
from tetcontact.fem.heat import capacity_matrix, conduction_matrix
from tetcontact.mesh.generate import generate_cached
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["SeriesResult", "BarsResult", "PressureConductanceResult", "pressure_dependent_conductance",
           "interface_temperature", "series_heat_flow",
           "two_blocks_in_series", "two_bars_in_contact"]


def series_heat_flow(area: float, t1: float, t2: float, h1: float, k1: float, h: float,
                     h2: float, k2: float) -> float:
    """Q = A (T1 - T2) / (H1/k1 + 1/h + H2/k2) [W]: one-dimensional conduction through two
    layers and a gap conductance in series (adiabatic sides, uniform faces)."""
    return area * (t1 - t2) / (h1 / k1 + 1.0 / h + h2 / k2)


def interface_temperature(t1: float, t2: float, e1: float, e2: float) -> float:
    """T_i = (e1 T1 + e2 T2) / (e1 + e2) [K]: the constant contact temperature of two
    semi-infinite solids at T1 and T2 brought into perfect contact at t = 0, with
    effusivities e = sqrt(k rho c) [W s^0.5/(m^2 K)]."""
    return (e1 * t1 + e2 * t2) / (e1 + e2)


def _face_nodes(mesh: TetMesh, group: str) -> np.ndarray:
    return np.unique(mesh.face_groups[group])


def _coupled(bottom: TetMesh, top: TetMesh, h: float):
    """The mortar coupling of ``bottom``'s top face (slave) against ``top``'s bottom face
    (master) and its conductance matrix on the stacked nodes."""
    fs = bottom.face_groups["zmax"]
    fm = top.face_groups["zmin"]
    size = float(np.ptp(bottom.points[:, 0]))
    c = mortar_coupling(bottom.points, fs, top.points, fm, 1e-6 * size)
    hn = np.full(c.nodes.size, float(h))
    return c, hn, mortar_conductance(c, hn)


def _solve_dirichlet(A: sp.csr_matrix, b: np.ndarray, fixed: np.ndarray,
                     values: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    x = np.zeros(n)
    x[fixed] = values
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    Af = A[free][:, free].tocsc()
    x[free] = spla.spsolve(Af, b[free] - A[free][:, fixed] @ values)
    return x


@dataclass(frozen=True)
class SeriesResult:
    """Two blocks in series (module text), measured against the closed form.

    Attributes:
        order: 1 (tet4) or 2 (tet10). nodes: (bottom, top) node counts.
        heat_flow: Q across the interface [W] (sum of the nodal flows).
        reaction: Heat entering at the hot face [W] (the Dirichlet reaction).
        reference: The closed form of :func:`series_heat_flow` [W].
        jump: Mean of T_slave - T_master over the interface nodes [K].
        jump_reference: q / h [K] with q = reference / A.
        jump_spread: max - min of the nodal jumps [K].
    """

    order: int
    nodes: tuple[int, int]
    heat_flow: float
    reaction: float
    reference: float
    jump: float
    jump_reference: float
    jump_spread: float


def two_blocks_in_series(order: int = 1, sizes: tuple[float, float] = (0.004, 0.0055),
                         k: tuple[float, float] = (50.0, 15.0), h: float = 2.0e4,
                         t_hot: float = 400.0, t_cold: float = 300.0,
                         width: float = 0.01, heights: tuple[float, float] = (0.01, 0.015)
                         ) -> SeriesResult:
    """A block of height H1 (k1) under a block of height H2 (k2), non-matching meshes, in
    contact on their whole common face with conductance ``h``; the bottom face held at
    ``t_hot``, the top face at ``t_cold``, the sides adiabatic. T is linear in each block
    and jumps by q/h across the interface: exact for tet4 and tet10."""
    h1, h2 = heights
    bottom = generate_cached("box", lower=(0.0, 0.0, 0.0), upper=(width, width, h1),
                             size=sizes[0], order=order)
    top = generate_cached("box", lower=(0.0, 0.0, h1), upper=(width, width, h1 + h2),
                          size=sizes[1], order=order)
    nb = bottom.n_points
    c, hn, Kc = _coupled(bottom, top, h)
    K = sp.block_diag([conduction_matrix(bottom.points, bottom.cells, k[0]),
                       conduction_matrix(top.points, top.cells, k[1])], format="csr") + Kc
    hot = _face_nodes(bottom, "zmin")
    cold = nb + _face_nodes(top, "zmax")
    fixed = np.concatenate([hot, cold])
    vals = np.concatenate([np.full(hot.size, t_hot), np.full(cold.size, t_cold)])
    T = _solve_dirichlet(K, np.zeros(K.shape[0]), fixed, vals)
    q_nodes = mortar_heat_flow(c, hn, T[:nb], T[nb:])
    reaction = float((K @ T)[hot].sum())
    area = width * width
    ref = series_heat_flow(area, t_hot, t_cold, h1, k[0], h, h2, k[1])
    # the jump at the slave's interface nodes against the master's field there: the
    # master temperature is linear in z only, so it is its value at z = H1
    slave_nodes = c.nodes
    t_master_plane = float(T[nb + _face_nodes(top, "zmin")].mean())
    jumps = T[slave_nodes] - t_master_plane
    return SeriesResult(order, (nb, top.n_points), float(-q_nodes.sum()), reaction, ref,
                        float(jumps.mean()), ref / area / h, float(np.ptp(jumps)))


@dataclass(frozen=True)
class BarsResult:
    """Two bars in perfect contact (module text).

    Attributes:
        order, size, dt: Element order, element size [m], time step [s].
        times: The compared times [s] ``(k,)``.
        interface: Mean interface temperature of the slave's contact nodes [K] ``(k,)``.
        reference: :func:`interface_temperature` [K].
        max_error: max |interface - reference| / |T1 - T2| over ``times``.
    """

    order: int
    size: float
    dt: float
    times: np.ndarray
    interface: np.ndarray
    reference: float
    max_error: float


def two_bars_in_contact(size: float = 0.002, dt: float = 0.05, steps: int = 40,
                        order: int = 1, h: float = 1.0e9, length: float = 0.06,
                        width: float = 0.004, t1: float = 400.0, t2: float = 300.0,
                        props=((50.0, 7800.0, 460.0), (15.0, 2700.0, 900.0)),
                        compare_from: int = 10) -> BarsResult:
    """Two bars (k, rho, c each) at T1 and T2 brought into contact at t = 0 on their end
    faces, a conductance ``h`` high enough to be perfect (its resistance 1/h is far below
    the bars' over the step's diffusion length), transient by backward Euler. While the
    heat has not reached the far ends (the bars are long against sqrt(a t)), they are
    semi-infinite solids and the interface stays at the constant
    :func:`interface_temperature`; the first steps are dominated by the implicit Euler
    start-up error and are skipped (``compare_from``)."""
    (k1, r1, c1), (k2, r2, c2) = props
    lower = generate_cached("box", lower=(0.0, 0.0, -length), upper=(width, width, 0.0),
                            size=size, order=order)
    upper = generate_cached("box", lower=(0.0, 0.0, 0.0), upper=(width, width, length),
                            size=size * 1.13, order=order)
    nb = lower.n_points
    c, hn, Kc = _coupled(lower, upper, h)
    K = sp.block_diag([conduction_matrix(lower.points, lower.cells, k1),
                       conduction_matrix(upper.points, upper.cells, k2)], format="csr") + Kc
    C = sp.block_diag([capacity_matrix(lower.points, lower.cells, r1 * c1),
                       capacity_matrix(upper.points, upper.cells, r2 * c2)], format="csr")
    T = np.concatenate([np.full(nb, t1), np.full(upper.n_points, t2)])
    lu = spla.splu((C / dt + K).tocsc())
    Cdt = C / dt
    times, inter = [], []
    for s in range(1, steps + 1):
        T = lu.solve(Cdt @ T)
        if s >= compare_from:
            times.append(s * dt)
            inter.append(float(T[c.nodes].mean()))
    ref = interface_temperature(t1, t2, math.sqrt(k1 * r1 * c1), math.sqrt(k2 * r2 * c2))
    inter_a = np.array(inter)
    err = float(np.abs(inter_a - ref).max() / abs(t1 - t2))
    return BarsResult(order, size, dt, np.array(times), inter_a, ref, err)


@dataclass(frozen=True)
class PressureConductanceResult:
    """Two blocks pressed step by step, the heat solved at each contact state.

    Attributes:
        pressure: Mean contact pressure of the step [Pa] ``(k,)`` (0 while open).
        heat_flow: Q across the interface [W] ``(k,)``.
        reference: :func:`series_heat_flow` with ``h = h0 + h1 p`` (0 while open) ``(k,)``.
        max_error: max |Q - reference| / max |reference|.
    """

    pressure: np.ndarray
    heat_flow: np.ndarray
    reference: np.ndarray
    max_error: float


def pressure_dependent_conductance(h0: float = 1.0e3, h1: float = 2.0e-2,
                                   k: tuple[float, float] = (50.0, 15.0),
                                   t_hot: float = 400.0, t_cold: float = 300.0,
                                   gap: float = 1.5e-3, steps: int = 5
                                   ) -> PressureConductanceResult:
    """The mortar patch blocks (``validation.mortar.stacked_blocks``: non-matching meshes,
    the upper block driven down at 1 mm/s, uniaxial stress) starting ``gap`` apart, so
    the first steps are open and no heat may cross (equal materials). At each step the
    mechanics is solved first (the mortar stepper), then the steady heat with the conductance
    ``h0 + h1 lambda_j`` at the active multiplier nodes (isothermal split): the pressure
    is uniform, so Q follows the series closed form with ``h = h0 + h1 p`` (on the
    contact's current area, the bodies' conduction on their reference shapes)."""
    from tetcontact.stepping.mortar import MortarStepper
    from tetcontact.validation.mortar import stacked_blocks

    # equal materials: the same lateral expansion, so the non-matching faces do not slide
    # on each other and the pressure stays uniform
    prob, _ = stacked_blocks(3, 4, E=(1e7, 1e7), nu=(0.3, 0.3), overlap=-gap)
    st = MortarStepper(prob, "up", "low", 1.0, "superlu")
    up, low = prob.body("up"), prob.body("low")
    ns = up.mesh.n_points
    Kb = sp.block_diag([conduction_matrix(up.mesh.points, up.mesh.cells, k[1]),
                        conduction_matrix(low.mesh.points, low.mesh.cells, k[0])],
                       format="csr")
    hot = ns + np.flatnonzero(np.abs(low.mesh.points[:, 2]) < 1e-12)
    cold = np.flatnonzero(np.abs(up.mesh.points[:, 2] - 1.0) < 1e-12)
    fixed = np.concatenate([hot, cold])
    vals = np.concatenate([np.full(hot.size, t_hot), np.full(cold.size, t_cold)])
    H0 = 0.5  # the lower block's height (stacked_blocks' default); the upper one's
    # shrinks with the gap it starts from and the approach
    p_out, q_out, ref_out = [], [], []
    for _ in range(steps):
        st.advance()
        c = st.last_coupling
        on = st.active[c.nodes]
        lam = st.lam[c.nodes]
        hn = np.where(on, h0 + h1 * lam, 0.0)
        K = Kb + mortar_conductance(c, hn) if c.nodes.size else Kb
        T = _solve_dirichlet(K, np.zeros(K.shape[0]), fixed, vals)
        q = float(mortar_heat_flow(c, hn, T[:ns], T[ns:]).sum()) if c.nodes.size else 0.0
        p = float(lam[on].mean()) if on.any() else 0.0
        # conduction on the reference blocks (small strain: unit area, the upper block's
        # height 1 - H0 - gap), the conductance on the contact's current area c.area
        # (the integrals of the pressure, on the deformed faces)
        H1 = 1.0 - (H0 + gap)
        ref = (t_hot - t_cold) / (H0 / k[0] + 1.0 / ((h0 + h1 * p) * c.area) + H1 / k[1]) \
            if on.any() else 0.0
        # Q runs from the master (the hot lower block) into the slave
        p_out.append(p), q_out.append(q), ref_out.append(ref)
    ref_a = np.array(ref_out)
    err = float(np.abs(np.array(q_out) - ref_a).max() / np.abs(ref_a).max())
    return PressureConductanceResult(np.array(p_out), np.array(q_out), ref_a, err)
