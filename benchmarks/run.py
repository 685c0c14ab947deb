"""Performance workloads W1-W5 of issue 6, W6 of issue 12 (two deformable balls, dual
mortar), W7 of issue 13 (the Neo-Hookean two-balls example, Newton), W8 of issue 14
(Coulomb friction) and the scikit-fem + SciPy baseline.

Each workload runs in its own subprocess (so its peak RSS is its own); the table is
printed and written to ``benchmarks/results.json``. Benchmarks, not tests: nothing here
asserts a time.

    .venv/bin/python benchmarks/run.py [--smoke] [--only W1,W2,...] [--threads 1,2]

``--threads 1,2`` runs every workload once per thread count (``TETCONTACT_THREADS`` in its
subprocess, one after the other in one session) and prints the speed-up of each phase,
the parallel fraction p it implies (Amdahl, from the 1- and the largest-count time:
T_n / T_1 = 1 - p + p / n) and the time that fraction projects for 8 and 32 cores.

``--peers`` (docs/performance.md, "Peers"; ``make peers`` installs the peers) runs, in
this invocation, tetcontact and its peers on the same meshes (the thermal problem: also
the heat flow): the Neo-Hookean two balls (tet4 and tet10) against CalculiX, two
deformable hemispheres by mortar against Kratos and a hot hemisphere on a cold block
against CalculiX's coupled analysis
(``benchmarks/peers/``), each code's wall and CPU time, force per step and the ratios;
written to ``benchmarks/peers_results.json`` unless ``--out`` is given. Without ``--only``
it runs the peer comparison alone. ``--peers-steps N``: the first N steps only (every
code); ``--peers-threads``: threads of every code (default 1); ``--peers --smoke``:
coarse meshes, 2 steps (under a minute); ``--peers-problems thermal``: the named problems
only (neo, neo10, mortar, thermal). A peer that is not installed is skipped.

``--smoke`` runs every workload on small meshes (seconds; CI uses it so the harness
cannot rot). Targets (2-core machine): W1 <= 10 s and <= 1.5 GB, W2 <= 0.15 s,
W3 <= 20 ms per step, W4 <= 60 s and <= 8 GB, W5 <= 60 s. O1 (output overhead per step,
``bench_output.py``: 3000 steps on a 24-tet mesh) reports, with no target. W6 and W7
<= 3.0 x W1 (issue 25; the ratios are printed, each measured in the same invocation as
W1). W8 (Coulomb
friction, issue 14): the Hertz hemisphere (tet10, 2 mm at the pole) pressed by 1 mm, then
slid 2 mm along x in 20 steps with mu = 0.3, against the same run with mu = 0 in the same
worker (target: at most 2x, issue 25); ``--smoke``: 6 mm, 4 sliding steps.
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
EXAMPLE_NH = ROOT / "examples" / "two_balls_neo_hookean.toml"
TARGETS = {"W1": "<= 10 s, <= 1.5 GB", "W2": "<= 0.15 s", "W3": "<= 20 ms/step",
           "W4": "<= 60 s, <= 8 GB", "W5": "<= 60 s (report)", "O1": "report",
           "W6": "<= 3.0 x W1 (same run)", "W7": "<= 3.0 x W1 (same run)",
           "W8": "mu=0.3 <= 2.0 x mu=0", "W9": "report (efficiency)",
           "baseline": "-"}

# W8: the Hertz hemisphere pressed by D8 in step 1 (velocity tables), then slid along x
W8 = """\
[run]
formulation = "coulomb"
friction = {mu}
dt = 1.0
steps = {steps}
solver = "auto"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.02], upper = [0.03, 0.03, 0.0], size = 0.01 }}

[source]
mesh = {{ shape = "hemisphere", center = [0.0, 0.0, 0.05], radius = 0.05, axis = [0.0, 0.0, -1.0], size = 0.015, refine = {{ point = [0.0, 0.0, 0.0], radius = 0.014, size = {fine} }} }}
material = {{ E = 5.0e7, nu = 0.3 }}
element = "tet10"

[[source.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = [[0.0, 0.0], [1.0, 0.0], [1.0, {vx}]], y = 0.0, z = [[0.0, -1e-3], [1.0, -1e-3], [1.0, 0.0]] }}
"""


def _scenario_text(smoke: bool, element: str = "tet4", example: Path = EXAMPLE) -> str:
    text = example.read_text()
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
    out = {"seconds": wall, "exit": code, "phases": summary.get("timings", {}),
           "steps": summary.get("steps_completed"), "status": summary.get("status"),
           "per_step": wall / max(summary.get("steps_completed") or 1, 1),
           "contact_iterations": summary.get("contact_iterations"),
           # the mortar path's total of its active-set iterations (its summary.json key)
           "active_set_iterations": summary.get("active_set_iterations"),
           "outer_iterations": (summary.get("friction") or {}).get("outer_iterations"),
           "final_force": summary.get("final_force")}
    control = summary.get("step_control")
    if control:  # finite strain: Newton iterations per step, sub-steps, cut-backs
        its = [sum(s) for s in control["newton_iterations"]]
        out.update(newton_per_step=sum(its) / max(len(its), 1), newton_max=max(its),
                   substeps=sum(len(s) for s in control["newton_iterations"]),
                   cutbacks=sum(control["cutbacks"]),
                   max_strain=(summary.get("max_strain") or {}).get("value"))
    return out


def _w1(smoke: bool) -> dict:
    # mesh cache warm-up (the target is stated with meshes already generated)
    import re

    warm = re.sub(r"steps = \d+", "steps = 1", _scenario_text(smoke))
    _run_cli(re.sub(r"snapshots = \[.*\]", "snapshots = []", warm), "warm")
    return _run_cli(_scenario_text(smoke), "w1")


def _w7(smoke: bool) -> dict:
    """The Neo-Hookean two-balls example (finite strain, Newton), meshes cached as W1's."""
    return _run_cli(_scenario_text(smoke, example=EXAMPLE_NH), "w7")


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


W6_STEPS = 25  # the example's steps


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
    if smoke:  # the example's snapshots (10 s, 25 s) are beyond the smoke run: its last
        text = re.sub(r"snapshots = \[[^\]]*\]", f"snapshots = [{float(steps)}]", text)
    warm = re.sub(r"snapshots = \[[^\]]*\]\n", "", re.sub(r"steps = \d+", "steps = 1", text))
    _run_cli(warm, "w6warm")
    return _run_cli(text, "w6")


def _w8(smoke: bool) -> dict:
    """W8: mu = 0.3 and mu = 0 in the same worker (the ratio is what counts on a shared
    machine); the mesh is generated (cached) before either is timed."""
    slide, fine = (4, 0.006) if smoke else (20, 0.002)
    out = {}
    for mu in (0.0, 0.3):
        text = W8.format(mu=mu, steps=slide + 1, fine=fine, vx=2e-3 / slide)
        if mu == 0.0:  # warm the mesh cache and the compiled kernels
            _run_cli(re.sub(r"steps = \d+", "steps = 1", text), "w8warm")
        r = _run_cli(text, f"w8_{mu}")
        out[f"mu{mu:g}"] = r
    fr, f0 = out["mu0.3"], out["mu0"]
    return {"seconds": fr["seconds"], "phases": fr["phases"], "mu0_seconds": f0["seconds"],
            "mu0_phases": f0["phases"], "ratio": fr["seconds"] / f0["seconds"],
            "outer_iterations": fr.get("outer_iterations"),
            "contact_iterations": fr.get("contact_iterations"),
            "mu0_contact_iterations": f0.get("contact_iterations"),
            "exit": [fr["exit"], f0["exit"]], "status": [fr["status"], f0["status"]]}


def _w9(smoke: bool) -> dict:
    """W4 with the PETSc backend on 1 and 2 MPI ranks (docs/scaling.md): wall time, rank
    0's time per phase, the peak RSS of every rank (in all and per phase,
    ``benchmarks/w9_rank.py``), the partition, parallel efficiency T1 / (2 T2).
    ``W9_SOURCE_SIZE`` (m) replaces W4's source element size (a smaller W4 on a busy
    machine); --smoke: 10 mm. ``W9_LARGE_SIZE`` (m): also the large case, the same
    scenario at that element size on 2 ranks only (one step; 0.00066 m is about
    4 x 10^6 tets), reported under ``large``."""
    import os
    import shutil

    if shutil.which("mpirun") is None:
        raise SystemExit("W9 needs mpirun and petsc4py (make mpi)")
    text = (HERE / "w4_million.toml").read_text()
    size = "0.01" if smoke else os.environ.get("W9_SOURCE_SIZE")
    if size:
        text = _w9_size(text, size)
    runs = {ranks: _w9_run(text, ranks) for ranks in (1, 2)}
    t1, t2 = runs[1]["wall"], runs[2]["wall"]
    result = {"seconds": t2,
              "phases": {f"{k}_2ranks": v for k, v in runs[2]["phases"].items()},
              "runs": runs, "efficiency": t1 / (2 * t2), "speedup": t1 / t2}
    large = os.environ.get("W9_LARGE_SIZE")
    if large and not smoke:
        result["large"] = _w9_run(_w9_size((HERE / "w4_million.toml").read_text(), large), 2)
    return result


def _w9_size(text: str, size: str) -> str:
    return re.sub(r'(shape = "hemisphere".*?size = )([0-9.eE+-]+)', rf"\g<1>{size}", text)


def _w9_run(text: str, ranks: int) -> dict:
    """One W9 run on ``ranks`` ranks: wall, rank 0's phases, every rank's memory."""
    import os

    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "w9.toml"
        case.write_text(text)
        out = Path(tmp) / f"out{ranks}"
        cmd = ["mpirun", "-q", "-n", str(ranks), "--oversubscribe", sys.executable,
               str(HERE / "w9_rank.py"), "run", str(case), "-o", str(out), "--quiet",
               "--solver", "petsc"]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        per_rank = [json.loads(x[5:]) for x in p.stdout.splitlines() if x.startswith("RANK ")]
        try:
            summary = json.loads((out / "summary.json").read_text())
        except (OSError, ValueError):
            summary = {}
        return {"wall": wall, "exit": p.returncode, "stderr": p.stderr.strip()[-400:],
                "phases": summary.get("timings", {}),
                "rss_mb_per_rank": [r["rss_mb"] for r in per_rank],
                "rss_mb_by_phase_per_rank": [r.get("rss_mb_by_phase") for r in per_rank],
                "tets": summary.get("source", {}).get("elements"),
                "nodes": summary.get("source", {}).get("nodes"),
                "distribution": summary.get("distribution"),
                "force_z": summary.get("final_force", [None] * 3)[2]}


def _run_worker(name: str, smoke: bool, threads: int | None) -> dict:
    """One workload in its own subprocess (``TETCONTACT_THREADS=threads`` if given)."""
    import os

    env = dict(os.environ)
    if threads is not None:
        env["TETCONTACT_THREADS"] = str(threads)
    cmd = [sys.executable, __file__, "--worker", name] + (["--smoke"] if smoke else [])
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    if p.returncode or not line:
        return {"error": (p.stderr or p.stdout).strip().splitlines()[-1:]}
    return json.loads(line[-1][7:])


def amdahl(t1: float, tn: float, n: int) -> float:
    """Parallel fraction p of a time measured ``t1`` at 1 and ``tn`` at n threads
    (T_n = T_1 (1 - p + p / n)), clipped to [0, 1]."""
    if not (t1 > 0 and n > 1):
        return 0.0
    return min(1.0, max(0.0, (1.0 - tn / t1) / (1.0 - 1.0 / n)))


def _scaling(name: str, results: dict, counts: list[int]) -> dict:
    """Speed-up per phase from the 1-thread and the largest-count runs, the parallel
    fraction and the projected time at 8 and 32 cores; printed and returned."""
    lo, hi = min(counts), max(counts)
    a, b = results.get(f"{name}@{lo}", {}), results.get(f"{name}@{hi}", {})
    if "seconds" not in a or "seconds" not in b or lo != 1:
        return {}
    rows = {"total": (a["seconds"], b["seconds"])}
    for k, v in a.get("phases", {}).items():
        if k in b.get("phases", {}):
            rows[k] = (v, b["phases"][k])
    out = {}
    for k, (t1, tn) in rows.items():
        p = amdahl(t1, tn, hi)
        out[k] = {"t1": t1, f"t{hi}": tn, "speedup": t1 / tn if tn > 0 else float("nan"),
                  "parallel_fraction": p,
                  "projected_8": t1 * (1 - p + p / 8), "projected_32": t1 * (1 - p + p / 32)}
    print(f"  {name} scaling (1 -> {hi} threads; Amdahl projection from the measured p):")
    for k, r in out.items():
        print(f"    {k:12s} {r['t1']:8.3f} -> {r[f't{hi}']:8.3f} s  x{r['speedup']:.2f}  "
              f"p = {r['parallel_fraction']:.2f}  8 cores {r['projected_8']:.3f} s  "
              f"32 cores {r['projected_32']:.3f} s")
    return out


WORKLOADS = {"W1": _w1, "W2": _w2, "W3": _w3, "W4": _w4, "W5": _w5, "O1": _o1,
             "W6": _w6, "W7": _w7, "W8": _w8, "W9": _w9, "baseline": _baseline}


def _worker(name: str, smoke: bool) -> None:
    import os

    from tetcontact.solve.threads import choose_threads

    choice = choose_threads(None)  # TETCONTACT_THREADS from main(), else the cores
    import numba

    numba.set_num_threads(choice.threads)  # W2, W3 call the kernels directly
    res = WORKLOADS[name](smoke)
    res["threads"] = choice.threads
    res["env_threads"] = os.environ.get("TETCONTACT_THREADS")
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(res))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="small meshes (CI)")
    ap.add_argument("--only", default="", help="comma-separated subset, e.g. W1,W3")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None)
    ap.add_argument("--threads", default="",
                    help="comma-separated thread counts, e.g. 1,2: each workload at each "
                         "(default: one run at TETCONTACT_THREADS or the cores available)")
    ap.add_argument("--peers", action="store_true",
                    help="tetcontact against CalculiX and Kratos on the same meshes")
    ap.add_argument("--peers-steps", type=int, default=None,
                    help="--peers: the first N steps of each problem")
    ap.add_argument("--peers-threads", type=int, default=1,
                    help="--peers: threads of every code (default 1)")
    ap.add_argument("--peers-problems", default=None,
                    help="--peers: comma-separated problems (default: every one, "
                         "neo,neo10,mortar,thermal)")
    ap.add_argument("--peers-keep", default=None,
                    help="--peers: keep the decks and outputs in this directory")
    args = ap.parse_args()
    args.out_given = args.out is not None
    args.out = args.out or str(HERE / "results.json")
    if args.worker:
        _worker(args.worker, args.smoke)
        return 0
    if args.peers and not args.only:
        return _peers(args)
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(WORKLOADS)
    if not args.only and (args.smoke or __import__("shutil").which("mpirun") is None):
        names.remove("W9")  # W9 on request (--only W9): it needs make mpi
    if "W1" in names and "baseline" not in names and not args.only:
        names.append("baseline")
    counts = [int(t) for t in args.threads.split(",") if t.strip()]
    results = {}
    for name in names:
        for nt in counts or [None]:
            key = name if nt is None else f"{name}@{nt}"
            results[key] = _run_worker(name, args.smoke, nt)
            r = results[key]
            phases = ", ".join(f"{k} {v:.3f}" for k, v in r.get("phases", {}).items())
            print(f"{key:11s} {r.get('seconds', float('nan')):8.3f} s  "
                  f"RSS {r.get('peak_rss_mb', float('nan')):7.0f} MB  "
                  f"target {TARGETS[name]:20s} {phases} {r.get('error', '')}", flush=True)
        if len(counts) > 1:
            results[f"{name} scaling"] = _scaling(name, results, counts)
    last = "" if not counts else f"@{max(counts)}"  # with --threads: the largest count
    w1, base = results.get("W1" + last, {}), results.get("baseline" + last, {})
    if "per_step" in w1 and "seconds" in base:
        ratio = w1["per_step"] / base["seconds"]
        results["ratio_w1_step_over_baseline"] = ratio
        print(f"tetcontact W1 time per step / baseline one step (scikit-fem + SciPy): {ratio:.3f}")
    if "ratio" in results.get("W8", {}):
        w8 = results["W8"]
        print(f"W8 mu = 0.3 / mu = 0 (same worker): {w8['ratio']:.2f} "
              f"({w8['seconds']:.1f} s / {w8['mu0_seconds']:.1f} s); outer iterations per "
              f"step {w8['outer_iterations']}; solves {w8['contact_iterations']} / "
              f"{w8['mu0_contact_iterations']}")
    if "W1" in results and "W6" in results and "seconds" in results["W6"] \
            and "seconds" in results["W1"]:
        ratio = results["W6"]["seconds"] / results["W1"]["seconds"]
        results["ratio_w6_over_w1"] = ratio
        print(f"W6 (two deformable balls, mortar) / W1 (one deformable ball), same run: "
              f"{ratio:.2f}")
    if "W7" in results and "W1" in results and "seconds" in results["W1"] \
            and "seconds" in results["W7"]:
        w7 = results["W7"]
        ratio = w7["seconds"] / results["W1"]["seconds"]
        results["ratio_w7_over_w1"] = ratio
        print(f"W7 (Neo-Hookean, Newton) / W1 wall time, same run: {ratio:.2f}; Newton "
              f"iterations per step {w7.get('newton_per_step', float('nan')):.2f} (max "
              f"{w7.get('newton_max')}), sub-steps {w7.get('substeps')}, cut-backs "
              f"{w7.get('cutbacks')}")
    results["machine"] = _machine(args)
    if args.peers:
        results["peers"] = _peers(args, write=False)
    Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


def _machine(args) -> dict:
    import os

    return {"python": platform.python_version(), "cpu": platform.processor(),
            "nproc": os.cpu_count(), "smoke": args.smoke, "loadavg": list(os.getloadavg())}


def _peers(args, write: bool = True):
    """``--peers``: benchmarks/peers/ in this process (each code in a child process)."""
    sys.path.insert(0, str(HERE))
    from peers import run_peers

    if args.peers_steps is not None and args.peers_steps < 1:
        raise SystemExit("--peers-steps must be at least 1")
    print(f"peers ({'smoke' if args.smoke else 'full'}, {args.peers_threads} thread(s) each):",
          flush=True)
    from peers import PROBLEMS

    problems = tuple(args.peers_problems.split(",")) if args.peers_problems else PROBLEMS
    unknown = sorted(set(problems) - set(PROBLEMS))
    if unknown:
        raise SystemExit(f"--peers-problems: unknown {', '.join(unknown)} "
                         f"(choose from {', '.join(PROBLEMS)})")
    res = run_peers(args.smoke, args.peers_steps, args.peers_threads, problems=problems,
                    keep=args.peers_keep)
    res["machine"] = _machine(args)
    if not write:
        return res
    out = Path(args.out) if args.out_given else HERE / "peers_results.json"
    out.write_text(json.dumps(res, indent=2))
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
