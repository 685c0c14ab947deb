"""The thermal description of a problem: each body's thermal properties, its thermal
boundary conditions, the temperature a rigid body holds and each pair's conductance.
Values in time are ``model.load.LoadTable`` (evaluated by ``model.load.value_at``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.model.load import LoadTable

__all__ = ["Conductance", "ThermalBoundary", "ThermalProperties", "BOUNDARY_KINDS"]

BOUNDARY_KINDS = ("temperature", "flux", "convection")


@dataclass(frozen=True)
class ThermalProperties:
    """A deformable body's thermal material and initial temperature.

    Attributes:
        conductivity: k [W/(m K)]. density: rho [kg/m^3] (transient only).
        heat_capacity: c [J/(kg K)] (transient only). expansion: alpha [1/K].
        temperature0: Initial (and stress-free) temperature T0 [K].
    """

    conductivity: float
    density: float = 0.0
    heat_capacity: float = 0.0
    expansion: float = 0.0
    temperature0: float = 293.15


@dataclass(frozen=True)
class ThermalBoundary:
    """A thermal condition on boundary faces of one deformable body.

    Attributes:
        faces: Boundary facets ``(k, 3|6)`` int64 (body numbering).
        kind: ``"temperature"`` [K], ``"flux"`` [W/m^2] into the body, or
            ``"convection"`` (``value`` the film coefficient h [W/(m^2 K)], ``t_inf`` the
            fluid's temperature [K]).
        value: A number or a :class:`~tetcontact.model.load.LoadTable`.
        t_inf: The fluid temperature of a convection condition.
        key: Where it was given (messages).
    """

    faces: np.ndarray
    kind: str
    value: float | LoadTable
    t_inf: float | LoadTable | None = None
    key: str = ""

    def __post_init__(self) -> None:
        if self.kind not in BOUNDARY_KINDS:
            raise ValueError(f"thermal boundary kind must be one of {BOUNDARY_KINDS}")
        if (self.kind == "convection") != (self.t_inf is not None):
            raise ValueError("a convection condition (and only it) has a t_inf")


@dataclass(frozen=True)
class Conductance:
    """A pair's gap conductance h = h0 + h1 p [W/(m^2 K)] where it is in contact (p the
    contact pressure [Pa]).

    Attributes:
        h0: [W/(m^2 K)]. h1: [W/(m^2 K Pa)].
    """

    h0: float
    h1: float = 0.0

    def at(self, pressure: np.ndarray) -> np.ndarray:
        """h at contact pressures ``(s,)`` [Pa] (a pulling node counts as p = 0)."""
        return self.h0 + self.h1 * np.maximum(np.asarray(pressure, dtype=np.float64), 0.0)
