"""A run alone and beside N busy-loop jobs: wall time, CPU time and their ratios.

A run that waits well slows on a shared machine by about the share of the cores it loses,
and its CPU time (user + sys) stays what it was alone; a run whose threads spin at
barriers, or that starts more threads than there are free cores, burns CPU while it waits,
so its CPU time grows with the load. This script measures both: the workload (a scenario
run through ``tetcontact run`` in a subprocess; default the W8 smoke case: a tet10
hemisphere pressed and slid with Coulomb friction, mu = 0.3) once alone, then beside 1, 2
... busy loops (``python -c "while True: pass"``), one configuration after the other.
CPU time, context switches and the peak RSS come from ``os.wait4`` of the run's process
(its own and its waited-for children's, e.g. the figure process), never from the busy
loops. The load average is read before and after each run.

    .venv/bin/python benchmarks/under_load.py [--busy 0,1,2] [--threads auto,1,2]
        [--case W8|W1|PATH.toml] [--repeat 1] [--env KEY=VALUE ...] [--json out.json]

``--threads auto`` leaves the count to tetcontact (``TETCONTACT_THREADS`` unset);
``--env`` sets variables in the run's environment (e.g. ``OMP_WAIT_POLICY=ACTIVE``,
``GOMP_SPINCOUNT=300000`` to compare wait policies). Benchmark, not a test: it asserts
nothing. Wall times are only meaningful on an otherwise quiet machine (the busy loops
being the only other jobs); the CPU ratio is meaningful on any machine.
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
sys.path.insert(0, str(HERE))

from run import EXAMPLE, W8, _scenario_text  # noqa: E402  (benchmarks/run.py)


def case_text(case: str) -> str:
    """The scenario of ``case``: ``W8`` (smoke: 6 mm at the pole, 4 sliding steps,
    mu = 0.3), ``W1`` (the smoke two balls) or a path to a TOML file."""
    if case == "W8":
        return W8.format(mu=0.3, steps=5, fine=0.006, vx=2e-3 / 4)
    if case == "W1":
        return _scenario_text(True, example=EXAMPLE)
    return Path(case).read_text()


def busy_loops(n: int) -> list[subprocess.Popen]:
    """``n`` CPU-bound single-thread jobs (each keeps one core busy)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def run_once(case_file: Path, out: Path, env: dict[str, str]) -> dict:
    """One ``tetcontact run`` of ``case_file``: wall [s], CPU user + sys [s] of the run's
    process and its waited-for children, context switches, peak RSS, exit code."""
    cmd = [sys.executable, "-m", "tetcontact.cli", "run", str(case_file), "-o", str(out),
           "--overwrite", "--quiet"]
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    summary_file = out / "summary.json"
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    return {"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "user": ru.ru_utime,
            "sys": ru.ru_stime, "voluntary_switches": ru.ru_nvcsw,
            "involuntary_switches": ru.ru_nivcsw, "max_rss_mb": ru.ru_maxrss / 1024,
            "exit": proc.returncode, "status": summary.get("status"),
            "threads": summary.get("threads"), "load_before": load0,
            "load_after": os.getloadavg(),
            "final_force": summary.get("final_force")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--busy", default="0,1,2", help="busy-loop counts, e.g. 0,1,2")
    ap.add_argument("--threads", default="auto", help="thread counts, e.g. auto,1,2")
    ap.add_argument("--case", default="W8", help="W8, W1 or a scenario TOML file")
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration")
    ap.add_argument("--env", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    args = ap.parse_args()
    busy_counts = [int(b) for b in args.busy.split(",")]
    thread_counts = args.threads.split(",")

    base_env = dict(os.environ)
    src = str(HERE.parent / "src")
    base_env["PYTHONPATH"] = src + os.pathsep + base_env.get("PYTHONPATH", "")
    for item in args.env:
        key, _, value = item.partition("=")
        base_env[key] = value

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        case_file = Path(tmp) / "case.toml"
        text = case_text(args.case)
        case_file.write_text(text)
        # warm the mesh cache and Numba's kernel cache outside the measurement
        warm = Path(tmp) / "warm.toml"
        warm.write_text(re.sub(r"snapshots = \[[^\]]*\]\n", "",
                               re.sub(r"steps = \d+", "steps = 1", text)))
        run_once(warm, Path(tmp) / "warm", base_env)
        for threads in thread_counts:
            env = dict(base_env)
            env.pop("TETCONTACT_THREADS", None)
            if threads != "auto":
                env["TETCONTACT_THREADS"] = threads
            for n_busy in busy_counts:
                for rep in range(args.repeat):
                    jobs = busy_loops(n_busy)
                    try:
                        time.sleep(1.0 if n_busy else 0.0)  # let the loops take their cores
                        row = run_once(case_file, Path(tmp) / "out", env)
                    finally:
                        for job in jobs:
                            job.kill()
                            job.wait()
                    row.update(threads_requested=threads, busy=n_busy, repeat=rep)
                    rows.append(row)
                    print(json.dumps(row), flush=True)

    alone = {}
    for r in rows:
        if r["busy"] == 0:
            alone.setdefault(r["threads_requested"], []).append(r)
    print(f"\n{'threads':>8} {'busy':>4} {'wall s':>8} {'cpu s':>8} {'cpu/wall':>8} "
          f"{'wall/alone':>10} {'cpu/alone':>9} {'invol.sw':>9} {'load before/after':>18}")
    for r in rows:
        ref = alone.get(r["threads_requested"])
        w0 = min(x["wall"] for x in ref) if ref else float("nan")
        c0 = min(x["cpu"] for x in ref) if ref else float("nan")
        print(f"{r['threads_requested']:>8} {r['busy']:>4} {r['wall']:8.2f} {r['cpu']:8.2f} "
              f"{r['cpu'] / r['wall']:8.2f} {r['wall'] / w0:10.2f} {r['cpu'] / c0:9.2f} "
              f"{r['involuntary_switches']:9d} "
              f"{r['load_before'][0]:8.2f}/{r['load_after'][0]:.2f}")
    print("A run that waits well: cpu/alone near 1 at any load; wall/alone near "
          "(busy + threads) / cores when the busy loops take their share.")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
