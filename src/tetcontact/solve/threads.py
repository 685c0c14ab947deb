"""How many threads the compiled (Numba ``prange``) kernels use.

The count comes from, in this order: the caller (``run.threads`` in a scenario, ``--threads``
on the command line), the environment (``TETCONTACT_THREADS``, then ``NUMBA_NUM_THREADS``),
else the cores available to the process (``os.sched_getaffinity``; ``os.cpu_count`` where
that does not exist). Numba cannot run more threads than it was started with
(``numba.config.NUMBA_NUM_THREADS``, fixed at import: the cores of the machine, or
``NUMBA_NUM_THREADS``); a larger request is clamped to it and the summary says so.

Every parallel kernel of tetcontact gives the same bits for any thread count (row-parallel
products, reductions over fixed-size chunks summed in chunk order, docs/performance.md),
so the thread count is not part of what a resumed run must share with the original.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass

from tetcontact.errors import InputError

__all__ = ["ThreadChoice", "available_cores", "choose_threads", "using_threads",
           "max_threads"]

ENV_VARIABLES = ("TETCONTACT_THREADS", "NUMBA_NUM_THREADS")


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

    def as_dict(self) -> dict[str, int | str]:
        return {"threads": self.threads, "requested": self.requested, "source": self.source}


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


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
                   environ: dict[str, str] | None = None) -> ThreadChoice:
    """The thread count for a run: ``requested`` (from ``source``) if given, else the first
    of ``TETCONTACT_THREADS`` / ``NUMBA_NUM_THREADS`` set in ``environ`` (default
    ``os.environ``), else ``available_cores()``; clamped to ``max_threads()``.

    Raises:
        InputError: a non-positive or non-integer value (naming where it came from).
    """
    env = os.environ if environ is None else environ
    if requested is not None:
        n = _positive(requested, source)
    else:
        source = "cores"
        n = available_cores()
        for name in ENV_VARIABLES:
            if env.get(name, "").strip():
                n, source = _positive(env[name].strip(), f"the environment variable {name}"), name
                break
    return ThreadChoice(min(n, max_threads()), n, source)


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
