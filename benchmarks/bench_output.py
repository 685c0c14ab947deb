"""Output overhead per step: many small steps on a 24-tet source (issue 15, item 12).

A 1 cm box (24 tet4) moves 1 um per step towards a coarse rigid ball without touching
it, so each step's computing is tiny and the time per step is mostly what a step writes:
its VTU, its history row, the PVD, the saved state and the summary. The writer's methods
are wrapped with timers to split the output time by file: wall time (which includes
waiting for fsync, so it depends on what else the machine writes), CPU time, and the
bytes handed to ``write`` (``wchar`` of /proc/self/io; independent of the load).

    .venv/bin/python benchmarks/bench_output.py [--steps 3000] [--output-every 1] [--no-fsync]

``--no-fsync`` makes ``os.fsync`` a no-op for the run: what is left is the time spent
building and writing the files, without the device's latency (which on a shared machine
varies with what the others write). ``save_state_ms_first_tenth`` / ``..._last_tenth``
show whether a step's state write grows as the run goes on.

Prints one JSON line; a benchmark, not a test (nothing asserts a time).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict
from pathlib import Path

SCENARIO = """\
[run]
formulation = "paper"
dt = 1.0
steps = {steps}
output_every = {every}
solver = "superlu"

[target]
mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.05 }}

[source]
mesh = {{ shape = "box", lower = [0.06, -5e-3, -5e-3], upper = [0.07, 5e-3, 5e-3], size = 0.01 }}
material = {{ E = 5.0e7, nu = 0.3 }}

[[source.boundary]]
select = {{ group = "xmax" }}
velocity = {{ x = -1.0e-6, y = 0.0, z = 0.0 }}
"""

_WRAPPED = ("save_state", "append_history", "write_body_vtu", "list_in_pvd",
            "write_summary", "write_figure")


def run(steps: int, every: int, fsync: bool = True) -> dict:
    """Run the scenario once in-process; returns wall time and output time per step [s]."""
    import os

    from tetcontact.io.results import ResultWriter
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    spent: dict[str, float] = defaultdict(float)
    cpu: dict[str, float] = defaultdict(float)
    written: dict[str, int] = defaultdict(int)
    state_times: list[float] = []
    originals = {name: getattr(ResultWriter, name) for name in _WRAPPED}

    def timed(name, fn):
        def wrapper(*args, **kwargs):
            t0, c0, w0 = time.perf_counter(), time.thread_time(), _wchar()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t0
                if name == "save_state":
                    state_times.append(time.perf_counter() - t0)
                cpu[name] += time.thread_time() - c0
                written[name] += _wchar() - w0
        return wrapper

    for name, fn in originals.items():
        setattr(ResultWriter, name, timed(name, fn))
    real_fsync = os.fsync
    if not fsync:
        os.fsync = lambda fd: None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            case = Path(tmp) / "small_steps.toml"
            case.write_text(SCENARIO.format(steps=steps, every=every))
            scenario = load_scenario(case)
            # mesh cache warm-up, so that the timed run does not include Gmsh
            run_scenario(load_scenario(_short(case)), Path(tmp) / "warm", quiet=True)
            spent.clear()
            cpu.clear()
            written.clear()
            state_times.clear()
            t0 = time.perf_counter()
            outcome = run_scenario(scenario, Path(tmp) / "out", quiet=True)
            wall = time.perf_counter() - t0
            state_bytes = (Path(tmp) / "out" / ".state" / "state.npz").stat().st_size
    finally:
        os.fsync = real_fsync
        for name, fn in originals.items():
            setattr(ResultWriter, name, fn)
    timings = outcome.summary["timings"]
    output = sum(spent.values())
    tenth = max(len(state_times) // 10, 1)
    return {"steps": steps, "output_every": every, "fsync": fsync,
            "wall_seconds": round(wall, 3),
            "output_seconds": round(output, 3),
            "output_ms_per_step": round(1e3 * output / steps, 3),
            "compute_ms_per_step": round(1e3 * (wall - output) / steps, 3),
            "ms_per_step_by_method": {k: round(1e3 * v / steps, 3) for k, v in spent.items()},
            "cpu_ms_per_step": round(1e3 * sum(cpu.values()) / steps, 3),
            "cpu_ms_per_step_by_method": {k: round(1e3 * v / steps, 3) for k, v in cpu.items()},
            "bytes_per_step": round(sum(written.values()) / steps),
            "bytes_per_step_by_method": {k: round(v / steps) for k, v in written.items()},
            "save_state_ms_first_tenth": round(1e3 * sum(state_times[:tenth]) / tenth, 3),
            "save_state_ms_last_tenth": round(1e3 * sum(state_times[-tenth:]) / tenth, 3),
            "state_bytes_at_end": state_bytes, "timings": timings}


def _wchar() -> int:
    """Bytes this process has handed to write() so far (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/io") as f:
            return next(int(ln.split()[1]) for ln in f if ln.startswith("wchar:"))
    except (OSError, StopIteration):
        return 0


def _short(case: Path) -> Path:
    import re

    warm = case.with_name("warm.toml")
    warm.write_text(re.sub(r"steps = \d+", "steps = 1", case.read_text()))
    return warm


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--output-every", type=int, default=1)
    ap.add_argument("--no-fsync", action="store_true", help="os.fsync as a no-op")
    args = ap.parse_args()
    print(json.dumps(run(args.steps, args.output_every, fsync=not args.no_fsync)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
