"""A diagnostic of CalculiX's gap conductance (docs/validation_thermal.md, "A peer"): a
flat punch on a wider block, where the heat flow has bounds without a closed form.

A 10 x 10 x 10 mm punch (k = 50 W/(m K), E = 2e11 Pa, nu = 0, its top at 400 K and
pressed 10 um) on a 20 x 20 x 10 mm block (k = 200 W/(m K), E = 7e10 Pa, nu = 0, its
bottom held and at 300 K), h = 1e4 W/(m^2 K), steady. The heat flow Q lies between
A dT / (H1/k1 + 1/h + H2/k2) (the block's part outside the punch removed: a smaller
conductivity can only lower Q) and A dT / (H1/k1 + 1/h) (the block a perfect conductor:
a constraint on the temperature can only raise it); both are exact in tet4 (T linear in
z), so they bound every consistent discretisation of the gap term. tetcontact (dual
mortar) and CalculiX (``write_thermal_deck``, node to surface and surface to surface)
run on the same meshes, each slave in turn. ``--equal``: the block cut to the punch's
section (10 x 10 mm, its mesh size kept): then Q is the series closed form, the lower
bound, exactly.

Run: ``PYTHONPATH=src python benchmarks/peers/thermal_punch.py [--equal]`` (needs ``ccx``).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from peers import calculix  # noqa: E402
from peers.problems import Body, Case  # noqa: E402

W, H, K, T, E = 0.01, 0.01, (50.0, 200.0), (400.0, 300.0), (2.0e11, 7.0e10)
H_GAP, PRESS = 1.0e4, 1.0e-5  # [W/(m^2 K)], [m]
BOXES = {"punch": dict(lower=(0.005, 0.005, 0.0), upper=(0.015, 0.015, 0.01), size=0.0035),
         "block": dict(lower=(0.0, 0.0, -0.01), upper=(0.02, 0.02, 0.0), size=0.004)}
EQUAL = dict(BOXES, block=dict(lower=(0.005, 0.005, -0.01), upper=(0.015, 0.015, 0.0),
                               size=0.004))


def bounds() -> tuple[float, float]:
    """(lower, upper) bounds of Q [W] (module text)."""
    a, dt = W * W, T[0] - T[1]
    return a * dt / (H / K[0] + 1.0 / H_GAP + H / K[1]), a * dt / (H / K[0] + 1.0 / H_GAP)


def scenario(slave: str, boxes: dict = BOXES) -> str:
    """tetcontact's scenario of the punch (``boxes``: BOXES or EQUAL) with ``slave`` the
    mortar slave."""
    parts = ['[run]\ndt = 1.0\nsteps = 1\nthermal = "steady"\n']
    for i, (name, b) in enumerate(boxes.items()):
        group, v = ("zmax", -PRESS) if name == "punch" else ("zmin", 0.0)
        parts.append(f"""
[[bodies]]
name = "{name}"
kind = "deformable"
mesh = {{ shape = "box", lower = {list(b['lower'])}, upper = {list(b['upper'])}, \
size = {b['size']} }}
material = {{ E = {E[i]}, nu = 0.0, conductivity = {K[i]} }}

[[bodies.boundary]]
select = {{ group = "{group}" }}
velocity = {{ x = 0.0, y = 0.0, z = {v} }}

[[bodies.thermal]]
select = {{ group = "{group}" }}
temperature = {T[i]}
""")
    parts.append(f'\n[[contact]]\npair = ["punch", "block"]\nformulation = "mortar"\n'
                 f'conductance = {H_GAP}\nslave = "{slave}"\n')
    return "".join(parts)


def case(boxes: dict = BOXES) -> Case:
    """The punch and the block as the decks see them (the scenario's meshes)."""
    from tetcontact.mesh.boundary import compute_boundary
    from tetcontact.mesh.generate import generate_cached

    bodies = []
    for i, (name, b) in enumerate(boxes.items()):
        m = generate_cached("box", order=1, **b)
        bd = compute_boundary(m)
        nodes = np.unique(m.face_groups["zmax" if name == "punch" else "zmin"])
        vel = np.zeros((nodes.size, 3))
        vel[:, 2] = -PRESS if name == "punch" else 0.0
        bodies.append(Body(name, m.points, m.cells[:, :4], bd.faces[:, :3], bd.nodes, {},
                           E=E[i], nu=0.0, driven_nodes=nodes, driven_velocity=vel,
                           conductivity=K[i], temperature=T[i], thermal_nodes=nodes))
    return Case("thermal", Path("punch.toml"), bodies, 1.0, 1, "punch", False, axis=2,
                conductance=H_GAP)


def main(argv: list[str] | None = None) -> int:
    from tetcontact.io.read_results import read_results
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    if not calculix.available():
        print("ccx not on PATH: skipped")
        return 0
    boxes = EQUAL if "--equal" in (sys.argv[1:] if argv is None else argv) else BOXES
    lo, hi = bounds()
    print("equal sections: Q = the series closed form " if boxes is EQUAL else "bounds: ",
          f"{lo:.6g} W <= Q <= {hi:.6g} W", sep="")
    c = case(boxes)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for slave in ("punch", "block"):
            path = work / f"punch_{slave}.toml"
            path.write_text(scenario(slave, boxes))
            run_scenario(load_scenario(path), work / f"tc_{slave}", quiet=True)
            q = float(read_results(work / f"tc_{slave}").history["punch-block_heat_flow"][0])
            print(f"slave {slave:5s} tetcontact mortar:           Q = {q:.6g} W")
            for contact in ("NODE TO SURFACE", "SURFACE TO SURFACE"):
                inp = work / f"ccx_{slave}_{contact.split()[0].lower()}.inp"
                calculix.write_thermal_deck(c, inp, slave, contact)
                subprocess.run(calculix.command(inp), cwd=work, capture_output=True)
                heat = calculix.read_step_totals(inp.with_suffix(".dat"), "heat generation",
                                                 "T1", [1.0])
                qc = f"{heat[0][0]:.6g} W" if heat else "no result"
                print(f"slave {slave:5s} CalculiX {contact.lower():18s}: Q = {qc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
