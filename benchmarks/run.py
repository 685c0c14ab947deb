"""Performance workloads W1-W5 of issue 6, W6 of issue 12 (two deformable balls, dual
mortar) and the scikit-fem + SciPy baseline.

Each workload runs in its own subprocess (so its peak RSS is its own); the table is
printed and written to ``benchmarks/results.json``. Benchmarks, not tests: nothing here
asserts a time.

    .venv/bin/python benchmarks/run.py [--smoke] [--only W1,W2,...]

``--smoke`` runs every workload on small meshes (seconds; CI uses it so the harness
cannot rot). Targets (2-core machine): W1 <= 10 s and <= 1.5 GB, W2 <= 0.15 s,
W3 <= 20 ms per step, W4 <= 60 s and <= 8 GB, W5 <= 60 s. O1 (output overhead per step,
``bench_output.py``: 3000 steps on a 24-tet mesh) reports, with no target.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
EXAMPLE = ROOT / "examples" / "two_balls.toml"
TARGETS = {"W1": "<= 10 s, <= 1.5 GB", "W2": "<= 0.15 s", "W3": "<= 20 ms/step",
           "W4": "<= 60 s, <= 8 GB", "W5": "<= 60 s (report)", "O1": "report",
           "W6": "<= 2.5 x W1", "baseline": "-"}


def _scenario_text(smoke: bool, element: str = "tet4") -> str:
    text = EXAMPLE.read_text()
    if smoke:
        text = (text.replace("size = 0.00328", "size = 0.012")
                .replace("size = 0.0033", "size = 0.012")
                .replace("steps = 25", "steps = 3").replace("snapshots = [5.0, 10.0, 15.0, 25.0]",
                                                             "snapshots = [2.0]"))
    return text.replace('element = "tet4"', f'element = "{element}"')


def _run_cli(text: str, name: str) -> dict:
    from tetcontact.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / f"{name}.toml"
        case.write_text(text)
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        code = main(["run", str(case), "-o", str(out), "--overwrite", "--quiet"])
        wall = time.perf_counter() - t0
        summary = json.loads((out / "summary.json").read_text())
    return {"seconds": wall, "exit": code, "phases": summary.get("timings", {}),
            "steps": summary.get("steps_completed"), "status": summary.get("status"),
            "per_step": wall / max(summary.get("steps_completed") or 1, 1),
            "final_force": summary.get("final_force")}


def _w1(smoke: bool) -> dict:
    # mesh cache warm-up (the target is stated with meshes already generated)
    import re

    warm = re.sub(r"steps = \d+", "steps = 1", _scenario_text(smoke))
    _run_cli(re.sub(r"snapshots = \[.*\]", "snapshots = []", warm), "warm")
    return _run_cli(_scenario_text(smoke), "w1")


def _w5(smoke: bool) -> dict:
    return _run_cli(_scenario_text(smoke, "tet10"), "w5")


def _source_mesh(smoke: bool):
    from tetcontact.mesh.generate import generate_cached

    return generate_cached("sphere", order=1, center=[0.101, 0.0, 0.0], radius=0.05,
                           size=0.012 if smoke else 0.0033)


def _w2(smoke: bool) -> dict:
    from tetcontact.fem import Material, StiffnessAssembler

    mesh = _source_mesh(smoke)
    mat = Material(5e7, 0.49)
    t0 = time.perf_counter()
    asm = StiffnessAssembler(mesh.cells, mesh.n_points)
    build = time.perf_counter() - t0
    times = []
    for k in range(5):
        moved = mesh.points * (1.0 + 1e-3 * k)
        t0 = time.perf_counter()
        asm.assemble(moved, mat)
        times.append(time.perf_counter() - t0)
    return {"seconds": min(times), "phases": {"pattern": build, "assembly": min(times)},
            "tets": mesh.n_cells}


def _w3(smoke: bool) -> dict:
    import numpy as np

    from tetcontact.contact.detect import find_collision_nodes
    from tetcontact.contact.project import project_to_surface
    from tetcontact.contact.target import RigidTarget
    from tetcontact.mesh.boundary import compute_boundary
    from tetcontact.mesh.generate import generate_cached

    target = RigidTarget(generate_cached("sphere", order=1, center=[0.0, 0.0, 0.0],
                                         radius=0.05, size=0.012 if smoke else 0.00328))
    src = _source_mesh(smoke)
    surf = compute_boundary(src).nodes
    y = src.points[surf] - np.array([0.008, 0.0, 0.0])  # 7 mm overlap: a step late in W1
    det, proj = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        hits = find_collision_nodes(target, y).index
        det.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        project_to_surface(target, y[hits])
        proj.append(time.perf_counter() - t0)
    return {"seconds": min(det) + min(proj), "phases": {"detection": min(det),
            "projection": min(proj)}, "collision_nodes": int(len(hits))}


def _w4(smoke: bool) -> dict:
    text = (HERE / "w4_million.toml").read_text()
    if smoke:
        # the source's element size (the only hemisphere line): 10 mm for the smoke run
        src = re.compile(r'(shape = "hemisphere".*?size = )([0-9.eE+-]+)')
        if not src.search(text):
            raise SystemExit("benchmarks/w4_million.toml: no hemisphere size to shrink for --smoke")
        text = src.sub(r"\g<1>0.01", text)
    return _run_cli(text, "w4")


def _o1(smoke: bool) -> dict:
    """Output overhead per step: many small steps (bench_output.py)."""
    sys.path.insert(0, str(HERE))
    from bench_output import run

    r = run(30 if smoke else 3000, 1)
    return {"seconds": r["wall_seconds"],
            "phases": {"output_per_step": r["output_ms_per_step"] / 1e3,
                       "compute_per_step": r["compute_ms_per_step"] / 1e3},
            "bytes_per_step": r["bytes_per_step"], "state_bytes": r["state_bytes_at_end"]}


def _baseline(smoke: bool) -> dict:
    """scikit-fem assembly + SciPy spsolve of one step of the W1 source (REFERENCE.md)."""
    import numpy as np
    import scipy.sparse.linalg as spla
    import skfem
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    mesh = _source_mesh(smoke)
    t0 = time.perf_counter()
    m = skfem.MeshTet(mesh.points.T.copy(), mesh.cells.T.copy())
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    K = skfem.asm(linear_elasticity(*lame_parameters(5e7, 0.49)), basis)
    t_asm = time.perf_counter() - t0
    x = m.p.T
    right = m.boundary_nodes()
    right = right[x[right, 0] >= 0.101]
    D = basis.nodal_dofs[:, right].ravel()
    u = np.zeros(K.shape[0])
    u[basis.nodal_dofs[0, right]] = -1e-3
    t0 = time.perf_counter()
    sol = skfem.solve(*skfem.condense(K, x=u, D=D), solver=spla.spsolve)
    t_solve = time.perf_counter() - t0
    del sol
    return {"seconds": t_asm + t_solve, "phases": {"assembly": t_asm, "solve": t_solve}}


W6_STEPS = 25  # the example's steps (a measurement of the first steps may lower it)


def _w6(smoke: bool) -> dict:
    """Two deformable balls by dual mortar through the real run path
    (``tetcontact run examples/two_deformable_balls.toml``: meshes, stepper, every output
    file, as W1): ball 1's left half held, ball 2's right half driven -1 mm per step in
    x. Time per phase from summary.json; the mesh cache is warmed first, as for W1."""
    text = (ROOT / "examples" / "two_deformable_balls.toml").read_text()
    steps = 3 if smoke else W6_STEPS
    if smoke:
        text = text.replace("size = 0.00328", "size = 0.012").replace("size = 0.0033",
                                                                      "size = 0.012")
    text = re.sub(r"steps = \d+", f"steps = {steps}", text)
    _run_cli(re.sub(r"steps = \d+", "steps = 1", text), "w6warm")
    return _run_cli(text, "w6")


WORKLOADS = {"W1": _w1, "W2": _w2, "W3": _w3, "W4": _w4, "W5": _w5, "O1": _o1,
             "W6": _w6, "baseline": _baseline}


def _worker(name: str, smoke: bool) -> None:
    res = WORKLOADS[name](smoke)
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(res))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="small meshes (CI)")
    ap.add_argument("--only", default="", help="comma-separated subset, e.g. W1,W3")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(HERE / "results.json"))
    args = ap.parse_args()
    if args.worker:
        _worker(args.worker, args.smoke)
        return 0
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(WORKLOADS)
    if "W1" in names and "baseline" not in names and not args.only:
        names.append("baseline")
    results = {}
    for name in names:
        cmd = [sys.executable, __file__, "--worker", name] + (["--smoke"] if args.smoke else [])
        p = subprocess.run(cmd, capture_output=True, text=True)
        line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
        if p.returncode or not line:
            results[name] = {"error": (p.stderr or p.stdout).strip().splitlines()[-1:]}
        else:
            results[name] = json.loads(line[-1][7:])
        r = results[name]
        phases = ", ".join(f"{k} {v:.3f}" for k, v in r.get("phases", {}).items())
        print(f"{name:9s} {r.get('seconds', float('nan')):8.3f} s  "
              f"RSS {r.get('peak_rss_mb', float('nan')):7.0f} MB  target {TARGETS[name]:20s} "
              f"{phases} {r.get('error', '')}", flush=True)
    if "W1" in results and "baseline" in results and "per_step" in results["W1"]:
        ratio = results["W1"]["per_step"] / results["baseline"]["seconds"]
        results["ratio_w1_step_over_baseline"] = ratio
        print(f"tetcontact W1 time per step / baseline one step (scikit-fem + SciPy): {ratio:.3f}")
    if "W1" in results and "W6" in results and "seconds" in results["W6"] \
            and "seconds" in results["W1"]:
        ratio = results["W6"]["seconds"] / results["W1"]["seconds"]
        results["ratio_w6_over_w1"] = ratio
        print(f"W6 (two deformable balls, mortar) / W1 (one deformable ball), same run: "
              f"{ratio:.2f}")
    results["machine"] = {"python": platform.python_version(), "cpu": platform.processor(),
                          "nproc": __import__("os").cpu_count(), "smoke": args.smoke}
    Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
