"""A stepper's saved state (resume), declared once: which arrays and counters it writes
and how each is read back.

Design: a stepper declares a :class:`Layout` (its :class:`Saved` arrays, its
:class:`Count` counters and its optional :class:`Part` s: the rigid body, the friction
state, a finite-strain body, ...); :func:`save` builds the :class:`StepperState` from it
and :func:`restore` checks a state against it (``StepperState.require``: the tag, the
required names) and copies every entry back with its dtype. The entries are those of
``StepperState.to_arrays`` (``array.NAME``, ``counter.NAME``), in declaration order (base
entries, then each part's), so a layout is the file format: add an entry, never change
one's meaning.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import numpy as np

from tetcontact.stepping.base import StepperState

__all__ = ["Count", "Layout", "Part", "Saved", "extend", "is_set", "restore", "save", "scalar",
           "take"]


def _put(owner: Any, path: str, value: Any) -> None:
    """``owner.a.b = value`` for ``path`` ``"a.b"``."""
    head, _, last = path.rpartition(".")
    setattr(attrgetter(head)(owner) if head else owner, last, value)


@dataclass(frozen=True)
class Saved:
    """One saved array.

    Attributes:
        name: Its entry name (``array.NAME`` in the file).
        attr: The owner's attribute it is (dotted path; default ``name``).
        dtype: The dtype it is read back as (None: as saved).
        get: ``get(owner) -> ndarray`` instead of the attribute (a derived array).
        put: ``put(owner, value)`` instead of setting the attribute (``value`` already
            of ``dtype``).
        required: Whether a state without it is refused (False: older states lack it,
            and it is then left as it is).
    """

    name: str
    attr: str = ""
    dtype: Any = np.float64
    get: Callable[[Any], np.ndarray] | None = None
    put: Callable[[Any, np.ndarray], None] | None = None
    required: bool = True

    def value(self, owner: Any) -> np.ndarray:
        return self.get(owner) if self.get else attrgetter(self.attr or self.name)(owner)

    def load(self, owner: Any, saved: np.ndarray) -> None:
        v = np.array(saved, dtype=self.dtype)
        if self.put:
            self.put(owner, v)
        else:
            _put(owner, self.attr or self.name, v)


@dataclass(frozen=True)
class Count:
    """One saved counter (an int64 scalar, ``counter.NAME``): the owner's int attribute
    ``attr`` (default ``name``); ``default``: the value for older states without it
    (None: required)."""

    name: str
    attr: str = ""
    default: int | None = None

    def load(self, owner: Any, counters: dict[str, int]) -> None:
        _put(owner, self.attr or self.name, int(counters.get(self.name, self.default)))


@dataclass(frozen=True)
class Part:
    """Entries saved only when ``when(stepper)`` holds (a rigid body, friction, ...), of
    the object at ``attr`` (dotted path from the stepper; "" the stepper itself).

    ``when`` is the stepper's set-up, the same at save and load, unless ``optional``:
    then a state without the part's first array loads as one saved without it (older
    states), and ``absent(stepper)`` is called. ``load(owner, arrays)``: the part's
    arrays (of their dtypes, by name) put back together, instead of one by one (arrays
    that make one value, as a pair of Anderson secants).
    """

    when: Callable[[Any], bool]
    layout: Layout
    attr: str = ""
    optional: bool = False
    absent: Callable[[Any], None] | None = None
    load: Callable[[Any, dict[str, np.ndarray]], None] | None = None

    def owner(self, stepper: Any) -> Any:
        return attrgetter(self.attr)(stepper) if self.attr else stepper


@dataclass(frozen=True)
class Layout:
    """What a stepper (or a part of it) saves: arrays, counters and optional parts."""

    arrays: tuple[Saved, ...] = ()
    counters: tuple[Count, ...] = ()
    parts: tuple[Part, ...] = ()

    def entries(self, stepper: Any, owner: Any, arrays: dict, counters: dict) -> None:
        """Add this layout's entries of ``owner`` (parts: of ``stepper``) to the dicts."""
        arrays.update({a.name: a.value(owner) for a in self.arrays})
        counters.update({c.name: getattr(owner, c.attr or c.name) for c in self.counters})
        for p in self.parts:
            if p.when(stepper):
                p.layout.entries(stepper, p.owner(stepper), arrays, counters)

    def names(self, stepper: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The required counter and array names of ``stepper``'s state."""
        counters = tuple(c.name for c in self.counters if c.default is None)
        arrays = tuple(a.name for a in self.arrays if a.required)
        for p in self.parts:
            if p.when(stepper) and not p.optional:
                c, a = p.layout.names(stepper)
                counters, arrays = counters + c, arrays + a
        return counters, arrays

    def load(self, stepper: Any, owner: Any, s: StepperState) -> None:
        """Put ``s``'s entries of this layout back into ``owner`` (parts: of ``stepper``;
        the names already checked)."""
        for a in self.arrays:
            if a.name in s.arrays:
                a.load(owner, s.arrays[a.name])
        for c in self.counters:
            c.load(owner, s.counters)
        for p in self.parts:
            if not p.when(stepper) and not p.optional:
                continue
            if p.optional and p.layout.arrays[0].name not in s.arrays:
                if p.absent:
                    p.absent(stepper)
                continue
            if p.load:
                p.load(p.owner(stepper), {a.name: np.array(s.arrays[a.name], dtype=a.dtype)
                                          for a in p.layout.arrays})
            else:
                p.layout.load(stepper, p.owner(stepper), s)


def scalar(name: str, attr: str = "") -> Saved:
    """A float attribute (default ``name``) saved as a one-element float64 array."""
    path = attr or name
    get = attrgetter(path)
    return Saved(name, get=lambda o: np.array([get(o)]),
                 put=lambda o, v: _put(o, path, float(v[0])))


def is_set(path: str) -> Callable[[Any], bool]:
    """A :class:`Part` ``when``: the stepper's attribute ``path`` is not None."""
    get = attrgetter(path)
    return lambda stepper: get(stepper) is not None


def save(stepper: Any, tag: str, layout: Layout) -> StepperState:
    """``stepper``'s state by ``layout``, at its ``step`` and ``time``, as formulation
    ``tag`` (the arrays are the stepper's own, not copies)."""
    arrays: dict[str, np.ndarray] = {}
    counters: dict[str, int] = {}
    layout.entries(stepper, stepper, arrays, counters)
    return StepperState(tag, stepper.step, stepper.time, counters, arrays)


def restore(stepper: Any, s: StepperState, tag: str, layout: Layout) -> None:
    """Load ``s`` into ``stepper`` by ``layout`` (with its ``step`` and ``time``).

    Raises:
        ValueError: ``s`` is another formulation's, or lacks a required name
            (``StepperState.require``).
    """
    s.require(tag, *layout.names(stepper))
    layout.load(stepper, stepper, s)
    stepper.step, stepper.time = int(s.step), float(s.time)


def extend(s: StepperState, owner: Any, layout: Layout) -> StepperState:
    """``s`` with ``layout``'s entries of ``owner`` added (a wrapper's own, after the
    wrapped stepper's)."""
    layout.entries(owner, owner, s.arrays, s.counters)
    return s


def take(s: StepperState, owner: Any, layout: Layout, hint: str = "") -> StepperState:
    """Load ``layout``'s entries of ``s`` into ``owner`` and return ``s`` without them
    (for the wrapped stepper); the reverse of :func:`extend`.

    Raises:
        ValueError: a required entry is missing (the message names it, then ``hint``).
    """
    missing = s.lacks(*layout.names(owner))
    if missing:
        raise ValueError(f"the state has no {', '.join(missing)}{hint}")
    layout.load(owner, owner, s)
    rest = {a.name for a in layout.arrays}, {c.name for c in layout.counters}
    return StepperState(s.formulation, s.step, s.time,
                        {k: v for k, v in s.counters.items() if k not in rest[1]},
                        {k: v for k, v in s.arrays.items() if k not in rest[0]}, s.format)
