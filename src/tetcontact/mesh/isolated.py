"""Run a Gmsh job in a child process, so that SIGINT/SIGTERM stop meshing at once.

Gmsh's meshing calls run for minutes in C without returning to Python, so a Python
signal handler in the same process runs only when the call returns (Ctrl-C waited 40 s
and more), and ``gmsh.initialize()`` resets SIGTERM to the default action at C level
(the process died with exit 143 and no message). The generators therefore mesh in a
forked child: the parent waits on a pipe, where a signal interrupts it at once; the
child is then killed. The child also exits when the parent dies (``kill -9``).
Where ``fork`` does not exist, or in a daemonic process (a ``multiprocessing.Pool``
worker, which may not start children), the job runs in this process.
"""

from __future__ import annotations

import contextlib
import faulthandler
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

from tetcontact.errors import RunFailure, TetcontactError

__all__ = ["run_isolated", "keep_signal_handlers", "ChildDied"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def keep_signal_handlers() -> Iterator[None]:
    """Re-install this process's Python SIGINT/SIGTERM handlers when the block ends.

    ``gmsh.initialize()`` replaces the C-level handlers; Python still believes its own
    are installed, so they are set again (main thread only: elsewhere Python cannot
    install handlers, and none of its own are affected).
    """
    main = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in _SIGNALS} if main else {}
    try:
        yield
    finally:
        for s, handler in saved.items():
            if handler is not None:
                signal.signal(s, handler)


class ChildDied(RunFailure):
    """The child process ended without an answer; ``signal`` names what ended it
    (``"SIGSEGV"``, ``"SIGKILL"``, or ``"exit code N"``)."""

    def __init__(self, message: str, signal_name: str):
        super().__init__(message)
        self.signal = signal_name

    def __reduce__(self):
        return (type(self), (str(self), self.signal))


def _watch_parent() -> None:
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)  # the parent is gone: nobody wants the mesh

    threading.Thread(target=watch, daemon=True).start()


def _child(conn, func: Callable[..., Any], args: tuple, kwargs: dict) -> None:
    for s in _SIGNALS:  # the parent decides; a signal just ends the child
        signal.signal(s, signal.SIG_DFL)
    faulthandler.disable()  # a Gmsh crash is reported by the parent in one line
    _watch_parent()
    try:
        result: tuple[str, Any] = ("ok", func(*args, **kwargs))
    except TetcontactError as exc:
        result = ("error", exc)
    except MemoryError:
        result = ("memory", None)
    except BaseException as exc:  # noqa: BLE001 - reported by the parent
        result = ("bug", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(result)
    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable error
        conn.send(("bug", f"{type(exc).__name__}: {exc}"))
    conn.close()


def run_isolated(func: Callable[..., Any], /, *args, **kwargs) -> Any:
    """``func(*args, **kwargs)`` in a forked child process; its (pickled) result.

    Raises:
        TetcontactError: the one ``func`` raised in the child (re-raised here).
        MemoryError: the child ran out of memory.
        RunFailure: the child died (a signal from outside, e.g. the kernel's OOM killer,
            or a crash in Gmsh), naming the signal.
        KeyboardInterrupt: a signal handler of this process raised it while waiting
            (the child is killed first).
        RuntimeError: an unexpected exception in the child (a bug), with its text.
    """
    if ("fork" not in multiprocessing.get_all_start_methods()
            or multiprocessing.current_process().daemon):  # daemons may not have children
        with keep_signal_handlers():
            return func(*args, **kwargs)
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, func, args, kwargs), daemon=True)
    proc.start()
    send.close()
    try:
        try:
            status, value = receive.recv()
        except EOFError:  # the child died without an answer
            proc.join()
            code = proc.exitcode or 0
            name = signal.Signals(-code).name if code < 0 else f"exit code {code}"
            hint = " (out of memory?)" if code == -signal.SIGKILL else ""
            raise ChildDied(f"the meshing process died: {name}{hint}", name) from None
    except BaseException:
        if proc.is_alive():
            proc.kill()
        proc.join()
        raise
    finally:
        receive.close()
    proc.join()
    if status == "ok":
        return value
    if status == "error":
        raise value
    if status == "memory":
        raise MemoryError("meshing ran out of memory")
    raise RuntimeError(f"in the meshing process: {value}")
