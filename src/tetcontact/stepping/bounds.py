"""Numeric bounds of a run's geometry and motion, so that every product the run forms
stays a finite, normal float64 (docs/reliability.md, "Geometry that collapses or
overflows").

- A body is between ``MIN_BODY_SIZE`` and ``MAX_BODY_SIZE`` across (largest extent of its
  bounding box): volumes (size^3), gradients (1/size) and stiffnesses (E size) then stay
  far inside the float64 range.
- Its coordinates stay within ``MAX_REACH`` body sizes of the origin: float64 then still
  resolves an element of 1/100 of the body to about 1e-8 (eps * 1e6 * 100).
- The source's prescribed motion in the whole run, |v| dt steps per component, is at
  most ``MAX_REACH`` source sizes, for the same reason.

Young's modulus is bounded in ``scenario.schema`` (``E_RANGE``).
"""

from __future__ import annotations

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.scenario import Scenario

__all__ = ["MIN_BODY_SIZE", "MAX_BODY_SIZE", "MAX_REACH", "body_size", "check_placement",
           "check_motion_bounds"]

#: Smallest and largest body [m] (largest extent of the bounding box).
MIN_BODY_SIZE = 1e-6
MAX_BODY_SIZE = 1e6
#: Coordinates and the run's prescribed travel stay within this many body sizes.
MAX_REACH = 1e6


def body_size(points: np.ndarray) -> float:
    """Largest extent [m] of the bounding box of ``points`` ``shape=(n, 3)``."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.max(np.ptp(points, axis=0)))


def check_placement(mesh: TetMesh, what: str, where: str, reach: bool = True) -> None:
    """Refuse a placed mesh whose size or distance from the origin is out of bounds.

    Args:
        mesh: The mesh after the placement step ``what`` (e.g. ``"scaling by 1e+308"``).
        what: The step, for the message.
        where: ``"(<scenario file>, <key>)"`` naming the key of that step.
        reach: Also check the distance from the origin (the final placement only: a body
            far away in its file may be translated back).

    Raises:
        InputError: non-finite coordinates, a size outside [MIN_BODY_SIZE, MAX_BODY_SIZE]
            or (``reach``) a coordinate beyond MAX_REACH sizes from the origin.
    """
    x = mesh.points
    if not np.isfinite(x).all():
        raise InputError(f"{what} gives coordinates that are not finite numbers {where}")
    size = body_size(x)
    if not MIN_BODY_SIZE <= size <= MAX_BODY_SIZE:
        raise InputError(f"{what} makes the body {size:.3g} m across, outside the supported "
                         f"{MIN_BODY_SIZE:g} to {MAX_BODY_SIZE:g} m {where}")
    if not reach:
        return
    far = float(np.max(np.abs(x)))
    if far > MAX_REACH * size:
        raise InputError(
            f"{what} puts the body {far:.6g} m from the origin, more than {MAX_REACH:g} "
            f"times its size ({size:.6g} m): float64 coordinates would no longer resolve its "
            f"elements; place the bodies nearer the origin {where}")


def check_motion_bounds(points: np.ndarray, scenario: Scenario) -> None:
    """Refuse a prescribed velocity that moves the source more than MAX_REACH source sizes
    in the run (|v| dt steps, per component).

    Args:
        points: The placed source's coordinates [m] ``shape=(n, 3)``.
        scenario: The scenario (velocities, dt, steps).

    Raises:
        InputError: naming the velocity component's key.
    """
    size = body_size(points)
    run = scenario.run
    for spec in scenario.source.boundary:
        # a table: its largest speed bounds the distance travelled
        speeds = {**spec.velocity, **{c: t.max_speed() for c, t in spec.tables.items()}}
        for comp, v in speeds.items():
            travel = abs(v) * run.dt * run.steps  # a Python float: inf, never an exception
            if travel > MAX_REACH * size:
                far = f"{travel:.6g} m" if np.isfinite(travel) else "beyond 1.8e308 m"
                raise InputError(
                    f"the prescribed velocity {v:g} m/s moves the source {far} in the "
                    f"run (dt = {run.dt:g} s, {run.steps} steps), more than {MAX_REACH:g} "
                    f"times its size ({size:.3g} m) ({scenario.path.name}, "
                    f"{spec.key}.velocity.{'xyz'[comp]})")
