"""The validated scenario: small frozen records that the run reads (built by
``scenario.build`` from the schema's models; docs/scenario.md)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tetcontact.materials.registry import DEFAULT_MATERIAL
from tetcontact.model.load import LoadTable
from tetcontact.model.motion import VelocityProfile

__all__ = ["BodySpec", "BoundarySpec", "ContactSpec", "LoadSpec", "MeshSpec", "OutputSpec",
           "Refine", "RunSpec", "Scenario", "Selection", "SourceSpec", "TargetSpec",
           "ThermalConditionSpec", "ThermalSpec"]


@dataclass(frozen=True)
class Refine:
    """Local refinement: element size ``size`` [m] within ``radius`` [m] of ``point`` [m]."""

    point: tuple[float, float, float]
    radius: float
    size: float


@dataclass(frozen=True)
class MeshSpec:
    """Where a body's mesh comes from and how it is placed.

    Exactly one of ``shape`` (a generated Gmsh shape with ``params``) or ``file`` is set.
    Placement is applied in the order scale (about the origin), rotate (about the
    origin), translate.
    """

    shape: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    refine: Refine | None = None
    file: Path | None = None
    translate: tuple[float, float, float] | None = None
    rotate_axis: tuple[float, float, float] | None = None
    rotate_angle: float = 0.0  # degrees
    scale: float | None = None
    max_elements: int | None = None  # limit of a generated mesh's estimated count (run.*)


@dataclass(frozen=True)
class Selection:
    """A node set of the source: all given criteria must hold."""

    surface: bool = False
    group: str | None = None
    halfspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class BoundarySpec:
    """Prescribed motion of a node set: velocity components [m/s] by index (0, 1, 2),
    constant (``velocity``) or piecewise linear in time (``tables``: a
    ``model.motion.VelocityProfile`` per component; docs/scenario.md)."""

    select: Selection
    velocity: dict[int, float]
    key: str  # e.g. "source.boundary[0]", for error messages
    tables: dict[int, VelocityProfile] = field(default_factory=dict)


@dataclass(frozen=True)
class LoadSpec:
    """A surface load on the boundary faces whose nodes are all in ``select``: a pressure
    [Pa] along each face's inward normal, or a traction [Pa] (per area of reference
    face) by component index; each value a number or a ``model.load.LoadTable``
    (docs/scenario.md, ``[[bodies.load]]``)."""

    select: Selection
    key: str  # e.g. "bodies[1].load[0]", for error messages
    pressure: float | LoadTable | None = None
    traction: tuple[float | LoadTable, float | LoadTable, float | LoadTable] | None = None


@dataclass(frozen=True)
class ThermalConditionSpec:
    """A thermal condition on the boundary faces whose nodes are all in ``select``
    (``[[bodies.thermal]]``): ``kind`` ``"temperature"`` [K], ``"flux"`` [W/m^2] into the
    body or ``"convection"`` (``value`` the film coefficient h [W/(m^2 K)], ``t_inf`` the
    fluid temperature [K]); each value a number or a ``model.load.LoadTable``."""

    select: Selection
    key: str  # e.g. "bodies[1].thermal[0]", for error messages
    kind: str
    value: float | LoadTable
    t_inf: float | LoadTable | None = None


@dataclass(frozen=True)
class ThermalSpec:
    """A deformable body's thermal material, initial temperature and conditions (only
    when ``run.thermal`` is set).

    Attributes:
        conductivity: k [W/(m K)]. density: rho [kg/m^3] (0: not given).
        heat_capacity: c [J/(kg K)] (0: not given). expansion: alpha [1/K].
        temperature0: T0 [K], the initial and stress-free temperature.
        conditions: Its ``[[bodies.thermal]]`` entries in file order.
    """

    conductivity: float
    density: float = 0.0
    heat_capacity: float = 0.0
    expansion: float = 0.0
    temperature0: float = 293.15
    conditions: tuple[ThermalConditionSpec, ...] = ()


@dataclass(frozen=True)
class RunSpec:
    formulation: str
    dt: float
    steps: int
    snapshots: tuple[float, ...] = ()
    solver: str = "auto"
    max_contact_iterations: int = 20
    output_every: int = 1
    max_active_set_iterations: int = 50
    max_elements: int = 20_000_000  # refuse generated meshes estimated above this
    friction: float = 0.0  # Coulomb coefficient mu (run.friction / [[contact]] friction)
    max_newton_iterations: int = 30  # finite strain: Newton iterations per sub-step
    max_cutbacks: int = 6  # finite strain: halvings of dt per step before exit 3
    # [run.petsc]: (name, value) pairs for PETSc's options database (solver "petsc")
    petsc: tuple[tuple[str, str], ...] = ()
    threads: int | None = None  # kernels' threads (None: environment, else the cores)
    thermal: str | None = None  # "steady" | "transient"; None: no thermal field


@dataclass(frozen=True)
class OutputSpec:
    """``[output]``: what the figures show.

    Attributes:
        section: ``(point [m], unit normal)`` of the section figures' plane, or None for
            the automatic plane (docs/scenario.md, ``[output]``).
    """

    section: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class TargetSpec:
    mesh: MeshSpec


@dataclass(frozen=True)
class SourceSpec:
    mesh: MeshSpec
    E: float
    nu: float
    element: str
    boundary: tuple[BoundarySpec, ...]
    material_model: str = DEFAULT_MATERIAL  # source.material.model (materials registry)
    loads: tuple[LoadSpec, ...] = ()  # [[source.load]] / [[bodies.load]], in file order
    thermal: ThermalSpec | None = None  # with run.thermal only


@dataclass(frozen=True)
class BodySpec:
    """One body of the scenario, named (``[[bodies]]``; the old form's ``[source]`` is the
    deformable body "source", its ``[target]`` the rigid body "target").

    Attributes:
        name: Names the body's output files (``NAME_NNNN.vtu``, ``NAME.vtu``).
        kind: ``"deformable"`` or ``"rigid"`` (a surface with a prescribed motion).
        key: Where the body is in the file, for messages (``"bodies[1]"``, ``"source"``).
        mesh: Its mesh table.
        solid: A deformable body's material, element and boundary (the
            :class:`SourceSpec` the steppers read); None for a rigid body.
        temperature: A rigid body's temperature [K] (run.thermal; None: not given).
        motion: A rigid body's six prescribed components (``model.rigid.RigidMotion``'s
            ``motion``: velocity [m/s], angular velocity [rad/s]; float, velocity table or
            None each).
        load: Its six carried components (force [N], moment [N m]; float,
            ``model.rigid.LoadTable`` or None each).
        center: Its reference point [m] (None: the mesh's volume centroid).
    """

    name: str
    kind: str
    key: str
    mesh: MeshSpec
    solid: SourceSpec | None = None
    temperature: float | None = None
    motion: tuple = (None,) * 6
    load: tuple = (None,) * 6
    center: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class ContactSpec:
    """A contact pair ``(deformable body name, rigid body name)`` and its formulation
    options (``[[contact]]``; the old form has the one pair ("source", "target") with the
    ``[run]`` options)."""

    pair: tuple[str, str]
    formulation: str
    max_contact_iterations: int
    max_active_set_iterations: int
    key: str = "run"
    friction: float = 0.0  # Coulomb coefficient mu >= 0
    #: the mortar formulation's slave body as given (``slave = "NAME"``); None: the run
    #: takes the finer mesh (summary.json says which)
    slave: str | None = None
    #: the gap conductance ``(h0, h1)``: h = h0 + h1 p [W/(m^2 K)] (run.thermal only)
    conductance: tuple[float, float] | None = None
    #: the part of the frictional heat [-] that enters the deformable body (run.thermal,
    #: a node-to-surface pair with friction; the rest goes to the isothermal rigid body)
    heat_partition: float = 0.5
    #: the pair's two names in the order written in ``[[contact]].pair`` (``pair`` of a
    #: node-to-surface pair is (deformable, rigid)); the heat flow is from its first to its
    #: second; None: as ``pair``
    written: tuple[str, str] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``path`` is the file it came from (for messages and paths)."""

    path: Path
    run: RunSpec
    target: TargetSpec
    source: SourceSpec
    text: str = ""  # the file's text, for the resume check
    output: OutputSpec = field(default_factory=OutputSpec)
    data: dict | None = None  # the decoded document (a copy), for the resume check
    #: every body, named (the [source]/[target] form: "target" then "source"); the
    #: ``source`` and ``target`` fields above are the deformable and the rigid one
    bodies: tuple[BodySpec, ...] = ()
    contacts: tuple[ContactSpec, ...] = ()

    @property
    def base_dir(self) -> Path:
        return self.path.parent

    def body(self, kind: str) -> BodySpec:
        """The one body of ``kind`` ("deformable" or "rigid"; the run supports one each)."""
        return next(b for b in self.bodies if b.kind == kind)
