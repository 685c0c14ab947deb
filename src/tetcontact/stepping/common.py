"""What every step loop shares: the source body, step results, timers, checks."""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.checks import tet_volumes
from tetcontact.mesh.tetmesh import TetMesh

__all__ = [
    "mean_edge_length",
    "SourceBody",
    "StepResult",
    "Timers",
    "contact_area",
    "check_inversion",
]


class Timers:
    """Accumulated wall time per phase [s] (mesh, pattern, assembly, detection, projection,
    solve, output).

    Phases may nest; the time of a nested phase counts for it alone and is left out of
    the enclosing one, so every second is counted once.
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._nested: list[float] = []  # time of the phases nested in each open phase

    @contextmanager
    def phase(self, name: str):
        t0 = time.perf_counter()
        self._nested.append(0.0)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - t0
            self.seconds[name] += elapsed - self._nested.pop()
            if self._nested:
                self._nested[-1] += elapsed

    def as_dict(self) -> dict[str, float]:
        return {k: round(v, 6) for k, v in sorted(self.seconds.items())}


@dataclass
class SourceBody:
    """The deformable source: its reference mesh and what the loops need of its boundary.

    Attributes:
        mesh: Reference (initial) mesh.
        surface_nodes: Boundary node indices (corner and mid-edge) ``shape=(s,)``.
        surface_tris: Corner triangles of the boundary ``shape=(k, 3)`` (for areas).
        h: Mean edge length of the source mesh [m] (the element size).
    """

    mesh: TetMesh
    surface_nodes: np.ndarray = field(init=False)
    surface_tris: np.ndarray = field(init=False)
    h: float = field(init=False)

    def __post_init__(self) -> None:
        b = compute_boundary(self.mesh)
        self.surface_nodes = b.nodes
        self.surface_tris = b.faces[:, :3]
        self.h = mean_edge_length(self.mesh.points, self.mesh.cells)


def mean_edge_length(points: np.ndarray, cells: np.ndarray) -> float:
    """Mean corner-edge length [m] of tetrahedra ``cells (m, 4|10)``: the element size."""
    c = cells[:, :4]
    e = np.linalg.norm(points[c[:, [1, 2, 0, 3, 3, 3]]] - points[c[:, [0, 1, 2, 0, 1, 2]]], axis=2)
    return float(e.mean())


@dataclass
class StepResult:
    """State after one completed step (layouts: nodes (n, ...), cells (m, ...))."""

    step: int
    time: float  # [s]
    points: np.ndarray  # current coordinates (n, 3) [m]
    displacement: np.ndarray  # total from the initial configuration (n, 3) [m]
    contact: np.ndarray  # (n,) bool
    contact_force: np.ndarray  # force from the target on each node (n, 3) [N]
    von_mises: np.ndarray  # (m,) [Pa]
    force: np.ndarray  # total contact force on the source (3,) [N]
    max_penetration: float  # [m]
    contact_area: float  # [m^2]
    solve_seconds: float
    substeps: int = 1
    iterations: int = 1
    extra_point_data: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def contact_nodes(self) -> int:
        return int(self.contact.sum())


def contact_area(points: np.ndarray, tris: np.ndarray, contact: np.ndarray) -> float:
    """Area [m^2] of the surface triangles ``tris (k, 3)`` whose corners are all in contact."""
    full = contact[tris].all(axis=1)
    if not full.any():
        return 0.0
    t = tris[full]
    a, b, c = points[t[:, 0]], points[t[:, 1]], points[t[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def check_inversion(points: np.ndarray, cells: np.ndarray, step: int) -> None:
    """Raise :class:`RunFailure` naming the first source tetrahedron with volume <= 0."""
    v = tet_volumes(points, cells[:, :4])
    bad = np.flatnonzero(v <= 0.0)
    if bad.size:
        e = int(bad[0])
        raise RunFailure(f"source element {e} inverted at step {step} (volume {v[e]:.3g} m^3, "
                         f"{bad.size} element(s) with volume <= 0); the step size or the "
                         "imposed motion is too large for this mesh")
