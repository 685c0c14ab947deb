"""The records of a run of one deformable body against a rigid target: history.csv's
row and summary.json, by field name, and the source VTU's arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from tetcontact.io.history import CERTIFICATE_COLUMNS, HISTORY_HEADER
from tetcontact.stepping.common import StepResult

__all__ = ["BodiesRow", "HistoryRow", "RunSummary", "step_vtu_arrays"]


class HistoryRow(NamedTuple):
    """One row of history.csv, by the names of its header (``io.history.HISTORY_HEADER``).

    Values keep the types the stepper gave (ints stay ints: ``format_row`` writes them
    without a decimal point).
    """

    step: int
    time: float  # [s]
    contact_nodes: int
    force_x: float  # [N]
    force_y: float
    force_z: float
    max_penetration: float  # [m]
    contact_area: float  # [m^2]
    # the step certificate (stepping/certificate.py)
    contact_penetration: float  # [m]
    tensile_ratio: float
    cone_violation: float
    stick_slip: float  # [m]
    residual_ratio: float
    solve_seconds: float

    @classmethod
    def of_step(cls, res: StepResult) -> HistoryRow:
        fx, fy, fz = map(float, res.force)
        cert = (res.certificate.values() if res.certificate is not None
                else (math.nan,) * len(CERTIFICATE_COLUMNS))
        return cls(res.step, res.time, res.contact_nodes, fx, fy, fz, res.max_penetration,
                   res.contact_area, *cert, res.solve_seconds)

    def certificate(self) -> tuple[float, ...]:
        """The certificate's values (``CERTIFICATE_COLUMNS`` order)."""
        return tuple(getattr(self, c) for c in CERTIFICATE_COLUMNS)

    @classmethod
    def from_record(cls, values: list[int | float]) -> HistoryRow:
        """A row read back from history.csv (its columns are ``HISTORY_HEADER``)."""
        return cls(**dict(zip(HISTORY_HEADER, values, strict=True)))


assert HistoryRow._fields == HISTORY_HEADER  # noqa: S101 - the CSV header is the row


class BodiesRow(tuple):
    """A row of a [[bodies]] run: the :class:`HistoryRow` columns, then each rigid body's
    twelve (``NAME_ux`` ... ``NAME_mz``, ``stepping.rigid_body.RigidPart.column_names``);
    the :class:`HistoryRow` fields are its attributes."""

    base: HistoryRow

    def __new__(cls, base: HistoryRow, rigid: tuple[float, ...]) -> BodiesRow:
        row = super().__new__(cls, (*base, *rigid))
        row.base = base
        return row

    def __getattr__(self, name: str) -> Any:
        if name == "base":  # not set yet (copy, pickle)
            raise AttributeError(name)
        return getattr(self.base, name)

    @classmethod
    def from_record(cls, values: list[int | float]) -> BodiesRow:
        """A row read back from history.csv."""
        n = len(HISTORY_HEADER)
        return cls(HistoryRow.from_record(values[:n]), tuple(values[n:]))


@dataclass
class RunSummary:
    """``summary.json``, written by field name (in this order).

    Attributes are those documented in docs/scenario.md (``summary.json``); ``figures`` is
    written only once the end of the run has drawn them.
    """

    scenario: str
    formulation: str
    element: str
    source: dict[str, Any]
    target: dict[str, Any]
    steps: int
    dt: float
    resumed_from_step: int | None
    threads: dict[str, Any] | None = None  # solve.threads.ThreadChoice.as_dict()
    status: str = "running"
    message: str = ""
    steps_completed: int = 0
    last_good_step: int = 0
    last_good_time: float = 0.0
    substeps: int = 0
    driven_penetration: dict[str, Any] | None = None
    contact_iterations: int = 0
    final_force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    final_contact_nodes: int = 0
    max_penetration: float = 0.0
    contact_steps: int = 0
    closest_distance: float | None = None
    closest_distance_step: int = 0
    max_strain: dict[str, Any] | None = None
    # the step certificate: per condition the worst value, its step, the tolerance and
    # whether it is checked (stepping/certificate.py: summary_entry)
    certificate: dict[str, Any] | None = None
    step_control: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    figures: dict[str, Any] | None = None
    friction: dict[str, Any] | None = None
    # a distributed run: ranks, nodes and elements per rank, the partition's edge cut
    distribution: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        # only when drawn / with friction / at finite strain
        for optional in ("figures", "friction", "step_control", "distribution"):
            if out[optional] is None:
                del out[optional]
        return out


def step_vtu_arrays(res: StepResult, fk) -> tuple[dict[str, np.ndarray],
                                                  dict[str, np.ndarray]]:
    """The point data and the cell data of a step's source VTU (``res`` the step,
    ``fk`` its ``SurfaceFields``)."""
    return ({"displacement": res.displacement,
             "contact": res.contact.astype(np.int8),
             "contact_force": res.contact_force,
             **res.extra_point_data,
             "contact_pressure": fk.contact_pressure, "gap": fk.gap},
            {"von_mises": res.von_mises, **res.extra_cell_data})
