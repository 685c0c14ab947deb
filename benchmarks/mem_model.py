"""Memory per rank under ``mpirun``, per formulation and size (issue 26, docs/scaling.md,
"Memory per rank, measured"): each case one step, run by ``benchmarks/w9_rank.py`` (RSS
per phase, PETSc's matrix figures; ``--trace``: Python's allocation trace as well), one
run at a time; the results are appended to ``benchmarks/mem_results.json`` (one entry
per run, written after each so a stopped series keeps what it measured), with the load
average before and after (the machine is shared: times are not comparable between
runs, memory is).

    .venv/bin/python benchmarks/mem_model.py CASE@SIZE:RANKS ... [--trace] [--out FILE]
    .venv/bin/python benchmarks/mem_model.py --fit [--out FILE]

``--fit`` fits, per case, the largest per-rank peak RSS of its runs to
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
    for case in sorted({r["case"] for r in runs}):
        rs = [r for r in runs if r["case"] == case and r["exit"] == 0 and r.get("tets")
              and all(x.get("rss_mb") for x in r["per_rank"])]
        if len(rs) < 2:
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
        f["points"] = [[int(a), int(b), round(float(c))] for a, b, c in zip(m, P, y)]
        f["max_residual_mb"] = round(float(np.abs(pred - y).max()), 1)
        out[case] = f
        print(case, f)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", help="CASE@SIZE:RANKS")
    ap.add_argument("--trace", action="store_true")
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--out", default=str(HERE / "mem_results.json"))
    args = ap.parse_args()
    out = Path(args.out)
    if args.fit:
        data = json.loads(out.read_text())
        data["fits"] = fit(data["runs"])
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
