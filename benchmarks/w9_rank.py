"""One rank of W9 (``benchmarks/run.py``): ``tetcontact ARGS`` with this rank's memory
per phase.

A thread samples the resident set (``/proc/self/statm``) every 50 ms and keeps the
largest value seen while each run phase (``stepping.common.Timers.phase``: mesh,
pattern, assembly, solve, output, ...) is the innermost open one, and outside every
phase ("other": checks, setup between phases). The last line on stdout is
``RANK {json}``: exit code, seconds, peak RSS (``ru_maxrss``) and the peaks per phase
[MB]. Measurement only: the run itself is the command line's.
"""

import json
import os
import resource
import sys
import threading
import time
from contextlib import contextmanager

from tetcontact.stepping import common

_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20
stack = ["other"]
peaks: dict[str, float] = {}
_phase = common.Timers.phase


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE_MB


def _note() -> None:
    name, rss = stack[-1], _rss_mb()
    if rss > peaks.get(name, 0.0):
        peaks[name] = rss


@contextmanager
def phase(self, name):
    _note()
    stack.append(name)
    try:
        with _phase(self, name):
            yield
    finally:
        _note()
        stack.pop()


def _sample(stop: threading.Event) -> None:
    while not stop.wait(0.05):
        _note()


common.Timers.phase = phase
stop = threading.Event()
threading.Thread(target=_sample, args=(stop,), daemon=True).start()
from tetcontact.cli import main  # noqa: E402 - after the patch

t0 = time.perf_counter()
code = main(sys.argv[1:])
stop.set()
_note()
print("RANK " + json.dumps({"code": code, "seconds": time.perf_counter() - t0,
                            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                            "rss_mb_by_phase": {k: round(v, 1) for k, v in peaks.items()}}),
      flush=True)
sys.exit(code)
