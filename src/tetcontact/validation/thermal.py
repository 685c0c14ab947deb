"""Thermal contact cases with closed forms: two blocks in series across a gap
conductance, two bars brought into perfect thermal contact (the semi-infinite
solids' interface temperature), the pressure-dependent conductance, and a block heated
between a rigid floor and a held top (the uniaxial thermal stress, through ``tetcontact
run``).

Both solve the heat equation of ``fem/heat.py`` on each body and couple the bodies by
the mortar conductance of ``contact/conductance.py`` on non-matching meshes; the contact
is closed over the whole interface (two flat faces pressed together), so every multiplier
node carries the conductance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetcontact.contact.mortar import MortarCoupling, mortar_coupling
from tetcontact.fem.heat import conduction_matrix
from tetcontact.mesh.generate import generate_cached
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model.thermal import Conductance, ThermalBoundary, ThermalProperties
from tetcontact.stepping.thermal import MortarContact, ThermalBody, ThermalField

__all__ = ["SeriesResult", "BarsResult", "PressureConductanceResult", "ThermalStressResult",
           "pressure_dependent_conductance", "confined_block_scenario",
           "confined_block_thermal_stress",
           "interface_temperature", "series_heat_flow",
           "two_blocks_in_series", "two_bars_in_contact"]


def _faces_on(mesh: TetMesh, nodes: np.ndarray) -> np.ndarray:
    """The boundary facets of ``mesh`` whose nodes are all in ``nodes``."""
    from tetcontact.mesh.boundary import boundary_faces

    faces = np.asarray(boundary_faces(mesh))
    sel = np.zeros(mesh.n_points, dtype=bool)
    sel[nodes] = True
    return faces[sel[faces].all(axis=1)]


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


def _closed(bottom: TetMesh, top: TetMesh) -> MortarCoupling:
    """The mortar integrals of ``bottom``'s top face (slave) against ``top``'s bottom face
    (master): two flat faces in contact over their whole common area."""
    size = float(np.ptp(bottom.points[:, 0]))
    return mortar_coupling(bottom.points, bottom.face_groups["zmax"], top.points,
                           top.face_groups["zmin"], 1e-6 * size)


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
    field = ThermalField([
        ThermalBody("bottom", bottom, ThermalProperties(k[0]),
                    (ThermalBoundary(bottom.face_groups["zmin"], "temperature", t_hot),)),
        ThermalBody("top", top, ThermalProperties(k[1]),
                    (ThermalBoundary(top.face_groups["zmax"], "temperature", t_cold),))],
        "steady", 1.0)
    c = _closed(bottom, top)
    res = field.solve(1.0, [MortarContact("bottom-top", "bottom", "top", c,
                                          np.ones(c.nodes.size, dtype=bool),
                                          np.zeros(c.nodes.size), Conductance(h))])
    Tb, Tt = res.temperature["bottom"], res.temperature["top"]
    hot = _face_nodes(bottom, "zmin")
    K = conduction_matrix(bottom.points, bottom.cells, k[0])
    reaction = float((K @ Tb)[hot].sum())  # the heat entering at the hot face
    area = width * width
    ref = series_heat_flow(area, t_hot, t_cold, h1, k[0], h, h2, k[1])
    # the jump at the slave's interface nodes against the master's field there: the
    # master temperature is linear in z only, so it is its value at z = H1
    jumps = Tb[c.nodes] - float(Tt[_face_nodes(top, "zmin")].mean())
    return SeriesResult(order, (bottom.n_points, top.n_points), res.heat_flow["bottom-top"],
                        reaction, ref, float(jumps.mean()), ref / area / h,
                        float(np.ptp(jumps)))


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
    field = ThermalField([
        ThermalBody("lower", lower, ThermalProperties(k1, r1, c1, temperature0=t1)),
        ThermalBody("upper", upper, ThermalProperties(k2, r2, c2, temperature0=t2))],
        "transient", dt)
    c = _closed(lower, upper)
    contact = [MortarContact("lower-upper", "lower", "upper", c,
                             np.ones(c.nodes.size, dtype=bool), np.zeros(c.nodes.size),
                             Conductance(h))]
    times, inter = [], []
    for s in range(1, steps + 1):
        res = field.solve(s * dt, contact)
        field.accept(res)
        if s >= compare_from:
            times.append(s * dt)
            inter.append(float(res.temperature["lower"][c.nodes].mean()))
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
    hot = np.flatnonzero(np.abs(low.mesh.points[:, 2]) < 1e-12)
    cold = np.flatnonzero(np.abs(up.mesh.points[:, 2] - 1.0) < 1e-12)
    field = ThermalField([
        ThermalBody("up", up.mesh, ThermalProperties(k[1]),
                    (ThermalBoundary(_faces_on(up.mesh, cold), "temperature", t_cold),)),
        ThermalBody("low", low.mesh, ThermalProperties(k[0]),
                    (ThermalBoundary(_faces_on(low.mesh, hot), "temperature", t_hot),))],
        "steady", 1.0)
    law = Conductance(h0, h1)
    H0 = 0.5  # the lower block's height (stacked_blocks' default)
    p_out, q_out, ref_out = [], [], []
    for _ in range(steps):
        st.advance()
        c = st.last_coupling
        on = st.active[c.nodes]
        p = float(st.lam[c.nodes][on].mean()) if on.any() else 0.0
        res = field.solve(st.time, [MortarContact("low-up", "up", "low", c, on,
                                                  st.lam[c.nodes], law, slave_first=False)])
        # conduction on the reference blocks (small strain: unit area, the upper block's
        # height 1 - H0 - gap), the conductance on the contact's current area c.area
        # (the integrals of the pressure, on the deformed faces)
        H1 = 1.0 - (H0 + gap)
        ref = (t_hot - t_cold) / (H0 / k[0] + 1.0 / ((h0 + h1 * p) * c.area) + H1 / k[1]) \
            if on.any() else 0.0
        p_out.append(p), q_out.append(res.heat_flow["low-up"]), ref_out.append(ref)
    ref_a = np.array(ref_out)
    err = float(np.abs(np.array(q_out) - ref_a).max() / np.abs(ref_a).max())
    return PressureConductanceResult(np.array(p_out), np.array(q_out), ref_a, err)


@dataclass(frozen=True)
class ThermalStressResult:
    """A block heated between two walls (:func:`confined_block_thermal_stress`).

    Attributes:
        force: The floor's contact force F_z of the step [N] (history.csv's ``force_z``).
        reference: E alpha dT A [N].
        von_mises: The elements' von Mises stress ``(m,)`` [Pa] (uniaxial: |sigma_zz|).
        stress_reference: E alpha dT [Pa].
        contact_nodes: Nodes in contact with the floor.
        max_error: max of |F / reference - 1| and |von_mises / stress_reference - 1|.
    """

    force: float
    reference: float
    von_mises: np.ndarray
    stress_reference: float
    contact_nodes: int
    max_error: float


# the confined block: E [Pa], nu, side and height [m], k [W/(m K)], alpha [1/K], the wall's
# temperature [K], the conductance to the floor [W/(m^2 K)], T0 [K]
CONFINED = dict(E=5.0e7, nu=0.3, side=0.03, height=0.02, k=15.0, alpha=1.2e-5,
                t_wall=450.0, h=2000.0, t0=293.15)


def confined_block_scenario(E: float = CONFINED["E"], nu: float = CONFINED["nu"],
                            side: float = CONFINED["side"], height: float = CONFINED["height"],
                            k: float = CONFINED["k"], alpha: float = CONFINED["alpha"],
                            t_wall: float = CONFINED["t_wall"], h: float = CONFINED["h"],
                            size: float = 0.01) -> str:
    """The scenario (TOML) of a block ``side x side x height`` [m] standing on a rigid
    floor at ``t_wall`` (conductance ``h``), its top face held in z and at ``t_wall``,
    two top corners pinned in x/y (no rigid motion; the lateral faces free), T0 = 293.15 K:
    steady, the block is at ``t_wall`` throughout and its expansion is blocked in z
    only, so sigma_zz = -E alpha (t_wall - T0), uniform (uniaxial; tet4 exact)."""
    eps = 1e-9 * side
    corner = lambda x: (f"{{ box = {{ lower = [{x - eps!r}, {-eps!r}, {height - eps!r}], "  # noqa: E731
                        f"upper = [{x + eps!r}, {eps!r}, {height + eps!r}] }} }}")
    return f"""[run]
formulation = "frictionless"
dt = 1.0
steps = 1
thermal = "steady"
conductance = {h!r}

[target]
mesh = {{ shape = "box", lower = [{-side / 3!r}, {-side / 3!r}, {-height!r}], \
upper = [{4 * side / 3!r}, {4 * side / 3!r}, 0.0], size = {size!r} }}
temperature = {t_wall!r}

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], \
upper = [{side!r}, {side!r}, {height!r}], size = {size!r} }}
material = {{ E = {E!r}, nu = {nu!r}, conductivity = {k!r}, expansion = {alpha!r} }}

[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ z = 0.0 }}

[[source.boundary]]
select = {corner(0.0)}
velocity = {{ x = 0.0, y = 0.0 }}

[[source.boundary]]
select = {corner(side)}
velocity = {{ y = 0.0 }}

[[source.thermal]]
select = {{ group = "zmax" }}
temperature = {t_wall!r}
"""


def confined_block_thermal_stress(**kw) -> ThermalStressResult:
    """Run :func:`confined_block_scenario` (keywords as there) with ``tetcontact run``
    in a temporary directory; the floor's force against E alpha dT A and every element's
    von Mises stress against E alpha dT."""
    import tempfile
    from pathlib import Path

    from tetcontact.io.read_results import read_results
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    p = dict(CONFINED)
    p.update(kw)
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "confined.toml"
        case.write_text(confined_block_scenario(**{k: v for k, v in p.items() if k != "t0"}))
        run_scenario(load_scenario(case), Path(tmp) / "out", quiet=True)
        res = read_results(Path(tmp) / "out")
        vm = np.asarray(res.arrays(1)["von_mises"], dtype=float)
        force = float(res.history["force_z"][0])
        nodes = int(res.history["contact_nodes"][0])
    s_ref = p["E"] * p["alpha"] * (p["t_wall"] - p["t0"])
    ref = s_ref * p["side"] ** 2
    err = max(abs(force / ref - 1.0), float(np.abs(vm / s_ref - 1.0).max()))
    return ThermalStressResult(force, ref, vm, s_ref, nodes, err)
