"""One rank of W9 (``benchmarks/run.py``) or of the memory model (``benchmarks/mem_model.py``):
``tetcontact ARGS`` with this rank's memory per phase.

A thread samples the resident set (``/proc/self/statm``) every 50 ms and keeps the
largest value seen while each run phase (``stepping.common.Timers.phase``: mesh,
pattern, assembly, solve, output, ...) is the innermost open one, and outside every
phase ("other": checks, setup between phases). The last line on stdout is
``RANK {json}``: exit code, seconds, peak RSS (``ru_maxrss``) and the peaks per phase
[MB], the RSS before tetcontact is imported and after (the processes' baseline). With
``W9_RANK_DIR`` set, the whole record (with the figures below) goes to
``W9_RANK_DIR/rankR.json``.

PETSc's side at each factor (``"petsc_factors"``): ``MatGetInfo`` of the operator (its
memory and nonzeros, this rank's and summed over the ranks), of every GAMG level's
operator and interpolation, and the RSS and glibc's heap (``mallinfo2``: in use, free
but kept) before and after the rank's rows are gathered (``PetscSolver._own_rows``),
before and after ``KSPSetUp``; the heap also at the first close of each phase; each
solve's CG iterations and the factor's set-up and solve times (``"solves"``).

At the first two factors (the solve's peak) ``"arrays"``: the NumPy arrays alive, named by
their holder (an object's attribute or a caller's local variable; ``_arrays``).

``W9_MEM_TRACE=1`` adds the per-array account (``"trace"`` in the line): Python's
allocation trace (``tracemalloc``, 8 frames) started before the run, its peak per phase
(the transients: ``reset_peak`` when a phase opens, the peak when it closes, the
allocations alive at its close), and two snapshots of the allocations alive, grouped by
the innermost tetcontact source line that made them: at PETSc's set-up of each factor
(after ``KSPSetUp``: the stiffness, the reduced system and the GAMG hierarchy all alive,
the solve's peak) and at the end of the run. tracemalloc slows the run (many times over
on the mortar path's many small allocations) and does not change what is allocated: read
its times as nothing. Measurement only: the run itself is the command line's.
"""

import json
import os
import resource
import sys
import threading
import time
from contextlib import contextmanager

_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20
TRACE = os.environ.get("W9_MEM_TRACE") == "1"


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE_MB


def _heap() -> dict:
    """glibc's heap now [MB] (``mallinfo2``): in use by live allocations (``used``), free
    but kept in the heap's arenas (``free``: resident unless trimmed), in mmapped chunks
    (``mmap``, returned to the system when freed); {} without glibc 2.33+."""
    import ctypes

    class _Info(ctypes.Structure):
        _fields_ = [(k, ctypes.c_size_t) for k in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    try:
        f = ctypes.CDLL("libc.so.6").mallinfo2
    except (OSError, AttributeError):
        return {}
    f.restype = _Info
    i = f()
    return {"used": round((i.uordblks + i.hblkhd) * _MB, 1),
            "free": round(i.fordblks * _MB, 1), "mmap": round(i.hblkhd * _MB, 1),
            "rss": round(_rss_mb(), 1)}


rss_start = _rss_mb()
if TRACE:
    import tracemalloc

    tracemalloc.start(8)

from tetcontact.stepping import common  # noqa: E402 - after the trace starts

stack = ["other"]
peaks: dict[str, float] = {}
traced: dict[str, dict] = {}
factors: list[dict] = []
heaps: dict[str, dict] = {}
acc = [0]  # traced peak of every open phase so far (bytes), "other" first
_phase = common.Timers.phase
_MB = 2.0**-20


def _note() -> None:
    name, rss = stack[-1], _rss_mb()
    if rss > peaks.get(name, 0.0):
        peaks[name] = rss


def _by_site(limit: int = 30) -> dict:
    """The allocations alive now [MB], by the innermost tetcontact line that made them."""
    snap = tracemalloc.take_snapshot()
    sites: dict[str, list] = {}
    total = 0
    for tr in snap.traces:
        total += tr.size
        where = None
        for fr in tr.traceback:  # most recent first
            if "tetcontact" in fr.filename and "benchmarks" not in fr.filename:
                where = f"{fr.filename.split('tetcontact/')[-1]}:{fr.lineno}"
                break
        if where is None:
            where = "(outside tetcontact) " + tr.traceback[0].filename.split("/")[-1]
        s = sites.setdefault(where, [0, 0])
        s[0] += tr.size
        s[1] += 1
    top = sorted(sites.items(), key=lambda kv: -kv[1][0])[:limit]
    return {"total_mb": round(total * _MB, 2),
            "sites_mb": {k: [round(v[0] * _MB, 2), v[1]] for k, v in top}}


@contextmanager
def phase(self, name):
    _note()
    stack.append(name)
    if TRACE:  # the enclosing phase keeps the peak seen so far, this one starts afresh
        acc[-1] = max(acc[-1], tracemalloc.get_traced_memory()[1])
        acc.append(0)
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
    try:
        with _phase(self, name):
            yield
    finally:
        _note()
        stack.pop()
        heaps.setdefault(name, _heap())  # the first close of each phase
        if TRACE:
            now, peak = tracemalloc.get_traced_memory()
            peak = max(peak, acc.pop())
            acc[-1] = max(acc[-1], peak)
            tracemalloc.reset_peak()
            rec = traced.setdefault(name, {"peak_mb": 0.0})
            if peak * _MB > rec["peak_mb"]:
                rec.update(peak_mb=round(peak * _MB, 2), alive_at_open_mb=round(before * _MB, 2),
                           alive_at_close_mb=round(now * _MB, 2))


def _module(kind) -> str:
    m = getattr(kind, "__module__", "")
    return m if type(m) is str else ""


def _arrays(limit: int = 40) -> dict:
    """The NumPy arrays alive now [MB], named by who holds them: an attribute of an object
    (``Class.attr``, also inside its lists, tuples, dicts and SciPy matrices), or a local
    variable of a frame of the main thread (``function:name``); each buffer counted once
    (a view by its base), the first holder found named. No trace needed: every object
    with a ``__dict__`` that the garbage collector tracks, and the frames' locals."""
    import gc

    import numpy as np

    seen: dict[int, tuple[str, int]] = {}

    def add(value, name: str, depth: int = 0) -> None:
        kind = type(value)
        if issubclass(kind, np.ndarray):
            base = value
            while isinstance(base.base, np.ndarray):
                base = base.base
            if base.nbytes >= 2**16 and id(base) not in seen:
                seen[id(base)] = (name, base.nbytes)
        elif depth >= 3:
            return
        elif kind in (list, tuple):
            for v in value[:64]:
                add(v, name, depth + 1)
        elif kind is dict:
            for k, v in list(value.items())[:64]:
                add(v, f"{name}[{k}]" if type(k) is str else name, depth + 1)
        elif _module(kind).startswith(("scipy", "tetcontact")):
            d = getattr(value, "__dict__", None)
            if type(d) is dict:
                for k, v in list(d.items()):
                    add(v, f"{name}.{k}" if _module(kind).startswith("scipy")
                        else f"{kind.__name__}.{k}", depth + 1)

    main_frame = sys._current_frames().get(threading.main_thread().ident)
    f = main_frame
    while f is not None:  # locals first: the solve's own K, A, ... by their names
        if "w9_rank" not in f.f_code.co_filename:
            names = f.f_locals  # a snapshot dict that the frame keeps: it would hold every
            for k, v in list(names.items()):  # array named in it (a deleted one too)
                add(v, f"{f.f_code.co_name}:{k}")  # until the frame ends, so it is emptied
            names.clear()
            del names
        f = f.f_back
    del f, main_frame
    for obj in gc.get_objects():
        kind = type(obj)
        if not _module(kind).startswith("tetcontact"):
            continue
        d = getattr(obj, "__dict__", None)
        if type(d) is dict:
            for k, v in list(d.items()):
                add(v, f"{kind.__name__}.{k}")
    total = sum(b for _, b in seen.values())
    by: dict[str, list] = {}
    for name, b in seen.values():
        r = by.setdefault(name, [0, 0])
        r[0] += b
        r[1] += 1
    top = sorted(by.items(), key=lambda kv: -kv[1][0])[:limit]
    return {"total_mb": round(total * _MB, 2),
            "by_holder_mb": {k: [round(v[0] * _MB, 2), v[1]] for k, v in top}}


def _mat_info(M, comm) -> dict:
    from petsc4py import PETSc

    info = M.getInfo(PETSc.Mat.InfoType.LOCAL)
    # (MatInfo's "memory" is 0 without PETSc's memory logging: the nonzeros say it, 12 B
    # each in AIJ: the value and its column index)
    mine = [float(info["nz_used"]), float(info["nz_allocated"]), float(M.getLocalSize()[0])]
    total = comm.tompi4py().allgather(mine)
    return {"nz_used_rank": int(mine[0]), "nz_allocated_rank": int(mine[1]),
            "rows_rank": int(mine[2]), "nz_used_all": int(sum(t[0] for t in total)),
            "aij_mb_rank": round((12 * max(mine[0], mine[1]) + 8 * mine[2]) * _MB, 2),
            "rows": int(M.getSize()[0])}


def _patch_petsc() -> None:
    from tetcontact.solve import petsc as P

    own_rows, setup, solve = P.PetscSolver._own_rows, P.PetscSolver._setup, P.PetscSolver.solve

    def traced_rows(self, handed, node_part):
        rec = {"rss_before_rows_mb": round(_rss_mb(), 1), "heap_before_rows": _heap()}
        rows = own_rows(self, handed, node_part)
        rec["rss_after_rows_mb"] = round(_rss_mb(), 1)
        rec["heap_after_rows"] = _heap()
        rec["rows_mb"] = round(sum(a.nbytes for a in rows) * _MB, 2)
        factors.append(rec)
        return rows

    def traced_setup(self, M, N, hints, t0):
        rec = factors[-1] if factors and "setup" not in factors[-1] else {}
        if not rec:
            factors.append(rec)
        rec["rss_before_setup_mb"] = round(_rss_mb(), 1)
        rec["heap_before_setup"] = _heap()
        setup(self, M, N, hints, t0)
        rec["setup"] = True
        rec["rss_after_setup_mb"] = round(_rss_mb(), 1)
        rec["heap_after_setup"] = _heap()
        rec["operator"] = _mat_info(M, self.comm)
        pc = self._ksp.getPC()
        levels = []
        if pc.getType() == "gamg":
            nl = pc.getMGLevels()
            for lev in range(nl):
                A = pc.getMGSmoother(lev).getOperators()[0]
                row = {"level": lev, "operator": _mat_info(A, self.comm)}
                if lev > 0:
                    row["interpolation"] = _mat_info(pc.getMGInterpolation(lev), self.comm)
                levels.append(row)
        rec["gamg_levels"] = levels
        if len(factors) <= 2:  # the first factors: the solve's peak
            try:  # a measurement: it must not stop the run
                rec["arrays"] = _arrays()
            except Exception as exc:  # noqa: BLE001
                rec["arrays"] = {"error": repr(exc)[:200]}
            if TRACE:
                rec["alive"] = _by_site()
        _note()

    def traced_solve(self, b, x0=None):
        x = solve(self, b, x0)
        rec = factors[-1] if factors else {}
        rec.setdefault("solves", []).append(
            {"iterations": int(self.iterations),
             "setup_s": round(self.last_timing.get("setup", 0.0), 3),
             "solve_s": round(self.last_timing.get("solve", 0.0), 3)})
        return x

    P.PetscSolver._own_rows = traced_rows
    P.PetscSolver._setup = traced_setup
    P.PetscSolver.solve = traced_solve


def _sample(stop: threading.Event) -> None:
    while not stop.wait(0.05):
        _note()


common.Timers.phase = phase
try:
    _patch_petsc()
except ImportError:  # no petsc4py: the RSS figures only
    pass
stop = threading.Event()
threading.Thread(target=_sample, args=(stop,), daemon=True).start()
from tetcontact.cli import main  # noqa: E402 - after the patch

rss_imported = _rss_mb()
t0 = time.perf_counter()
code = main(sys.argv[1:])
stop.set()
_note()
line = {"code": code, "seconds": time.perf_counter() - t0,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "rss_mb_by_phase": {k: round(v, 1) for k, v in peaks.items()},
        "rss_mb_start": round(rss_start, 1), "rss_mb_imported": round(rss_imported, 1),
        "heap_at_phase_close": heaps}
if factors:
    line["petsc_factors"] = factors
if TRACE:
    line["trace"] = {"phases": traced,
                     "traced_peak_mb": round(tracemalloc.get_traced_memory()[1] * _MB, 2),
                     "alive_at_end": _by_site()}
folder = os.environ.get("W9_RANK_DIR")
if folder:  # the whole record: a long line on stdout may interleave with another rank's
    rank = os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMI_RANK", "0"))
    with open(os.path.join(folder, f"rank{rank}.json"), "w") as f:
        json.dump(line, f)
print("RANK " + json.dumps({k: v for k, v in line.items() if k not in ("petsc_factors", "trace")}),
      flush=True)
sys.exit(code)
