"""Figures drawn by a background process: ``BackgroundFigures`` and its worker.

The worker is ``python -m tetcontact.io.figure_worker``, started on first use (a plain
subprocess, not ``multiprocessing``: a spawned ``multiprocessing`` child re-imports the
caller's main script, which breaks scripts without an ``if __name__ == "__main__"``
guard). Jobs go over its stdin, results come back over its stdout, each one pickled
``(function name in io.figures, args)`` / ``("ok", value)`` or ``("error", text)``,
framed by an 8-byte length. The worker reads its jobs in a thread of its own, so the
caller's writes never wait for a drawing; it draws them in order, ignores SIGINT (the
run stops after its committed figures are drawn) and exits at the end of its input.
"""

from __future__ import annotations

import pickle
import struct
import subprocess
import sys
from typing import Any, BinaryIO

__all__ = ["BackgroundFigures", "FigureError"]

_LEN = struct.Struct("<Q")


class FigureError(RuntimeError):
    """A figure could not be drawn by the background process."""


def _send(stream: BinaryIO, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_LEN.pack(len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream: BinaryIO) -> Any:
    head = stream.read(_LEN.size)
    if len(head) < _LEN.size:
        raise EOFError
    (n,) = _LEN.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)  # noqa: S301 - our own worker's messages


class BackgroundFigures:
    """One worker process drawing ``io.figures`` functions in submission order.

    ``submit(name, *args)`` hands a job over and returns at once; ``results()`` waits for
    every job submitted so far and returns their values in order (``FigureError`` for a
    job that failed, in its place); ``close()`` ends the worker after its jobs.
    """

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._pending = 0

    def submit(self, name: str, *args: Any) -> None:
        if self._proc is None:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "tetcontact.io.figure_worker"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=_child_env())
        _send(self._proc.stdin, (name, args))
        self._pending += 1

    def results(self) -> list[Any]:
        out: list[Any] = []
        while self._pending:
            self._pending -= 1
            try:
                status, value = _receive(self._proc.stdout)
            except (EOFError, OSError, pickle.UnpicklingError):
                out.append(FigureError("the figure process ended before drawing"))
                out.extend(FigureError("the figure process ended before drawing")
                           for _ in range(self._pending))
                self._pending = 0
                break
            out.append(value if status == "ok" else FigureError(value))
        return out

    def close(self) -> None:
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        try:
            proc.stdin.close()
        except OSError:  # pragma: no cover - the worker died
            pass
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
            proc.wait()
        proc.stdout.close()
        self._pending = 0


def _child_env() -> dict[str, str]:
    """The caller's environment, with the caller's ``sys.path`` for the worker (a source
    checkout run with ``PYTHONPATH`` or a test's path), and one thread for its BLAS."""
    import os

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def _worker() -> int:  # pragma: no cover - runs in the worker process
    import os
    import queue
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    jobs_in = sys.stdin.buffer
    results_out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    sys.stdout = sys.stderr  # nothing printed may reach the result stream
    jobs: queue.Queue = queue.Queue()

    def read() -> None:
        while True:
            try:
                jobs.put(_receive(jobs_in))
            except (EOFError, OSError):
                jobs.put(None)
                return

    threading.Thread(target=read, daemon=True).start()
    from tetcontact.io import figures

    while (job := jobs.get()) is not None:
        name, args = job
        try:
            reply = ("ok", getattr(figures, name)(*args))
        except Exception as exc:  # noqa: BLE001 - reported to the caller
            reply = ("error", f"{type(exc).__name__}: {exc}")
        _send(results_out, reply)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_worker())
