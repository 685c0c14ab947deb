"""The rigid flat punch of ``tetcontact validate``: a rigid cylinder (radius a = 5 mm)
moved down by d into an elastic block, frictionless; records, checks, figure and the
report's section (docs/validation_rigid.md).

The block is 30 x 30 x 15 mm (E = 10 MPa, nu = 0.3, tet4), clamped on its bottom and its
four sides, 0.8 mm elements within 7 mm of the punch's centre; the punch starts touching
the top face and moves d = 1 um in one step (the rigid body's ``motion``). The full block
is meshed: a quarter model's symmetry rollers would prescribe a component on nodes under
the punch, which formulation ``frictionless`` refuses.

- Boussinesq (half-space): F_B = 2 a E d / (1 - nu^2). It is a **lower bound** of the
  block's force: the block is clamped on every face but the top, so each of its admissible
  fields, extended by zero, is admissible in the half-space; the least energy F d / 2
  of the half-space is then at most the block's. The conforming FE is stiffer still.
- Finite-block reference (no contact code): the same mesh with u_z = -d prescribed on the
  top nodes with r <= a and their lateral components free (frictionless: the punch face
  takes no shear), one linear solve of tetcontact's FEM; repeated on meshes refined near
  the punch (0.8, 0.566, 0.4 mm; full mode also 0.283 mm) and extrapolated (Richardson
  on the two finest at order 1, ``_richardson``; the two coarsest alone undershoot to
  0.1485 N, 0.8 mm is not yet in the asymptotic range). ~35 s in all.
- The contact run against the same-mesh reference: a flat punch's contact set is the
  punch face, so the two agree to ``SAME_MESH_TOL`` = 1e-6 (the active-set solve's
  tolerance) with the same nodes, and the lateral force is within ``LATERAL_TOL`` of F_z.
- The contact run against the extrapolated block: within ``BLOCK_TOL`` = 6 % (the
  0.8 mm mesh's discretisation error of the edge singularity; measured +3.07 %).
- The pressure: nodal pressures against p(r) = F / (2 pi a sqrt(a^2 - r^2)) with F the
  run's force (the half-space shape), docs/validation/punch_pressure.png.
"""

from __future__ import annotations

import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BLOCK_TOL", "LATERAL_TOL", "SAME_MESH_TOL", "PunchStudy", "boussinesq_force",
           "plot_punch_pressure", "punch_checks", "punch_lines", "punch_reference",
           "punch_scenario", "punch_study"]

SAME_MESH_TOL = 1e-6
LATERAL_TOL = 1e-6
BLOCK_TOL = 0.06
RADIUS = 5e-3  # punch radius a [m]
DEPTH = 1e-6  # punch motion d [m]: small, so that no rim node inside the face is
# closer to the punch's side than to its face (the node-to-surface projection)
E, NU = 1.0e7, 0.3
HALF, HEIGHT = 0.015, 0.015  # block half-width and height [m]
OUTER, REFINED = 0.003, 0.007  # outer element size, refinement radius [m]
SIZES = (8e-4, 8e-4 / 2**0.5, 4e-4, 4e-4 / 2**0.5)  # refined element sizes [m]


def boussinesq_force(a: float = RADIUS, d: float = DEPTH, e: float = E, nu: float = NU) -> float:
    """Half-space force of a rigid flat punch [N]: 2 a E d / (1 - nu^2)."""
    return 2.0 * a * e * d / (1.0 - nu * nu)


def punch_scenario(size: float = SIZES[0]) -> str:
    """The scenario text of the punch run (module text); ``size`` the refined size [m]."""
    return textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = 1
        solver = "superlu"

        [[bodies]]
        name = "punch"
        kind = "rigid"
        mesh = {{ shape = "cylinder", base = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 0.005], radius = {RADIUS}, size = 0.0005 }}
        motion = {{ velocity = {{ z = {-DEPTH} }} }}

        [[bodies]]
        name = "block"
        kind = "deformable"
        mesh = {{ shape = "box", lower = [{-HALF}, {-HALF}, {-HEIGHT}], upper = [{HALF}, {HALF}, 0.0], size = {OUTER}, refine = {{ point = [0.0, 0.0, 0.0], radius = {REFINED}, size = {size} }} }}
        material = {{ E = {E}, nu = {NU}, model = "linear-elastic" }}
    """) + "".join(textwrap.dedent(f"""
        [[bodies.boundary]]
        select = {{ group = "{g}" }}
        velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}
    """) for g in ("zmin", "xmin", "xmax", "ymin", "ymax")) + textwrap.dedent("""
        [[contact]]
        pair = ["block", "punch"]
        formulation = "frictionless"
    """)  # noqa: E501 - the meshes on one line, as a user writes them


def _punch_nodes(points: np.ndarray) -> np.ndarray:
    """Top-face nodes with r <= a ``(k,)`` (the punch face's nodes)."""
    r = np.hypot(points[:, 0], points[:, 1])
    return np.flatnonzero((np.abs(points[:, 2]) <= 1e-9 * HALF) & (r <= RADIUS * (1 + 1e-9)))


def punch_reference(points: np.ndarray, cells: np.ndarray) -> float:
    """The finite block's force [N] with u_z = -d on the punch nodes, lateral free.

    Args:
        points: The block's nodes [m] ``(n, 3)``; cells: its tets ``(m, 4)`` or ``(m, 10)``.
    """
    from tetcontact.fem.assembly import assemble_stiffness
    from tetcontact.fem.material import Material
    from tetcontact.solve.dirichlet import solve_dirichlet

    K = assemble_stiffness(points, cells, Material(E, NU))
    tol = 1e-9 * HALF
    clamp = np.flatnonzero((np.abs(np.abs(points[:, 0]) - HALF) <= tol)
                           | (np.abs(np.abs(points[:, 1]) - HALF) <= tol)
                           | (np.abs(points[:, 2] + HEIGHT) <= tol))
    top = _punch_nodes(points)
    dofs = np.r_[(3 * clamp[:, None] + np.arange(3)).ravel(), 3 * top + 2]
    values = np.r_[np.zeros(3 * clamp.size), np.full(top.size, -DEPTH)]
    res = solve_dirichlet(K, dofs, values, points, solver="auto")
    return float(-res.reactions[3 * clamp.size:].sum())


def _refined_block(size: float):
    from tetcontact.mesh.generate import Refinement, generate_cached

    return generate_cached("box", lower=(-HALF, -HALF, -HEIGHT), upper=(HALF, HALF, 0.0),
                           size=OUTER, refine=Refinement((0.0, 0.0, 0.0), REFINED, size))


@dataclass(frozen=True)
class PunchStudy:
    """The punch records (module text).

    Attributes:
        force: The contact run's force on the block [N] ``(3,)``.
        contact_nodes: Nodes in contact; punch_nodes: top nodes with r <= a.
        same_nodes: The contact set equals the punch nodes.
        reference: The same-mesh finite-block reference force [N].
        sizes: Refined element sizes [m] ``(k,)``; forces: their reference forces [N].
        extrapolated: Richardson's limit of the two finest [N]; rate: the fitted order.
        r, p: Radius [m] and pressure [Pa] of the contact nodes ``(contact_nodes,)``.
    """

    force: np.ndarray
    contact_nodes: int
    punch_nodes: int
    same_nodes: bool
    reference: float
    sizes: np.ndarray
    forces: np.ndarray
    extrapolated: float
    rate: float
    r: np.ndarray
    p: np.ndarray

    @property
    def fz(self) -> float:
        return float(-self.force[2])

    @property
    def boussinesq(self) -> float:
        return boussinesq_force()

    @property
    def same_mesh_error(self) -> float:
        return abs(self.fz / self.reference - 1.0)

    @property
    def lateral(self) -> float:
        return float(np.hypot(self.force[0], self.force[1]) / abs(self.force[2]))

    @property
    def block_error(self) -> float:
        return self.fz / self.extrapolated - 1.0


def _richardson(h: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """(limit, fitted order): Richardson on the two finest at order 1, and the order
    np.polyfit finds on log|f - limit| (nan with two meshes).

    Order 1 because the edge singularity (u ~ sqrt(a - r) outside the punch) makes the
    energy error, hence the force's, O(h) on a mesh refined evenly around the edge; a
    fitted order is not used, the unstructured meshes' discretised radius (the nodes
    with r <= a) scatters it (9.9 on 0.8/0.57/0.4 mm).
    """
    ratio = h[-2] / h[-1]
    limit = float(f[-1] - (f[-2] - f[-1]) / (ratio - 1.0))
    if h.size < 3:
        return limit, float("nan")  # pragma: no cover - both modes use three or more
    return limit, float(np.polyfit(np.log(h), np.log(np.abs(f - limit)), 1)[0])


def punch_study(quick: bool = True) -> PunchStudy:
    """Run the punch (one contact run) and the finite-block references."""
    from tetcontact.io.history import pair_column, pair_name
    from tetcontact.io.read_results import read_results, read_vtu
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "punch.toml").write_text(punch_scenario())
        run_scenario(load_scenario(work / "punch.toml"), work / "out", overwrite=True,
                     quiet=True)
        h = read_results(work / "out").history
        m = read_vtu(work / "out" / "block_0001.vtu")
    # the pair's columns (io/history.py: PAIR_force_x, ...)
    pair = pair_name(("block", "punch"))
    force = np.array([h[pair_column(pair, f"force_{c}")] for c in "xyz"], float).ravel()
    X = np.asarray(m.points, float)
    cells = np.asarray(m.cells_dict["tetra"])
    pressure = np.asarray(m.point_data["contact_pressure"], float)
    on = np.flatnonzero(pressure != 0.0)
    punch = _punch_nodes(X)
    reference = punch_reference(X, cells)
    sizes = np.array(SIZES[:3] if quick else SIZES)
    forces = np.array([reference] + [punch_reference(b.points, b.cells)
                                     for b in map(_refined_block, sizes[1:])])
    limit, rate = _richardson(sizes, forces)
    r = np.hypot(X[on, 0], X[on, 1])
    return PunchStudy(force, int(on.size), int(punch.size),
                      bool(np.array_equal(on, punch)), reference, sizes, forces, limit,
                      rate, r, pressure[on])


def punch_checks(study: PunchStudy):
    """The ``Check`` list of ``study`` (module text)."""
    from tetcontact.validation.checks import Check

    s = study
    same = bool(s.same_nodes and s.same_mesh_error <= SAME_MESH_TOL
                and s.lateral <= LATERAL_TOL)
    bound = bool(s.extrapolated >= s.boussinesq and s.fz >= s.boussinesq)
    return [
        Check("rigid flat punch: contact vs prescribed face", same,
              f"force within {s.same_mesh_error:.1e} of the same mesh's prescribed-face "
              f"solve (limit {SAME_MESH_TOL:g}), {s.contact_nodes} contact nodes "
              f"{'=' if s.same_nodes else '!='} {s.punch_nodes} face nodes, lateral "
              f"{s.lateral:.1e} of F_z (limit {LATERAL_TOL:g})"),
        Check("rigid flat punch: finite block", bool(abs(s.block_error) <= BLOCK_TOL and bound),
              f"F = {s.fz:.4f} N, {s.block_error:+.2%} of the extrapolated block "
              f"{s.extrapolated:.4f} N (limit {BLOCK_TOL:.0%}, order {s.rate:.2f}); "
              f"Boussinesq {s.boussinesq:.4f} N a lower bound"),
    ]


def plot_punch_pressure(path: Path, study: PunchStudy) -> None:
    """Nodal pressures vs r/a and the closed form F / (2 pi a sqrt(a^2 - r^2))."""
    import matplotlib

    matplotlib.use("Agg")  # no display: the figure is a file
    import matplotlib.pyplot as plt

    s = study
    rho = np.linspace(0.0, 0.995, 300)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(rho, s.fz / (2 * np.pi * RADIUS**2 * np.sqrt(1 - rho**2)) / 1e3, "k-",
            label="F / (2 pi a sqrt(a^2 - r^2)), F of the run")
    ax.plot(s.r / RADIUS, s.p / 1e3, "o", ms=3, label="nodal pressure, tet4")
    ax.set_xlabel("r / a [-]")
    ax.set_ylabel("contact pressure [kPa]")
    ax.set_xlim(0, 1.02)
    ax.set_title(f"rigid flat punch, a = {RADIUS * 1e3:g} mm, d = {DEPTH * 1e6:g} um")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def punch_lines(study: PunchStudy) -> list[str]:
    """The report's section of the punch."""
    s = study
    L = ["## Rigid flat punch: Boussinesq and the finite block (`validation/punch.py`)\n",
         f"A rigid cylinder (a = {RADIUS * 1e3:g} mm) moved {DEPTH * 1e6:g} um into a "
         "30 x 30 x 15 mm block clamped on its bottom and sides (E = 10 MPa, nu = 0.3, tet4, "
         "frictionless); the reference prescribes u_z = -d on the top nodes with r <= a, "
         "lateral free, without contact (docs/validation_rigid.md).\n",
         "| refined size [mm] | reference force [N] |", "| --- | --- |"]
    L += [f"| {h * 1e3:.3f} | {f:.6f} |" for h, f in zip(s.sizes, s.forces, strict=True)]
    L += ["", f"Extrapolated block {s.extrapolated:.6f} N (order {s.rate:.2f}); Boussinesq "
          f"(half-space, a lower bound) {s.boussinesq:.6f} N; the contact run "
          f"{s.fz:.6f} N ({s.contact_nodes} nodes; {s.same_mesh_error:.1e} from the same "
          f"mesh's reference, {s.block_error:+.2%} from the extrapolated block, lateral "
          f"{s.lateral:.1e}).\n", "![punch pressure](validation/punch_pressure.png)\n"]
    return L
