"""Prescribed motion in time: piecewise-linear velocity tables and their displacements."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["VelocityProfile", "piecewise_linear"]


def piecewise_linear(times: tuple[float, ...], values: tuple[float, ...], t: float) -> float:
    """The value at ``t`` of the table ``(times[k], values[k])``: linear in between, held at
    the last value after the last time, right-continuous where a time is given twice."""
    ts, vs = np.asarray(times), np.asarray(values)
    k = int(np.searchsorted(ts, t, side="right")) - 1
    if k >= len(ts) - 1:
        return float(vs[-1])
    t0, t1 = ts[k], ts[k + 1]
    return float(vs[k] + (vs[k + 1] - vs[k]) * (t - t0) / (t1 - t0))


@dataclass(frozen=True)
class VelocityProfile:
    """A velocity v(t) [m/s] linear between the points ``(times[k], values[k])``, held at
    its last value after the last time; the displacement is its integral from t = 0.

    Two equal consecutive times make a jump of the velocity at that time (its integral,
    the displacement, stays continuous).

    Attributes:
        times: Point times [s] ``shape=(k,)``, ``times[0] == 0``, non-decreasing, no time
            more than twice.
        values: Velocities [m/s] ``shape=(k,)``.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]

    def velocity(self, t: float) -> float:
        """v(t) [m/s] (right-continuous at a jump)."""
        return piecewise_linear(self.times, self.values, t)

    def displacement(self, t: float) -> float:
        """The integral of v from 0 to ``t`` [m] (``t >= 0`` [s]), exact for the
        piecewise-linear v."""
        ts, vs = np.asarray(self.times, dtype=float), np.asarray(self.values, dtype=float)
        dt = np.diff(ts)
        seg = 0.5 * dt * (vs[:-1] + vs[1:])  # each segment's integral (0 across a jump)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        k = int(np.searchsorted(ts, t, side="right")) - 1
        if k >= len(ts) - 1:
            return float(cum[-1] + (t - ts[-1]) * vs[-1])
        s = t - ts[k]
        slope = (vs[k + 1] - vs[k]) / dt[k]
        return float(cum[k] + s * vs[k] + 0.5 * slope * s * s)

    def max_speed(self) -> float:
        """The largest |v| [m/s] (a bound of the distance travelled per second)."""
        return float(np.abs(np.asarray(self.values)).max())
