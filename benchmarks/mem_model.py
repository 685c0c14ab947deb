"""Memory per rank under ``mpirun``, per formulation and size (issue 26, docs/scaling.md,
"Memory per rank, measured"): each case one step, run by ``benchmarks/w9_rank.py`` (RSS
per phase, PETSc's matrix figures; ``--trace``: Python's allocation trace as well), one
run at a time; the results are appended to ``benchmarks/mem_results.json`` (one entry
per run, written after each so a stopped series keeps what it measured), with the load
average before and after (the machine is shared: times are not comparable between
runs, memory is).

    .venv/bin/python benchmarks/mem_model.py CASE@SIZE:RANKS ... [--trace] [--out FILE]
    .venv/bin/python benchmarks/mem_model.py --fit [--out FILE]

``--fit`` fits, per case (or per ``fit_group`` of a run: runs of one code version), the
largest per-rank peak RSS of its runs to
``a + b m + c m / P`` (m tets, P ranks; least squares; with runs on one rank count only,
``a + s m`` with s = b + c / P) and writes the fits into the file's ``"fits"``.

CASE: ``mortar`` (two deformable tet4 balls, the geometry of
``examples/two_deformable_balls.toml``, pressed 0.5 mm in one step; SIZE the first
ball's element size [m], the second's 0.6 % coarser), ``paper``, ``frictionless``,
``coulomb`` (mu = 0.3), ``neo`` (Neo-Hookean, nu = 0.45, frictionless): W4's scenario
(``benchmarks/w4_million.toml``) at the hemisphere's element size SIZE [m]. RANKS: 1 or 2.
Benchmarks, not tests: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

MORTAR = """\
[run]
dt = 1.0
steps = 1
snapshots = []

[[bodies]]
name = "ball1"
kind = "deformable"
mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = {a} }}
material = {{ E = 5.0e7, nu = 0.49 }}
element = "tet4"

[[bodies.boundary]]
select = {{ surface = true, halfspace = {{ point = [0.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }} }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

[[bodies]]
name = "ball2"
kind = "deformable"
mesh = {{ shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = {b} }}
material = {{ E = 5.0e7, nu = 0.49 }}
element = "tet4"

[[bodies.boundary]]
select = {{ surface = true, halfspace = {{ point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
velocity = {{ x = -0.0015, y = 0.0, z = 0.0 }}

[[contact]]
pair = ["ball1", "ball2"]
formulation = "mortar"
"""

MORTAR_PAIRS = {"0.00328": "0.0033", "0.0026": "0.00261", "0.0021": "0.00211",
                "0.00165": "0.00166"}


def case_text(case: str, size: str) -> str:
    """The scenario of ``case`` at element size ``size`` (a string, as in the TOML)."""
    if case == "mortar":
        return MORTAR.format(a=size, b=MORTAR_PAIRS.get(size, size))
    text = (HERE / "w4_million.toml").read_text()
    text = re.sub(r'(shape = "hemisphere".*?size = )([0-9.eE+-]+)', rf"\g<1>{size}", text)
    if case == "paper":
        return text
    form = {"frictionless": "frictionless", "coulomb": "coulomb", "neo": "frictionless"}[case]
    text = text.replace('formulation = "paper"', f'formulation = "{form}"'
                        + ("\nfriction = 0.3" if case == "coulomb" else ""))
    if case == "neo":
        text = text.replace("material = { E = 5.0e7, nu = 0.49 }",
                            'material = { model = "neo-hookean", E = 5.0e7, nu = 0.45 }')
    return text


def _load() -> list[float]:
    return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]


def run(case: str, size: str, ranks: int, trace: bool) -> dict:
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1",
               PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if trace:
        env["W9_MEM_TRACE"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{case}.toml"
        path.write_text(case_text(case, size))
        out = Path(tmp) / "out"
        env["W9_RANK_DIR"] = tmp
        cmd = ["mpirun", "-q", "-n", str(ranks), sys.executable, str(HERE / "w9_rank.py"),
               "run", str(path), "-o", str(out), "--quiet", "--solver", "petsc"]
        load0, t0 = _load(), time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall, load1 = time.perf_counter() - t0, _load()
        per_rank = []
        for f in sorted(Path(tmp).glob("rank*.json")):
            try:
                per_rank.append(json.loads(f.read_text()))
            except ValueError:  # a rank stopped while writing it
                per_rank.append({"rss_mb": None, "unreadable": f.name})
        try:
            summary = json.loads((out / "summary.json").read_text())
        except (OSError, ValueError):
            summary = {}
    bodies = summary.get("bodies") or {}
    tets = (sum(b.get("elements", 0) for b in bodies.values()) if bodies
            else (summary.get("source") or {}).get("elements"))
    nodes = (sum(b.get("nodes", 0) for b in bodies.values()) if bodies
             else (summary.get("source") or {}).get("nodes"))
    return {"case": case, "size": size, "ranks": ranks, "traced": trace,
            "exit": p.returncode, "stderr": p.stderr.strip()[-600:] if p.returncode else "",
            "wall": round(wall, 1), "load_before": load0, "load_after": load1,
            "tets": tets, "nodes": nodes, "phases_rank0": summary.get("timings", {}),
            "distribution": summary.get("distribution"),
            "final_force": summary.get("final_force"),
            "active_set_iterations": summary.get("active_set_iterations"),
            "contact_iterations": summary.get("contact_iterations"),
            "step_control": summary.get("step_control"),
            "per_rank": per_rank}


def fit(runs: list[dict]) -> dict:
    """Per case: the peak per rank [MB] fitted to ``a + b m + c m / P`` (or ``a + s m``)."""
    import numpy as np

    out = {}
    group = lambda r: r.get("fit_group", r["case"])  # noqa: E731 - runs of one code version
    for case in sorted({group(r) for r in runs}):
        rs = [r for r in runs if group(r) == case and r["exit"] == 0 and r.get("tets")
              and all(x.get("rss_mb") for x in r["per_rank"])]
        if len({r["tets"] for r in rs}) < 2:
            continue
        m = np.array([float(r["tets"]) for r in rs])
        P = np.array([float(r["ranks"]) for r in rs])
        y = np.array([max(x["rss_mb"] for x in r["per_rank"]) for r in rs])
        if len(set(P)) > 1 and len(rs) >= 3:
            X = np.c_[np.ones_like(m), m, m / P]
            coef, *_ = np.linalg.lstsq(X, y, rcond=None)
            f = {"a_mb": coef[0], "b_kb_per_tet": coef[1] * 1024, "c_kb_per_tet": coef[2] * 1024}
            pred = X @ coef
        else:
            X = np.c_[np.ones_like(m), m]
            coef, *_ = np.linalg.lstsq(X, y, rcond=None)
            f = {"a_mb": coef[0], f"slope_kb_per_tet_at_P{int(P[0])}": coef[1] * 1024}
            pred = X @ coef
        f = {k: round(float(v), 3) for k, v in f.items()}
        f["points"] = [[int(a), int(b), round(float(c))] for a, b, c in zip(m, P, y, strict=True)]
        f["max_residual_mb"] = round(float(np.abs(pred - y).max()), 1)
        out[case] = f
        print(case, f)
    return out


# holders of the arrays alive at the solve's peak (``w9_rank._arrays``) that scale with
# the rank's own elements; every other holder scales with the whole mesh (its nodes or
# cells, on every rank)
OWN = ("StiffnessAssembler.scatter", "SlotGather.order", "SlotGather.starts",
       "SlotMap.base", "SlotMap.stride", "StiffnessAssembler._blocks",
       "StiffnessAssembler.full_to_upper", "StiffnessAssembler.indices", "solve:K.data",
       "solve:K.indices", "factor_sum:A_part.data", "factor_sum:A_part.indices",
       "DirichletSolver._pattern", "_ReducedPattern.gather", "_ReducedPattern.indices",
       "PaperStepper.stress", "StiffnessAssembler.cells", "PieceWriter.local_cells",
       "ElementShare.elements")


def account(run: dict, tets_to: float) -> dict:
    """Rank 0's peak at its first factor (after ``KSPSetUp``), array by array [MB] and per
    own or per mesh tet [B], and each scaled to ``tets_to`` tets on the same rank count:
    the own-element arrays and PETSc's by the own elements, the rest by the mesh."""
    r0 = run["per_rank"][0]
    f = r0["petsc_factors"][0]
    own = float(run["distribution"]["elements_per_part"][0])
    m = float(run["tets"])
    k_own, k_all = tets_to / run["ranks"] / own, tets_to / m
    rows, listed = [], 0.0
    for name, (mb, _n) in f["arrays"]["by_holder_mb"].items():
        mine = name in OWN
        listed += mb
        rows.append({"array": name, "mb": mb, "scales_with": "own tets" if mine else "mesh",
                     "bytes_per_tet": round(mb * 2**20 / (own if mine else m), 1),
                     "mb_scaled": round(mb * (k_own if mine else k_all), 1)})
    small = f["arrays"]["total_mb"] - listed
    if "rss_after_rows_mb" in f:  # the rows by CSR: the matrix is made between them
        petsc_matrix = f["rss_before_setup_mb"] - f["rss_after_rows_mb"]
    else:  # an earlier record: PETSc's COO assembly
        petsc_matrix = f["rss_after_coo_mb"] - f["rss_before_coo_mb"]
    petsc_gamg = f["rss_after_setup_mb"] - f["rss_before_setup_mb"]
    rest = f["rss_after_setup_mb"] - f["arrays"]["total_mb"] - petsc_matrix - petsc_gamg
    out = {"rss_at_setup_mb": f["rss_after_setup_mb"], "peak_mb": r0["rss_mb"],
           "own_tets": own, "tets": m, "tets_to": tets_to, "arrays": rows,
           "arrays_below_listed_mb": round(small, 1),
           "petsc_matrix_and_coo_mb": round(petsc_matrix, 1),
           "petsc_aij_mb": f["operator"]["aij_mb_rank"],
           "petsc_gamg_setup_mb": round(petsc_gamg, 1),
           "gamg_levels_aij_mb": round(sum(lv["operator"]["aij_mb_rank"] + lv.get(
               "interpolation", {}).get("aij_mb_rank", 0.0) for lv in f["gamg_levels"][:-1])
               + f["gamg_levels"][-1]["interpolation"]["aij_mb_rank"], 1),
           "rest_mb": round(rest, 1)}
    scaled = (sum(x["mb_scaled"] for x in rows) + small * k_all
              + (petsc_matrix + petsc_gamg) * k_own)
    # the rest: the process (about 0.25 GB with PETSc and MPI) and what the allocator kept
    # of the mesh phase's transients, by the mesh
    base = 250.0
    out["rss_at_setup_scaled_mb"] = round(scaled + base + (rest - base) * k_all, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", help="CASE@SIZE:RANKS")
    ap.add_argument("--trace", action="store_true")
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--account", metavar="TETS", type=float,
                    help="with --fit: the per-array account of the paper runs, scaled to TETS")
    ap.add_argument("--out", default=str(HERE / "mem_results.json"))
    args = ap.parse_args()
    out = Path(args.out)
    if args.fit:
        data = json.loads(out.read_text())
        data["fits"] = fit(data["runs"])
        if args.account:
            data["accounts"] = [account(r, args.account) for r in data["runs"]
                                if r["case"] == "paper" and r["exit"] == 0 and r["per_rank"]
                                and r.get("distribution")
                                and r["per_rank"][0].get("petsc_factors")]
            for a in data["accounts"]:
                print(json.dumps({k: v for k, v in a.items() if k != "arrays"}))
                for x in a["arrays"][:24]:
                    print("   ", x)
        out.write_text(json.dumps(data, indent=1) + "\n")
        return
    for spec in args.runs:
        name, ranks = spec.rsplit(":", 1)
        case, size = name.split("@")
        r = run(case, size, int(ranks), args.trace)
        data = json.loads(out.read_text()) if out.exists() else {"runs": []}
        data["runs"].append(r)
        out.write_text(json.dumps(data, indent=1) + "\n")
        peaks = [round(x["rss_mb"]) for x in r["per_rank"] if x.get("rss_mb")]
        print(f"{spec}: exit {r['exit']}, {r['tets']} tets, {r['wall']} s, load "
              f"{r['load_before'][0]:.1f}/{r['load_after'][0]:.1f}, peak RSS per rank {peaks} MB",
              flush=True)


if __name__ == "__main__":
    main()
