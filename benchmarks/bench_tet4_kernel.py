"""The tet4 element stiffness entries: the NumPy fast path (``fem/tet4.tet4_stiffness_
upper``) against the compiled kernel (``tet4_stiffness_upper_compiled``), on a large box.

CPU time of the process (``time.process_time``: every thread's user + sys) and wall time,
the minimum of ``--repeat`` calls after a warm-up call, at each thread count; on a shared
machine read the CPU column (the minimum is the least disturbed call). The two results
are checked to be the same bits.

    .venv/bin/python benchmarks/bench_tet4_kernel.py [--n 40] [--threads 1,2] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numba

from tetcontact.fem import Material
from tetcontact.fem.tet4 import tet4_stiffness_upper, tet4_stiffness_upper_compiled
from tetcontact.mesh.structured import box_tets


def measure(f, repeat: int) -> tuple[float, float]:
    """(min CPU, min wall) [s] of ``repeat`` calls of ``f`` after one warm-up call."""
    f()
    cpu, wall = [], []
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        f()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return min(cpu), min(wall)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40, help="cubes per side (6 n^3 tets)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    pts, cells = box_tets(args.n, jitter=0.2)
    pts = pts * 0.05
    mat = Material(5e7, 0.49)
    rows = []
    for t in (int(x) for x in args.threads.split(",")):
        numba.set_num_threads(min(t, numba.config.NUMBA_NUM_THREADS))
        same = (tet4_stiffness_upper(pts, cells, mat).tobytes()
                == tet4_stiffness_upper_compiled(pts, cells, mat).tobytes())
        for name, f in (("numpy", tet4_stiffness_upper),
                        ("compiled", tet4_stiffness_upper_compiled)):
            cpu, wall = measure(lambda f=f: f(pts, cells, mat), args.repeat)
            rows.append({"kernel": name, "threads": t, "tets": len(cells), "cpu": cpu,
                         "wall": wall, "same_bits": same, "load": os.getloadavg()})
            print(json.dumps(rows[-1]), flush=True)


if __name__ == "__main__":
    main()
