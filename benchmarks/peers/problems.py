"""The peer problems, built from the examples' geometry, and their meshes exported.

- ``neo``: ``examples/two_balls_neo_hookean.toml`` as it is (rigid ball 1, Neo-Hookean
  ball 2 of tet4, the right half of its surface driven -1 mm per step in x), figures off.
- ``neo10``: the same with ``element = "tet10"`` (Gmsh's second-order sphere: mid-edge
  nodes on the surface) and both balls at NEO10_SIZE (the issue's tet10 case: a tet10
  mesh of the tet4 example's size would have about eight times its nodes); the rigid
  target is meshed as tet4 (tetcontact uses only its corners and straight facets).
- ``mortar``: two deformable hemispheres cut from the balls of
  ``examples/two_deformable_balls.toml`` (same centres, radius, element sizes, materials,
  tet4, steps): each ball's half that faces the other, its flat face (``"flat"``) at the
  ball's centre; ball 1's flat face held, ball 2's driven by the example's velocity of
  ball 2 (-1 mm per step in x, y = z = 0); frictionless dual mortar, linear elasticity.
- ``thermal``: a hot deformable hemisphere (``"ball"``, radius 20 mm, its pole at the
  origin, its flat face up at z = 20 mm, held at 400 K and driven down 0.5 mm per step)
  pressed onto a cooler deformable block (``"block"``, 40 x 40 x 10 mm under z = 0, its
  bottom face held and at 300 K), steady heat conduction in both (k = 50 and
  200 W/(m K)), a constant gap conductance h = 1e4 W/(m^2 K) where they touch,
  frictionless dual mortar, linear elasticity, no thermal expansion (the heat follows the
  contact state; the mechanics does not depend on the temperature), 2 steps; both meshes
  refined near the pole (THERMAL).

:func:`export` writes the tetcontact scenario with every body's mesh in a ``.msh`` file
and reads it back through tetcontact's own scenario and set-up path
(``load_scenario``, ``build_mesh``, ``build_driven``), so that tetcontact and every peer
see the same points, tets and driven DOFs. ``smoke``: element size 12 mm, 2 steps of
twice the example's dt (the first presses by about 1 mm, the second by 3 mm); the
hemispheres refined to 4 mm near their poles; ``neo10``'s smoke meshes are its full ones
(12 mm), only the steps differ.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetcontact.elements import ELEMENTS
from tetcontact.mesh.generate import Refinement

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {"neo": ROOT / "examples" / "two_balls_neo_hookean.toml",
            "neo10": ROOT / "examples" / "two_balls_neo_hookean.toml",
            "mortar": ROOT / "examples" / "two_deformable_balls.toml"}
# the element of the deformable bodies
ELEMENT = {"neo": "tet4", "neo10": "tet10", "mortar": "tet4", "thermal": "tet4"}
NEO10_SIZE = 0.012  # [m] neo10's element size of both balls (full run)
# problem thermal: radius R, block half-width W and depth D [m]; E [Pa], nu, k [W/(m K)],
# the fixed temperature [K] of each body; h [W/(m^2 K)]; the drive [m/s] over dt = 1 s;
# element size far / near the pole within REFINE [m], for the full and the smoke size
THERMAL = dict(R=0.02, W=0.02, D=0.01, ball=(2.0e11, 0.3, 50.0, 400.0),
               block=(7.0e10, 0.33, 200.0, 300.0), h=1.0e4, v=-5.0e-4, steps=2,
               full=(0.004, 0.0008), smoke=(0.006, 0.0015), REFINE=0.007)
SMOKE_SIZE = 0.012  # [m]
SMOKE_STEPS = 2
# smoke, mortar: element size [m] within a radius [m] of each pole (a few nodes across the
# patch rather than the one node of the coarse 12 mm alone)
SMOKE_REFINE = (0.015, 0.004)


@dataclass
class Body:
    """One body as every code sees it.

    Attributes:
        name: The scenario's body name.
        points: ``(n, 3)`` [m] reference coordinates.
        cells: ``(m, 4)`` tet4 or ``(m, 10)`` tet10 nodes (positive volume), in
            tetcontact's node order (``element``'s; tet10: Gmsh's, edges 01, 12, 20,
            03, 23, 13).
        faces: ``(k, 3)`` boundary triangles' corners, normals out of the body.
        surface: ``(p,)`` boundary nodes (tet10: with the mid-edge nodes).
        groups: node groups of the mesh (e.g. ``"flat"``).
        rigid: True for the rigid, fixed target.
        element: tetcontact's element name (``"tet4"``, ``"tet10"``; the rigid target's
            mesh: ``"tet4"``).
        E, nu: [Pa], [-] (None for the rigid body).
        model: tetcontact's material model name (``"linear"``, ``"neo-hookean"``).
        conductivity: [W/(m K)] (None: no heat conduction).
        temperature: [K] the fixed temperature of ``thermal_nodes`` (None: none).
        thermal_nodes: ``(t,)`` nodes at ``temperature``.
        driven_nodes: ``(d,)`` nodes with a prescribed motion (all three components).
        driven_velocity: ``(d, 3)`` [m/s] their velocity (0: held).
    """

    name: str
    points: np.ndarray
    cells: np.ndarray
    faces: np.ndarray
    surface: np.ndarray
    groups: dict
    rigid: bool = False
    element: str = "tet4"
    E: float | None = None
    nu: float | None = None
    model: str = "linear"
    driven_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    driven_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    conductivity: float | None = None
    temperature: float | None = None
    thermal_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass
class Case:
    """A problem ready for every code: ``scenario`` is tetcontact's TOML (its meshes
    beside it), ``bodies`` in the scenario's order, ``dt`` [s], ``steps``, ``driven``
    the name of the body whose driven nodes' reaction is the contact force; ``axis``
    the force component compared (0: x, 2: z); ``conductance`` [W/(m^2 K)] the pair's
    constant gap conductance (None: no heat)."""

    name: str
    scenario: Path
    bodies: list[Body]
    dt: float
    steps: int
    driven: str
    smoke: bool
    axis: int = 0
    conductance: float | None = None

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)


def _fmt(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def _neo_text(doc: dict, smoke: bool, steps: int | None,
              element: str) -> tuple[str, list[tuple]]:
    """``neo`` (tet4, the example's sizes) and ``neo10`` (tet10, NEO10_SIZE)."""
    run, tgt, src = doc["run"], doc["target"], doc["source"]
    full = NEO10_SIZE if element == "tet10" else None
    h = lambda m: SMOKE_SIZE if smoke else full or m["size"]  # noqa: E731
    order = ELEMENTS[element].order
    meshes = [("target", "sphere", dict(center=tgt["mesh"]["center"],
                                        radius=tgt["mesh"]["radius"], size=h(tgt["mesh"])), 1),
              ("source", "sphere", dict(center=src["mesh"]["center"],
                                        radius=src["mesh"]["radius"], size=h(src["mesh"])),
               order)]
    b = src["boundary"][0]
    hs = b["select"]["halfspace"]
    dt, n = _steps(run, smoke, steps)
    m, nrm = src["material"], _fmt(hs["normal"])
    text = f"""[run]
formulation = "{run['formulation']}"
dt = {dt!r}
steps = {n}
snapshots = []
max_newton_iterations = {run['max_newton_iterations']}
max_cutbacks = {run['max_cutbacks']}

[target]
mesh = {{ file = "target.msh" }}

[source]
mesh = {{ file = "source.msh" }}
material = {{ model = "{m['model']}", E = {m['E']!r}, nu = {m['nu']!r} }}
element = "{element}"

[[source.boundary]]
select = {{ surface = true, halfspace = {{ point = {_fmt(hs['point'])}, normal = {nrm} }} }}
velocity = {{ x = {b['velocity']['x']!r}, y = {b['velocity']['y']!r}, z = {b['velocity']['z']!r} }}
"""
    return text, meshes


def _steps(run: dict, smoke: bool, steps: int | None) -> tuple[float, int]:
    dt, n = float(run["dt"]), int(run["steps"])
    if smoke:
        dt, n = 2.0 * dt, SMOKE_STEPS
    return dt, min(n, steps) if steps else n


def _mortar_text(doc: dict, smoke: bool, steps: int | None,
                 element: str) -> tuple[str, list[tuple]]:
    b1, b2 = doc["bodies"]
    c1, c2 = np.array(b1["mesh"]["center"]), np.array(b2["mesh"]["center"])
    ax = (c2 - c1) / np.linalg.norm(c2 - c1)  # ball 1 -> ball 2
    h = lambda b: SMOKE_SIZE if smoke else b["mesh"]["size"]  # noqa: E731
    meshes = []
    for b, c, a in ((b1, c1, ax), (b2, c2, -ax)):
        r = b["mesh"]["radius"]
        p = dict(center=list(c), radius=r, axis=list(a), size=h(b))
        if smoke:  # a few nodes across the first steps' contact patch
            p["refine"] = Refinement(tuple(c + r * a), SMOKE_REFINE[0], SMOKE_REFINE[1])
        meshes.append((b["name"], "hemisphere", p, ELEMENTS[element].order))
    dt, n = _steps(doc["run"], smoke, steps)
    parts = [f"[run]\ndt = {dt!r}\nsteps = {n}\nsnapshots = []\n"]
    for b in (b1, b2):
        v = b["boundary"][0]["velocity"]
        m = b["material"]
        parts.append(f"""
[[bodies]]
name = "{b['name']}"
kind = "deformable"
mesh = {{ file = "{b['name']}.msh" }}
material = {{ E = {m['E']!r}, nu = {m['nu']!r} }}
element = "{element}"

[[bodies.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = {v['x']!r}, y = {v['y']!r}, z = {v['z']!r} }}
""")
    c = doc["contact"][0]
    parts.append(f'\n[[contact]]\npair = ["{c["pair"][0]}", "{c["pair"][1]}"]\n'
                 f'formulation = "{c["formulation"]}"\n')
    return "".join(parts), meshes


def _thermal_text(doc: dict, smoke: bool, steps: int | None,
                  element: str) -> tuple[str, list[tuple]]:
    t = THERMAL
    far, near = t["smoke" if smoke else "full"]
    pole = Refinement((0.0, 0.0, 0.0), t["REFINE"], near)
    R, W, D = t["R"], t["W"], t["D"]
    order = ELEMENTS[element].order
    meshes = [("ball", "hemisphere", dict(center=[0.0, 0.0, R], radius=R, axis=[0.0, 0.0, -1.0],
                                          size=far, refine=pole), order),
              ("block", "box", dict(lower=[-W, -W, -D], upper=[W, W, 0.0], size=far,
                                    refine=pole), order)]
    n = min(t["steps"], steps) if steps else t["steps"]
    parts = [f'[run]\ndt = 1.0\nsteps = {n}\nsnapshots = []\nthermal = "steady"\n']
    for name, group, v in (("ball", "flat", t["v"]), ("block", "zmin", 0.0)):
        E, nu, k, T = t[name]
        parts.append(f"""
[[bodies]]
name = "{name}"
kind = "deformable"
mesh = {{ file = "{name}.msh" }}
material = {{ E = {E!r}, nu = {nu!r}, conductivity = {k!r} }}
temperature0 = {T!r}
element = "{element}"

[[bodies.boundary]]
select = {{ group = "{group}" }}
velocity = {{ x = 0.0, y = 0.0, z = {v!r} }}

[[bodies.thermal]]
select = {{ group = "{group}" }}
temperature = {T!r}
""")
    parts.append(f'\n[[contact]]\npair = ["ball", "block"]\nformulation = "mortar"\n'
                 f'conductance = {t["h"]!r}\n')
    return "".join(parts), meshes


def export(name: str, out: Path, smoke: bool = False, steps: int | None = None) -> Case:
    """Write problem ``name``'s scenario and meshes under ``out`` and read them back.

    Args:
        name: ``"neo"``, ``"neo10"``, ``"mortar"`` or ``"thermal"``.
        out: An existing directory.
        smoke: Coarse meshes (and 2 steps; module text).
        steps: At most this many steps (the same for every code); None: the example's.
    """
    from tetcontact.mesh.boundary import compute_boundary
    from tetcontact.mesh.generate import generate_cached, write_msh
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.setup import build_driven, build_mesh

    doc = tomllib.loads(EXAMPLES[name].read_text()) if name in EXAMPLES else {}
    make = {"neo": _neo_text, "neo10": _neo_text, "mortar": _mortar_text,
            "thermal": _thermal_text}[name]
    text, meshes = make(doc, smoke, steps, ELEMENT[name])
    for body, shape, params, order in meshes:
        write_msh(generate_cached(shape, order=order, **params), out / f"{body}.msh")
    path = out / f"{name}.toml"
    path.write_text(text)
    sc = load_scenario(path)
    bodies = []
    for spec in sc.bodies:
        element = "tet4" if spec.solid is None else spec.solid.element  # as tetcontact's set-up
        mesh = build_mesh(spec.mesh, ELEMENTS[element].order, f"{spec.key}.mesh", path.name)
        bd = compute_boundary(mesh)
        b = Body(spec.name, mesh.points, mesh.cells, bd.faces[:, :3], bd.nodes,
                 dict(mesh.node_groups), rigid=spec.solid is None, element=element)
        if spec.solid is not None:
            s = spec.solid
            b.E, b.nu, b.model = s.E, s.nu, s.material_model
            drv = build_driven(mesh, bd.nodes, s.boundary, path.name)
            nodes = np.unique(drv.dofs // 3)
            vel = np.zeros((nodes.size, 3))
            full = np.zeros((mesh.n_points, 3), dtype=bool)
            full.flat[drv.dofs] = True
            if not full[nodes].all():
                raise SystemExit(f"peers: {spec.name}: every driven node must be driven in "
                                 "x, y and z (the decks prescribe all three)")
            vel.flat[np.searchsorted(nodes, drv.dofs // 3) * 3 + drv.dofs % 3] = drv.velocity
            b.driven_nodes, b.driven_velocity = nodes, vel
            if s.thermal is not None:
                b.conductivity = s.thermal.conductivity
                fixed = [c for c in s.thermal.conditions if c.kind == "temperature"]
                if len(fixed) != 1 or fixed[0].select.group is None:
                    raise SystemExit(f"peers: {spec.name}: one fixed temperature on a group")
                b.temperature = float(fixed[0].value)
                b.thermal_nodes = np.unique(mesh.face_groups[fixed[0].select.group])
        bodies.append(b)
    moving = [b for b in bodies if not b.rigid and np.any(b.driven_velocity)]
    h = [c.conductance for c in sc.contacts if c.conductance is not None]
    if h and h[0][1] != 0.0:
        raise SystemExit("peers: the thermal problem's conductance must be constant")
    return Case(name, path, bodies, sc.run.dt, sc.run.steps, moving[0].name, smoke,
                axis=2 if name == "thermal" else 0, conductance=h[0][0] if h else None)


def displacement(body: Body, t: float) -> np.ndarray:
    """The driven nodes' prescribed displacement ``(d, 3)`` [m] at time ``t`` [s]."""
    return body.driven_velocity * t


def lame(E: float, nu: float) -> tuple[float, float]:
    """(mu, lambda) [Pa] of (E [Pa], nu)."""
    return E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


def mean_edge(body: Body) -> float:
    """Mean surface edge length [m] (the penalty scale of the decks)."""
    f = body.faces
    e = np.r_[f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]
    return float(np.linalg.norm(body.points[e[:, 0]] - body.points[e[:, 1]], axis=1).mean())


