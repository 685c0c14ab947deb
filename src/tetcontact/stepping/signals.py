"""SIGINT/SIGTERM during a run: the current step completes and is written, then the run
stops with every completed step kept (docs/reliability.md)."""

from __future__ import annotations

import signal
from typing import Any

__all__ = ["SignalGuard"]


class SignalGuard:
    """SIGINT/SIGTERM handling for a run.

    Outside :meth:`deferring` a signal stops at once (``KeyboardInterrupt``). Inside it
    (the step loop) the first signal only sets :attr:`hit`, checked between steps, so the
    current step completes and is written; a second signal stops at once, except within
    :meth:`commit` (writing a step's files), where it waits for the commit to finish.
    """

    def __init__(self) -> None:
        self.hit: int | None = None
        self._defer = False
        self._in_commit = False
        self._pending = False
        self._old: dict[int, Any] = {}

    def __enter__(self):
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handler)
            except ValueError:  # not the main thread
                pass
        return self

    def _handler(self, signum, frame):
        first = self.hit is None
        if first:
            self.hit = signum
        if self._in_commit:
            self._pending = not first or not self._defer
            return
        if not self._defer or not first:
            raise KeyboardInterrupt

    def deferring(self) -> _Phase:
        return _Phase(self, "_defer")

    def commit(self) -> _Phase:
        return _Phase(self, "_in_commit")

    def after_commit(self) -> None:
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt

    @property
    def name(self) -> str:
        return signal.Signals(self.hit).name if self.hit is not None else "signal"

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


class _Phase:
    def __init__(self, guard: SignalGuard, attr: str):
        self.guard, self.attr = guard, attr

    def __enter__(self):
        setattr(self.guard, self.attr, True)

    def __exit__(self, *exc):
        setattr(self.guard, self.attr, False)
        if self.attr == "_in_commit" and exc[0] is None:
            self.guard.after_commit()
        return False
