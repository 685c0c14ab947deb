"""CalculiX (``ccx``) deck of the Neo-Hookean two balls (peer problems ``neo``, ``neo10``)
and of the two hemispheres (``mortar``), and their run.

The deck, generated from the exported :class:`~peers.problems.Case` (same nodes, tets and
driven nodes as tetcontact):

- ball 2: C3D4 (``neo``) or C3D10 (``neo10``: tetcontact's tet10 nodes, in Gmsh's order
  with the mid-edge nodes on the edges 01, 12, 20, 03, 23, 13, renumbered to CalculiX's
  01, 12, 20, 03, 13, 23 by :func:`ccx_cells`; the Gmsh order as is folds the elements,
  and ccx stops with "nonpositive jacobian"), ``*HYPERELASTIC, NEO HOOKE`` with
  C10 = mu / 2, D1 = 2 / K (mu, K of tetcontact's E, nu at small strain), so that both
  laws have the same small-strain tangent. CalculiX's form is Abaqus's decoupled one,
  W = C10 (Ibar1 - 3) + (J - 1)^2 / D1 with Ibar1 = J^(-2/3) I1; tetcontact's is
  W = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2. They agree to second order in the
  strain and differ at finite strain in how volume change enters (J^(-2/3) in the
  deviatoric part, (J - 1)^2 against (ln J)^2 in the volumetric one); at nu = 0.49 (J
  within a few per cent of 1) the difference is far below the discretisation's.
- ball 1 (rigid, fixed): its boundary triangles, each closed into a tet with the ball's
  centre (``TARGET`` elements, C3D4, every node held), so that CalculiX's master surface
  is the same triangulated sphere as tetcontact's rigid target, at the cost of one tet
  per surface triangle rather than the whole ball's mesh.
- contact: ``NODE TO SURFACE`` (the slave is a node surface of all of ball 2's boundary
  nodes, tet10: corners and mid-edge nodes, as tetcontact's node-to-surface),
  frictionless, penalty ``PRESSURE-OVERCLOSURE=LINEAR`` with slope K = PENALTY_FACTOR
  E / h (h: ball 2's mean surface edge between corners, the same rule for tet4 and
  tet10; ten times the top of the CalculiX manual's 5-50 E / h: at 50 E / h the smoke
  forces came out 3-4 % (tet4) and 1.7-2.5 % (tet10) below tetcontact's, at 500 E / h
  0.3-0.4 % and 0.14-0.18 %) and a tension of SIGMA_INF Pa at large clearance
  (node-to-face needs one; its force is negligible).
- one ``*STEP, NLGEOM`` per tetcontact step: the driven nodes' total displacement at
  the step's end, ramped over the step, ``*STATIC`` with the whole step as the first
  increment and CalculiX's automatic cut-back (``INC`` = 1000), its default convergence
  controls (``*CONTROLS`` not set: residual tolerance 0.5 % of the mean force), SPOOLES
  (Debian's build), ``OMP_NUM_THREADS`` threads.
- the two hemispheres (peer problem ``mortar``, :func:`write_mortar_deck`): both bodies
  C3D4 (the element of :func:`ccx_cells`), ``*ELASTIC`` (E, nu), no NLGEOM (linear
  elasticity; CalculiX's contact still works on the current positions, as tetcontact's
  mortar integrals); ``SURFACE TO SURFACE`` penalty contact (CalculiX's mortar-like
  integration over the slave faces), slave = tetcontact's slave's boundary faces,
  master = the other's, frictionless, ``PRESSURE-OVERCLOSURE=LINEAR`` with K =
  PENALTY_FACTOR E / h (h: the slave's mean surface edge); every flat-face DOF
  prescribed; steps, increments, controls and solver as above.
- the hot hemisphere on the cold block (peer problem ``thermal``,
  :func:`write_thermal_deck`): both bodies C3D4 (CalculiX has no C3D4T: the coupled
  analysis adds the temperature, DOF 11), ``*ELASTIC`` and ``*CONDUCTIVITY`` per body,
  no expansion; ``NODE TO SURFACE`` (slave: a node surface of tetcontact's slave's
  boundary nodes, tension SIGMA_INF) or ``SURFACE TO SURFACE`` (its faces) penalty
  contact, frictionless, K = PENALTY_FACTOR E / h of the slave; ``*GAP CONDUCTANCE``
  with the constant h (two rows, pressure 0 and GAP_P_MAX, far above the contact's;
  the rows are conductance, pressure, temperature); ``*INITIAL CONDITIONS,
  TYPE=TEMPERATURE`` each body's fixed temperature, the fixed temperatures (DOF 11) on
  tetcontact's fixed-temperature nodes; ``*COUPLED TEMPERATURE-DISPLACEMENT, STEADY
  STATE`` per step, the first increment THERMAL_FIRST_INC of the step (CalculiX turns
  NLGEOM on with ``*GAP CONDUCTANCE``); output: RF totals of the hot body's driven nodes
  and RFL totals of its fixed-temperature nodes (the heat entering there, which in
  steady state is the heat that crosses the contact), per increment
  (:func:`read_step_totals` takes each step's last).
- numbers: 13 significant digits (CalculiX reads fields of at most 20 characters).
- output: ``*NODE PRINT, TOTALS=ONLY`` of RF on the driven nodes each step: the reaction
  balances the contact force (no other load acts).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np

from peers.problems import Body, Case, lame, mean_edge
from tetcontact.elements import ELEMENTS

PENALTY_FACTOR = 500.0  # K = PENALTY_FACTOR * E / h [Pa/m]
SIGMA_INF = 1.0  # [Pa] node-to-face tension at large clearance
TARGET_E = 2.0e11  # [Pa] the held target tets' (irrelevant: every node is held)
ELEMENT_T = "C3D4"  # the thermal deck's element (CalculiX has no C3D4T; the analysis adds DOF 11)
MIN_INC = 1e-6  # smallest increment, as a fraction of the step (CalculiX's floor)
# every step's *STATIC data line: the whole step as the first increment, the step's time
# period 1, so that step k ends at total time k (read_forces relies on it)
STATIC_LINE = f"1., 1., {MIN_INC:g}, 1."
CCX_TYPE = {"tet4": "C3D4", "tet10": "C3D10"}  # CalculiX's element of tetcontact's
# CalculiX's C3D10 (Abaqus's order): nodes 5-10 at the middle of the edges 1-2, 2-3, 3-1,
# 1-4, 2-4, 3-4 (0-based below)
CCX_TET10_EDGES = ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))


def ccx_cells(body: Body) -> tuple[str, np.ndarray]:
    """CalculiX's element type of ``body`` and its cells ``(m, 4 | 10)`` in CalculiX's node
    order (0-based). tet10: the mid-edge nodes taken from tetcontact's element by the edge
    each lies on (a wrong order would run and give a wrong stiffness, silently)."""
    el = ELEMENTS[body.element]
    if el.n_nodes == el.n_corners:
        return CCX_TYPE[body.element], body.cells
    edges = [frozenset(e) for e in el.edges.tolist()]
    perm = list(range(el.n_corners)) + [el.n_corners + edges.index(frozenset(e))
                                        for e in CCX_TET10_EDGES]
    return CCX_TYPE[body.element], body.cells[:, perm]


def available() -> str | None:
    """The ``ccx`` executable, or None."""
    return shutil.which("ccx")


def settings(case: Case) -> dict:
    """Every setting of the deck (for the report)."""
    src = next(b for b in case.bodies if not b.rigid)
    mu, lam = lame(src.E, src.nu)
    K = lam + 2.0 * mu / 3.0
    h = mean_edge(src)
    return {"element": CCX_TYPE[src.element], "nlgeom": True,
            "material": "*HYPERELASTIC, NEO HOOKE",
            "C10": mu / 2.0, "D1": 2.0 / K, "contact": "NODE TO SURFACE, frictionless",
            "penalty": f"PRESSURE-OVERCLOSURE=LINEAR, K = {PENALTY_FACTOR:g} E/h",
            "K_Pa_per_m": PENALTY_FACTOR * src.E / h, "h_m": h, "sigma_inf_Pa": SIGMA_INF,
            "steps": case.steps, "increments": "first = whole step, automatic cut-back",
            "convergence": "CalculiX defaults (no *CONTROLS)", "solver": "SPOOLES",
            "rigid_target": "boundary triangles closed to the centre, all nodes held"}


def mortar_settings(case: Case, slave: str) -> dict:
    """Every setting of the mortar deck (for the report)."""
    b = case.body(slave)
    h = mean_edge(b)
    return {"element": CCX_TYPE[b.element], "nlgeom": False, "material": "*ELASTIC",
            "contact": "SURFACE TO SURFACE, frictionless", "slave": slave,
            "penalty": f"PRESSURE-OVERCLOSURE=LINEAR, K = {PENALTY_FACTOR:g} E/h",
            "K_Pa_per_m": PENALTY_FACTOR * b.E / h, "h_m": h, "steps": case.steps,
            "increments": "first = whole step, automatic cut-back",
            "convergence": "CalculiX defaults (no *CONTROLS)", "solver": "SPOOLES"}


_C3D4_FACES = ((0, 1, 2), (0, 3, 1), (1, 3, 2), (2, 3, 0))  # S1..S4


def face_labels(cells: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each boundary triangle ``faces (k, 3)`` its tet (0-based, of ``cells (m, 4 | 10)``,
    the corners first) and CalculiX face number 1..4 (C3D4 and C3D10 alike, by the corners:
    S1 = 1-2-3, S2 = 1-4-2, S3 = 2-4-3, S4 = 3-4-1)."""
    m, cells = len(cells), cells[:, :4]
    allf = np.sort(np.concatenate([cells[:, f] for f in _C3D4_FACES]), axis=1)
    n = int(cells.max()) + 1
    k_all = (allf[:, 0] * n + allf[:, 1]) * n + allf[:, 2]
    bf = np.sort(faces, axis=1)
    k_bnd = (bf[:, 0] * n + bf[:, 1]) * n + bf[:, 2]
    order = np.argsort(k_all, kind="stable")
    pos = order[np.searchsorted(k_all[order], k_bnd)]
    if not np.array_equal(k_all[pos], k_bnd):
        raise SystemExit("peers (CalculiX): a boundary face belongs to no tet")
    return pos % m, pos // m + 1


def write_mortar_deck(case: Case, path: Path, slave: str) -> None:
    """The ``ccx`` input of the two hemispheres (problem ``mortar``) at ``path``."""
    s = mortar_settings(case, slave)
    L = ["*HEADING", f"tetcontact peers: {case.name}, {case.steps} steps of {case.dt} s"]
    n0 = e0 = 0
    body_lines, driven = [], []
    for k, b in enumerate(case.bodies, start=1):
        ids = n0 + 1 + np.arange(len(b.points))
        L += ["*NODE, NSET=NALL"]
        L += _lines(ids, b.points, "%.13g")
        kind, cells = ccx_cells(b)
        body_lines += [f"*ELEMENT, TYPE={kind}, ELSET=E{k}"]
        body_lines += _lines(e0 + 1 + np.arange(len(cells)), cells + n0 + 1, "%d")
        el, fn = face_labels(b.cells, b.faces)
        body_lines += [f"*SURFACE, NAME=S{k}, TYPE=ELEMENT"]
        body_lines += [f"{e0 + 1 + e}, S{f}" for e, f in zip(el, fn, strict=True)]
        body_lines += [f"*MATERIAL, NAME=M{k}", "*ELASTIC", f"{b.E:.13g}, {b.nu:.13g}",
                       f"*SOLID SECTION, ELSET=E{k}, MATERIAL=M{k}"]
        body_lines += _set(f"D{k}", b.driven_nodes + n0 + 1)
        driven.append((f"D{k}", b.driven_nodes + n0 + 1, b.driven_velocity))
        n0, e0 = n0 + len(b.points), e0 + len(b.cells)
    ks = 1 + [b.name for b in case.bodies].index(slave)
    km = 3 - ks
    L += body_lines
    L += ["*SURFACE INTERACTION, NAME=SI", "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR",
          f"{s['K_Pa_per_m']:.13g}",
          "*CONTACT PAIR, INTERACTION=SI, TYPE=SURFACE TO SURFACE", f"S{ks}, S{km}"]
    drv = next(k for k, b in enumerate(case.bodies, start=1) if b.name == case.driven)
    for k in range(1, case.steps + 1):
        L += ["*STEP, INC=1000", "*STATIC, SOLVER=SPOOLES", STATIC_LINE,
              "*BOUNDARY"]
        for _, ids, vel in driven:
            u = vel * (k * case.dt)
            L += [f"{i}, {c + 1}, {c + 1}, {u[j, c]:.13g}"
                  for j, i in enumerate(ids) for c in range(3)]
        L += [f"*NODE PRINT, NSET=D{drv}, TOTALS=ONLY", "RF", "*END STEP"]
    path.write_text("\n".join(L) + "\n")


THERMAL_FIRST_INC = 0.25  # first (and largest) increment of a thermal step, of the step
GAP_P_MAX = 1.0e12  # [Pa] the second row of *GAP CONDUCTANCE (far above any pressure)


def thermal_settings(case: Case, slave: str, contact: str = "NODE TO SURFACE") -> dict:
    """Every setting of the thermal deck (for the report)."""
    out = mortar_settings(case, slave)
    n2s = contact == "NODE TO SURFACE"
    out.update({"contact": f"{contact}, frictionless", "sigma_inf_Pa": SIGMA_INF if n2s else 0.0,
                "nlgeom": "on (CalculiX turns it on with *GAP CONDUCTANCE)",
                "increments": f"first = {THERMAL_FIRST_INC:g} of the step, automatic",
                "analysis": "*COUPLED TEMPERATURE-DISPLACEMENT, STEADY STATE",
                "gap_conductance": f"h = {case.conductance:g} W/(m^2 K) at p = 0 and "
                                   f"p = {GAP_P_MAX:g} Pa (constant)",
                "conductivity": {b.name: b.conductivity for b in case.bodies},
                "fixed_temperature": {b.name: b.temperature for b in case.bodies},
                "expansion": "none",
                "heat_flow": "RFL total of the hot body's fixed-temperature nodes"})
    return out


def write_thermal_deck(case: Case, path: Path, slave: str,
                       contact: str = "NODE TO SURFACE") -> None:
    """The ``ccx`` input of the hot hemisphere on the cold block (problem ``thermal``);
    ``contact``: ``"NODE TO SURFACE"`` (slave: a node surface of the slave's boundary
    nodes, a tension of SIGMA_INF) or ``"SURFACE TO SURFACE"`` (slave: its faces)."""
    s = thermal_settings(case, slave, contact)
    L = ["*HEADING", f"tetcontact peers: {case.name}, {case.steps} steps of {case.dt} s"]
    n0 = e0 = 0
    body_lines, driven, fixed = [], [], []
    for k, b in enumerate(case.bodies, start=1):
        L += ["*NODE, NSET=NALL"]
        L += _lines(n0 + 1 + np.arange(len(b.points)), b.points, "%.13g")
        body_lines += [f"*ELEMENT, TYPE={ELEMENT_T}, ELSET=E{k}"]
        body_lines += _lines(e0 + 1 + np.arange(len(b.cells)), b.cells + n0 + 1, "%d")
        el, fn = face_labels(b.cells, b.faces)
        body_lines += [f"*SURFACE, NAME=S{k}, TYPE=ELEMENT"]
        body_lines += [f"{e0 + 1 + e}, S{f}" for e, f in zip(el, fn, strict=True)]
        body_lines += [f"*MATERIAL, NAME=M{k}", "*ELASTIC", f"{b.E:.13g}, {b.nu:.13g}",
                       "*CONDUCTIVITY", f"{b.conductivity:.13g}",
                       f"*SOLID SECTION, ELSET=E{k}, MATERIAL=M{k}"]
        body_lines += _set(f"D{k}", b.driven_nodes + n0 + 1)
        body_lines += _set(f"N{k}", n0 + 1 + np.arange(len(b.points)))
        body_lines += _set(f"T{k}", b.thermal_nodes + n0 + 1)
        body_lines += _set(f"B{k}", b.surface + n0 + 1)
        body_lines += [f"*SURFACE, NAME=S{k}N, TYPE=NODE", f"B{k}"]
        driven.append((f"D{k}", b.driven_nodes + n0 + 1, b.driven_velocity))
        fixed.append((k, b.temperature))
        n0, e0 = n0 + len(b.points), e0 + len(b.cells)
    ks = 1 + [b.name for b in case.bodies].index(slave)
    km = 3 - ks
    L += body_lines
    L += ["*INITIAL CONDITIONS, TYPE=TEMPERATURE"] + [f"N{k}, {t:.13g}" for k, t in fixed]
    n2s = contact == "NODE TO SURFACE"
    L += ["*SURFACE INTERACTION, NAME=SI", "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR",
          f"{s['K_Pa_per_m']:.13g}" + (f", {SIGMA_INF:.13g}" if n2s else ""),
          "*GAP CONDUCTANCE",
          f"{case.conductance:.13g}, 0.", f"{case.conductance:.13g}, {GAP_P_MAX:.13g}",
          f"*CONTACT PAIR, INTERACTION=SI, TYPE={contact}",
          f"S{ks}{'N' if n2s else ''}, S{km}"]
    drv = next(k for k, b in enumerate(case.bodies, start=1) if b.name == case.driven)
    for k in range(1, case.steps + 1):
        f = THERMAL_FIRST_INC
        L += ["*STEP, INC=1000", "*COUPLED TEMPERATURE-DISPLACEMENT, STEADY STATE",
              f"{f:g}, 1., {MIN_INC:g}, {f:g}", "*BOUNDARY"]
        for _, ids, vel in driven:
            u = vel * (k * case.dt)
            L += [f"{i}, {c + 1}, {c + 1}, {u[j, c]:.13g}"
                  for j, i in enumerate(ids) for c in range(3)]
        L += [f"T{j}, 11, 11, {t:.13g}" for j, t in fixed]
        L += [f"*NODE PRINT, NSET=D{drv}, TOTALS=ONLY", "RF", f"*NODE PRINT, NSET=T{drv}, "
              "TOTALS=ONLY", "RFL", "*END STEP"]
    path.write_text("\n".join(L) + "\n")


def _lines(ids, rows, fmt) -> list[str]:
    return [", ".join([str(i)] + [fmt % v for v in r]) for i, r in zip(ids, rows, strict=True)]


def _set(name: str, ids: np.ndarray) -> list[str]:
    out = [f"*NSET, NSET={name}"]
    out += [", ".join(str(int(i)) for i in ids[k:k + 16]) for k in range(0, ids.size, 16)]
    return out


def write_deck(case: Case, path: Path) -> None:
    """The ``ccx`` input of ``case`` (problems ``neo``, ``neo10``: a rigid target) at
    ``path`` (``NAME.inp``)."""
    tgt = next(b for b in case.bodies if b.rigid)
    src = next(b for b in case.bodies if not b.rigid)
    s = settings(case)
    n_src = len(src.points)
    # nodes: ball 2's 1..n, the target's surface nodes after them, then its centre
    t_nodes = np.unique(tgt.faces)
    t_id = np.zeros(len(tgt.points), dtype=np.int64)
    t_id[t_nodes] = n_src + 1 + np.arange(t_nodes.size)
    centre_id = n_src + t_nodes.size + 1
    centre = tgt.points.mean(axis=0)  # the sphere's centre (its mesh is symmetric)
    L = ["*HEADING", f"tetcontact peers: {case.name}, {case.steps} steps of {case.dt} s"]
    L += ["*NODE, NSET=NALL"]
    L += _lines(np.arange(1, n_src + 1), src.points, "%.13g")
    L += _lines(t_id[t_nodes], tgt.points[t_nodes], "%.13g")
    L += [f"{centre_id}, %.13g, %.13g, %.13g" % tuple(centre)]
    kind, cells = ccx_cells(src)
    L += [f"*ELEMENT, TYPE={kind}, ELSET=BALL"]
    L += _lines(np.arange(1, len(cells) + 1), cells + 1, "%d")
    # (a, c, b, centre): positive volume for an outward (a, b, c); face S1 is (a, c, b)
    f = t_id[tgt.faces]
    cone = np.c_[f[:, 0], f[:, 2], f[:, 1], np.full(len(f), centre_id)]
    e0 = len(src.cells) + 1
    L += ["*ELEMENT, TYPE=C3D4, ELSET=TARGET"]
    L += _lines(np.arange(e0, e0 + len(cone)), cone, "%d")
    L += _set("DRIVEN", src.driven_nodes + 1)
    L += _set("SLAVEN", src.surface + 1)
    L += _set("TFIX", np.r_[t_id[t_nodes], centre_id])
    L += ["*SURFACE, NAME=SLAVE, TYPE=NODE", "SLAVEN",
          "*SURFACE, NAME=MASTER, TYPE=ELEMENT", "TARGET, S1",
          "*MATERIAL, NAME=RUBBER", "*HYPERELASTIC, NEO HOOKE",
          f"{s['C10']:.13g}, {s['D1']:.13g}",
          "*SOLID SECTION, ELSET=BALL, MATERIAL=RUBBER",
          "*MATERIAL, NAME=HELD", "*ELASTIC", f"{TARGET_E:.6g}, 0.3",
          "*SOLID SECTION, ELSET=TARGET, MATERIAL=HELD",
          "*SURFACE INTERACTION, NAME=SI",
          "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR",
          f"{s['K_Pa_per_m']:.13g}, {SIGMA_INF:.13g}",
          "*CONTACT PAIR, INTERACTION=SI, TYPE=NODE TO SURFACE", "SLAVE, MASTER",
          "*BOUNDARY", "TFIX, 1, 3, 0."]
    ids = src.driven_nodes + 1
    for k in range(1, case.steps + 1):
        u = src.driven_velocity * (k * case.dt)
        L += ["*STEP, NLGEOM, INC=1000", "*STATIC, SOLVER=SPOOLES",
              STATIC_LINE, "*BOUNDARY"]
        L += [f"{i}, {c + 1}, {c + 1}, {u[j, c]:.13g}"
              for j, i in enumerate(ids) for c in range(3)]
        L += ["*NODE PRINT, NSET=DRIVEN, TOTALS=ONLY", "RF", "*END STEP"]
    path.write_text("\n".join(L) + "\n")


_TOTAL = re.compile(r"total force \(fx,fy,fz\) for set (DRIVEN|D\d) and time\s+(\S+)")
_END_OF_STEP = 1e-9  # |total time - k| below which a block is the end of step k


def read_forces(dat: Path) -> list[list[float]]:
    """The driven nodes' total reaction (fx, fy, fz) [N] at the end of each step, from
    ``NAME.dat``. ccx writes a block after every converged increment (``*NODE PRINT``'s
    frequency 1): a step that cut back has several; the end of step k is the block at total
    time k (STATIC_LINE)."""
    lines = dat.read_text().splitlines()
    out = []
    for i, line in enumerate(lines):
        m = _TOTAL.search(line)
        if m and abs(float(m.group(2)) - round(float(m.group(2)))) < _END_OF_STEP:
            vals = next(x for x in lines[i + 1:] if x.strip()).split()
            out.append([float(v) for v in vals[-3:]])
    return out


def read_step_totals(dat: Path, what: str, nset: str, times: list[float]) -> list[list[float]]:
    """The last ``total WHAT ... for set NSET and time T`` block of ``NAME.dat`` at each
    of ``times`` [s] (CalculiX prints one block per increment; the step's result is its
    last at the step's end time), as ``(len(times), c)`` rows; a time without a block
    ends the list (a failed run: fewer rows)."""
    pat = re.compile(rf"total {what} (\(fx,fy,fz\) )?for set {nset} and time\s+(\S+)")
    lines = dat.read_text().splitlines()
    found = {}
    for i, line in enumerate(lines):
        m = pat.search(line)
        if m:
            vals = next(x for x in lines[i + 1:] if x.strip()).split()
            found[round(float(m.group(2)), 9)] = [float(v) for v in vals]
    out = []
    for t in times:
        if round(t, 9) not in found:
            break
        out.append(found[round(t, 9)])
    return out


def command(inp: Path) -> list[str]:
    """``ccx`` on ``inp`` (without its ``.inp``), run in its directory."""
    return [available() or "ccx", "-i", inp.stem]
