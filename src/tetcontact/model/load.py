"""Surface loads on a deformable body: a uniform pressure or traction on a set of its
boundary facets, each value a number or a table in time (the paper's surface-traction
term of eq. 6).

The model holds what the loads are (facets, values in time) and their consistent nodal
forces per unit value on the reference facets, which the stepping layer computes with
``fem.loads`` (the model does not import fem). A step loop asks :meth:`BodyLoad.forces`
for the dead nodal forces at a time; a finite-strain loop takes the pressures from
:meth:`BodyLoad.pressures` and integrates them on the deformed facets (follower loads).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.model.motion import piecewise_linear

__all__ = ["BodyLoad", "LoadTable", "SurfaceLoad", "PRESSURE", "TRACTION"]

PRESSURE = "pressure"
TRACTION = "traction"


@dataclass(frozen=True)
class LoadTable:
    """A value linear in time between the points ``(times[k], values[k])`` (not
    integrated), held at its last value after the last time.

    Attributes:
        times: Point times [s] ``shape=(k,)``, from 0, non-decreasing (a time given twice
            is a jump).
        values: Values at them ``shape=(k,)`` (pressure or traction [Pa]).
    """

    times: tuple[float, ...]
    values: tuple[float, ...]

    def at(self, t: float) -> float:
        """The value at ``t`` [s]."""
        return piecewise_linear(self.times, self.values, t)


def value_at(v: float | LoadTable, t: float) -> float:
    """A constant or a :class:`LoadTable` at ``t`` [s]."""
    return float(v) if not isinstance(v, LoadTable) else v.at(t)


@dataclass(frozen=True)
class SurfaceLoad:
    """One ``[[bodies.load]]`` entry on its facets.

    Attributes:
        key: The scenario key, for messages (``"bodies[1].load[0]"``).
        kind: :data:`PRESSURE` (along each facet's inward normal) or :data:`TRACTION`
            (a fixed vector per area of reference facet).
        faces: The loaded boundary facets ``(k, 3|6)`` int64, outward.
        values: The pressure (one value) or the traction's x, y, z (three; a component
            not given is 0) [Pa], each a number or a :class:`LoadTable`.
        unit: The consistent nodal forces on the reference facets of a unit value of each
            of ``values`` [N/Pa] ``shape=(len(values), 3n)``.
    """

    key: str
    kind: str
    faces: np.ndarray
    values: tuple
    unit: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in (PRESSURE, TRACTION):
            raise ValueError(f"load kind must be {PRESSURE!r} or {TRACTION!r}, got {self.kind!r}")
        if len(self.values) != (1 if self.kind == PRESSURE else 3) or \
                self.unit.shape[0] != len(self.values):
            raise ValueError(f"{self.key}: {len(self.values)} values and {self.unit.shape[0]} "
                             f"unit force vectors for a {self.kind}")

    def coefficients(self, t: float) -> np.ndarray:
        """The values at ``t`` [s] ``shape=(len(values),)`` [Pa]."""
        return np.array([value_at(v, t) for v in self.values])


@dataclass(frozen=True)
class BodyLoad:
    """Every surface load of one body (``Body.load``).

    Attributes:
        entries: The entries in file order.
    """

    entries: tuple[SurfaceLoad, ...]

    @property
    def n_dofs(self) -> int:
        """3 n of the body the unit forces are for."""
        return int(self.entries[0].unit.shape[1])

    def forces(self, t: float, kinds: tuple[str, ...] = (PRESSURE, TRACTION)) -> np.ndarray:
        """The consistent nodal forces at time ``t`` [s] on the reference facets [N]
        ``shape=(3n,)`` (the entries of ``kinds`` only; in entry order)."""
        f = np.zeros(self.n_dofs)
        for e in self.entries:
            if e.kind in kinds:
                f += e.coefficients(t) @ e.unit
        return f

    def pressures(self, t: float) -> list[tuple[np.ndarray, float]]:
        """``(faces, p [Pa])`` of every pressure entry at time ``t`` [s] (for a follower
        load integrated on the current facets)."""
        return [(e.faces, float(e.coefficients(t)[0])) for e in self.entries
                if e.kind == PRESSURE]

    def total(self, t: float) -> np.ndarray:
        """The resultant of the reference nodal forces at ``t`` [N] ``shape=(3,)``."""
        return self.forces(t).reshape(-1, 3).sum(axis=0)
