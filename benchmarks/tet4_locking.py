"""Volumetric locking of tet4: the contact force of tet4 against tet10 as nu nears 0.5.

The case (docs/scenario.md, "Volumetric locking of tet4"): a hemisphere of radius
R = 20 mm, E = 1e7 Pa, its pole touching a rigid flat, its flat face clamped (x = y = 0)
and moved 0.5 mm towards the flat in one step; frictionless contact, linear elasticity.
Each nu of ``NUS`` is run with tet4 and with tet10 on two meshes (``MESHES``): the finer
graded one (0.8 mm within 6 mm of the pole, 3 mm elsewhere) and a coarser uniform one
(2.6 mm). The contact radius is about sqrt(R d) = 3.2 mm.

Every run goes through ``tetcontact run`` (the user's path), one after the other in this
process; the force is summary.json's ``final_force`` z. The table is printed as the
Markdown of docs/scenario.md and written, with the ratios tet4 / tet10 computed from the
printed forces (those are ``scenario.TET4_LOCKING``), to ``--out`` (JSON).

    .venv/bin/python benchmarks/tet4_locking.py [--smoke] [--out FILE]

``--smoke``: 6 mm elements, nu = 0.3 and 0.49 only (seconds; checks the harness).
A measurement, not a test: nothing here asserts a force.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

NUS = (0.3, 0.45, 0.47, 0.49, 0.495)
R = 0.02  # hemisphere radius [m]
DEPTH = 5e-4  # approach of the flat face [m]
E = 1.0e7  # Young's modulus [Pa]
# name -> (global element size [m], refinement at the pole (radius [m], size [m]) or None)
MESHES = {"fine": (0.003, (0.006, 0.0008)), "coarse": (0.0026, None)}
SMOKE_MESHES = {"fine": (0.006, None), "coarse": (0.008, None)}

CASE = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 1

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.005], upper = [0.03, 0.03, 0.0], size = 0.01 }}

[source]
material = {{ E = {E}, nu = {nu} }}
element = "{element}"

[source.mesh]
shape = "hemisphere"
center = [0.0, 0.0, {R}]
radius = {R}
axis = [0.0, 0.0, -1.0]
size = {size}
{refine}

[[source.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = {v} }}
"""


def scenario_text(nu: float, element: str, mesh: tuple) -> str:
    """The TOML of one run: nu [-], element "tet4" | "tet10", mesh as in ``MESHES``."""
    size, refine = mesh
    ref = ("" if refine is None else
           f"refine = {{ point = [0.0, 0.0, 0.0], radius = {refine[0]}, size = {refine[1]} }}")
    return CASE.format(R=R, size=size, refine=ref, E=E, nu=nu, element=element, v=-DEPTH)


def run_force(nu: float, element: str, mesh: tuple, work: Path) -> tuple[float, int]:
    """Contact force [N] on the flat and the source's node count of one run."""
    from tetcontact.cli import main

    case = work / f"{element}_{nu:g}_{mesh[0]:g}.toml"
    case.write_text(scenario_text(nu, element, mesh))
    out = case.with_suffix("")
    err = io.StringIO()  # the run's own warnings (locking, strain) are not the table's
    with contextlib.redirect_stderr(err):
        code = main(["run", str(case), "-o", str(out), "--quiet", "--overwrite"])
    if code != 0:
        raise SystemExit(f"{case.name}: exit {code}: {err.getvalue().strip()}")
    summary = json.loads((out / "summary.json").read_text())
    return float(summary["final_force"][2]), int(summary["source"]["nodes"])


def measure(nus, meshes, work: Path) -> list[dict]:
    """One row per nu: the forces [N] (as printed, 3 decimals) and their ratios."""
    rows = []
    for nu in nus:
        row: dict = {"nu": nu}
        for name, mesh in meshes.items():
            for element in ("tet4", "tet10"):
                f, nodes = run_force(nu, element, mesh, work)
                row[f"{element}_{name}"] = round(f, 3)
                row[f"nodes_{element}_{name}"] = nodes
            row[f"ratio_{name}"] = round(row[f"tet4_{name}"] / row[f"tet10_{name}"], 3)
        print(f"nu = {nu:g}: {row}", file=sys.stderr, flush=True)
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    """The table of docs/scenario.md (forces in N)."""
    lines = ["| ν | tet4, finer [N] | tet10, finer [N] | tet4, coarser [N] | tet10, coarser [N] "
             "| tet4 / tet10, finer | tet4 / tet10, coarser |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['nu']:g} | {r['tet4_fine']:.3f} | {r['tet10_fine']:.3f} | "
                     f"{r['tet4_coarse']:.3f} | {r['tet10_coarse']:.3f} | "
                     f"{r['ratio_fine']:.3f} | {r['ratio_coarse']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="coarse meshes, two nu")
    ap.add_argument("--out", type=Path, default=HERE / "tet4_locking.json")
    args = ap.parse_args(argv)
    nus, meshes = ((0.3, 0.49), SMOKE_MESHES) if args.smoke else (NUS, MESHES)
    with tempfile.TemporaryDirectory() as tmp:
        rows = measure(nus, meshes, Path(tmp))
    table = markdown(rows)
    print(table)
    constants = tuple((r["nu"], r["ratio_fine"], r["ratio_coarse"]) for r in rows)
    print(f"TET4_LOCKING = {constants!r}")
    args.out.write_text(json.dumps({"case": __doc__.split("\n\n")[1], "meshes": meshes,
                                    "rows": rows, "TET4_LOCKING": constants}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
