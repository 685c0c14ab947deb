"""How many threads the compiled (Numba ``prange``) kernels use.

The count comes from, in this order: the caller (``run.threads`` in a scenario, ``--threads``
on the command line), the environment (``TETCONTACT_THREADS``, then ``NUMBA_NUM_THREADS``),
else the *free* cores: those available to the process (``os.sched_getaffinity``;
``os.cpu_count`` where that does not exist) less the ones other processes keep busy right
now (``busy_cores``), at least one. Numba cannot run more threads than it was started with
(``numba.config.NUMBA_NUM_THREADS``, fixed at import: the cores of the machine, or
``NUMBA_NUM_THREADS``); a larger request is clamped to it and the summary says so.

Why the free cores: every parallel region ends in a barrier, and a V-cycle has ~50 of
them. With a core taken by another job, one of the run's two threads is descheduled for a
time slice at a time while the other waits for it at the barrier: the W8 smoke case took
3.8x its wall time beside one busy loop at 2 threads, 1.0x at 1 (docs/performance.md,
"Under load"). A count chosen from the free cores is re-checked between steps
(``ThreadChoice.adapt``), so a run follows the load as other jobs start and end; the
results are the same bits for any count, so this changes no result.

Every parallel kernel of tetcontact gives the same bits for any thread count (row-parallel
products, reductions over fixed-size chunks summed in chunk order, docs/performance.md),
so the thread count is not part of what a resumed run must share with the original.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass

from tetcontact.errors import InputError

__all__ = ["LoadFollower", "ThreadChoice", "available_cores", "busy_cores", "choose_threads",
           "using_threads", "max_threads"]

ENV_VARIABLES = ("TETCONTACT_THREADS", "NUMBA_NUM_THREADS")

# busy_cores: reads of the run queue (median of them: one read catches a job between two
# bursts), ADAPT_INTERVAL: seconds between two re-checks of a run's thread count (a read
# costs ~0.1 ms; runs of many tiny steps must not pay it every step)
BUSY_SAMPLES = 5
BUSY_SAMPLE_GAP = 0.002
ADAPT_INTERVAL = 2.0


@dataclass(frozen=True)
class ThreadChoice:
    """The thread count in effect and where it came from.

    Attributes:
        threads: Threads the kernels run with (>= 1).
        requested: What was asked for (before clamping to ``max_threads()``).
        source: ``"run.threads"``, ``"--threads"``, ``"TETCONTACT_THREADS"``,
            ``"NUMBA_NUM_THREADS"`` or ``"cores"`` (the default).
    """

    threads: int
    requested: int
    source: str
    busy: int | None = None

    @property
    def adaptive(self) -> bool:
        """Whether the count follows the load (chosen from the free cores)."""
        return self.source == "cores"

    def as_dict(self) -> dict[str, int | str]:
        d: dict[str, int | str] = {"threads": self.threads, "requested": self.requested,
                                   "source": self.source}
        if self.busy is not None:  # the free-core default: cores taken at the start
            d["busy_cores"] = self.busy
        return d

    def adapt(self, busy: int | None = None) -> int:
        """The count to run the next step with: ``threads`` for an explicit choice, else
        ``requested`` (the available cores) less ``busy`` (default ``busy_cores()``), at
        least 1, clamped to ``max_threads()``."""
        if not self.adaptive:
            return self.threads
        taken = busy_cores() if busy is None else busy
        return max(1, min(self.requested - taken, max_threads()))


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _running_here() -> int:
    """This process's threads in state R (running or runnable), from /proc/self/task."""
    n = 0
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat", "rb") as f:
                stat = f.read()
        except OSError:  # the thread ended meanwhile
            continue
        # "pid (comm) S ...": the state follows the last ')' (comm may hold spaces, ')')
        if stat[stat.rindex(b")") + 2:stat.rindex(b")") + 3] == b"R":
            n += 1
    return n


def busy_cores(samples: int = BUSY_SAMPLES, gap: float = BUSY_SAMPLE_GAP) -> int:
    """Cores that other processes keep busy right now: the median over ``samples`` reads
    (``gap`` s apart) of the kernel's runnable tasks (``/proc/loadavg``, fourth field)
    less this process's own running threads; 0 where that cannot be read (not Linux) or
    where the process may use only part of the machine (affinity or ``os.cpu_count``
    smaller than the machine: the run queue is the machine's, not ours).

    The instantaneous count, not ``os.getloadavg()``: the load average lags a minute behind
    (a job that started a second ago is missing from it, one that ended is still in it) and
    holds this run's own threads."""
    try:
        if available_cores() != os.cpu_count():
            return 0
        counts = []
        for i in range(samples):
            if i:
                time.sleep(gap)
            with open("/proc/loadavg") as f:
                running = int(f.read().split()[3].split("/")[0])
            counts.append(max(0, running - _running_here()))
    except (OSError, ValueError, IndexError):
        return 0
    return sorted(counts)[len(counts) // 2]


def max_threads() -> int:
    """The most threads Numba can run in this process (1 without Numba)."""
    try:
        import numba
    except ImportError:  # pragma: no cover
        return 1
    return int(numba.config.NUMBA_NUM_THREADS)


def _positive(value: str | int, what: str) -> int:
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a positive integer, got {value!r}") from None
    if n < 1:
        raise InputError(f"{what} must be a positive integer, got {value!r}")
    return n


def choose_threads(requested: int | None = None, source: str = "run.threads",
                   environ: dict[str, str] | None = None,
                   busy: int | None = None) -> ThreadChoice:
    """The thread count for a run: ``requested`` (from ``source``) if given, else the first
    of ``TETCONTACT_THREADS`` / ``NUMBA_NUM_THREADS`` set in ``environ`` (default
    ``os.environ``), else ``available_cores()`` less ``busy`` (default ``busy_cores()``),
    at least 1 (source ``"cores"``: ``ThreadChoice.adapt`` re-checks it between steps);
    clamped to ``max_threads()``.

    Raises:
        InputError: a non-positive or non-integer value (naming where it came from).
    """
    env = os.environ if environ is None else environ
    if requested is not None:
        n = _positive(requested, source)
        return ThreadChoice(min(n, max_threads()), n, source)
    for name in ENV_VARIABLES:
        if env.get(name, "").strip():
            n = _positive(env[name].strip(), f"the environment variable {name}")
            return ThreadChoice(min(n, max_threads()), n, name)
    cores = available_cores()
    taken = busy_cores() if busy is None else int(busy)
    return ThreadChoice(max(1, min(cores - taken, max_threads())), cores, "cores", taken)


class LoadFollower:
    """Re-checks a run's thread count between steps (``ThreadChoice.adapt``), at most once
    per ``interval`` seconds (default ``ADAPT_INTERVAL``); a no-op for an explicit choice.
    Call inside ``using_threads`` (which restores the caller's count at the end).

    Attributes:
        counts: The distinct counts the run has used, in the order first used.
    """

    def __init__(self, choice: ThreadChoice, interval: float | None = None) -> None:
        self.choice = choice
        self.interval = ADAPT_INTERVAL if interval is None else interval
        self.counts = [choice.threads]
        self._last = time.monotonic()

    def before_step(self) -> None:
        if not self.choice.adaptive or time.monotonic() - self._last < self.interval:
            return
        self._last = time.monotonic()
        n = self.choice.adapt()
        try:
            import numba
        except ImportError:  # pragma: no cover
            return
        if n != numba.get_num_threads():
            numba.set_num_threads(n)
        if n not in self.counts:
            self.counts.append(n)


@contextlib.contextmanager
def using_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` Numba threads (``numba.set_num_threads``), restoring the
    previous count after it."""
    try:
        import numba
    except ImportError:  # pragma: no cover
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), max_threads())))
    try:
        yield
    finally:
        numba.set_num_threads(before)
