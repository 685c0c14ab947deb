"""What every formulation's stepper is: the :class:`Stepper` protocol, its construction
record :class:`StepperContext` and its saved state :class:`StepperState`.

A stepper advances one body set through the steps of a run; the run loop
(``stepping/run.py``) knows it only through this protocol, and finds it by name in
``stepping/registry.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Problem

if TYPE_CHECKING:
    from tetcontact.contact.target import RigidTarget
    from tetcontact.materials.base import MaterialModel
    from tetcontact.model import BodyLoad, Driven, RigidMotion
    from tetcontact.stepping.certificate import CertificateTolerances
    from tetcontact.stepping.common import SourceBody, StepResult, Timers

__all__ = ["STATE_FORMAT", "StateFormatError", "Stepper", "StepperContext", "StepperState"]

#: Format of the saved state (``OUT/.state/state.npz``): the run metadata's ``version``
#: and :class:`StepperState`'s ``format``. 6: one run driver for every problem: a
#: two-body (mortar) run's metadata has the one-body run's records (``initial_sha256``,
#: ``series_len``, ``series_sha256``) instead of its whole series; 5: the run's history
#: rows carry the step certificate (``io.history.CERTIFICATE_COLUMNS``); 4: the stepper
#: state by field name (3 and before: counters packed into an array by position).
STATE_FORMAT = 6

_ARRAY, _COUNTER = "array.", "counter."


class StateFormatError(ValueError):
    """A saved state written in another format than :data:`STATE_FORMAT`.

    Attributes:
        found: The format the file says it has (``None`` when it records none).
    """

    def __init__(self, found: int | None) -> None:
        super().__init__(f"state format {found}, expected {STATE_FORMAT}")
        self.found = found


@dataclass(frozen=True)
class StepperContext:
    """What every stepper is built from: the problem and the pair(s) it takes (one record,
    the same for every formulation).

    The registry checks the selected pairs against what the formulation declares
    (``registry.Formulation.refusal_of``) before it builds the stepper. A node-to-surface
    stepper takes one pair, a deformable body (``ContactPair.source``) against a rigid one
    (``ContactPair.target``), and reads it through the properties below (``source``,
    ``material``, ``target``, ``driven``, ``load``, ``rigid``, ``rigid_name``); a mortar
    stepper reads :attr:`pairs` and :attr:`problem`.

    Attributes:
        problem: The bodies and contact pairs (``model.Problem``).
        pair: Index of the pair in ``problem.pairs`` the stepper takes, or the indices
            of several (:attr:`pair_indices`).
        dt: Step [s].
        translation: Common velocity ``(3,)`` [m/s] when every prescribed motion is the
            same rigid translation, else ``None`` (formulations may ignore it).
        solver: Linear-solver backend name (``"auto"``, ``"amg"``, ...).
        timers: Phase timers to add to (``None``: the stepper keeps its own).
        share: A distributed run's element share (``solve.distributed.ElementShare``, or
            of several bodies): a stepper that supports it assembles only this rank's
            elements and gives the share to its solver; ``None``: every element (serial).
        geometry: Contact geometry already built, by body name (the ``SourceBody`` of a
            deformable body, the ``RigidTarget`` of a rigid one), so that the run's checks
            and the stepper share one; what is missing is built on first use.
    """

    problem: Problem
    pair: int | tuple[int, ...]
    dt: float
    translation: np.ndarray | None = None
    solver: str = "auto"
    timers: Timers | None = None
    share: Any = None
    geometry: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def rigid_pair(cls, source: SourceBody, material: MaterialModel, target: RigidTarget,
                   driven: Driven, dt: float, translation: np.ndarray | None = None, *,
                   solver: str = "auto", timers: Timers | None = None, share: Any = None,
                   load: BodyLoad | None = None, rigid: Any = None,
                   rigid_name: str = "target", source_name: str = "source",
                   formulation: str = "") -> StepperContext:
        """The context of one deformable body against one rigid body, from their built
        geometry (a problem of two bodies and one pair; tests, validation cases).

        Args:
            source: The deformable body's geometry; ``material`` its material model,
                ``driven`` its prescribed DOFs, ``load`` its surface loads (None: none).
            target: The rigid body's geometry; ``rigid`` its motion
                (``model.RigidMotion``; None: held fixed), ``rigid_name`` its name.
            formulation: The pair's ``ContactPair.formulation`` (records only).
        """
        bodies = [Body(source_name, DEFORMABLE, source.mesh, source.mesh.element,
                       material=material, driven=driven, load=load),
                  Body(rigid_name, RIGID, target.mesh, target.mesh.element, motion=rigid)]
        problem = Problem.from_bodies(bodies, [ContactPair(source_name, rigid_name,
                                                           formulation)])
        return cls(problem, 0, dt, translation=translation, solver=solver, timers=timers,
                   share=share, geometry={source_name: source, rigid_name: target})

    @property
    def pair_indices(self) -> tuple[int, ...]:
        """The selected pairs' indices in ``problem.pairs``."""
        return (self.pair,) if isinstance(self.pair, int) else tuple(self.pair)

    @property
    def pairs(self) -> tuple[ContactPair, ...]:
        """The selected contact pairs, in order."""
        return tuple(self.problem.pairs[i] for i in self.pair_indices)

    @property
    def contact(self) -> ContactPair:
        """The (first) selected pair: a node-to-surface stepper's only one."""
        return self.problem.pairs[self.pair_indices[0]]

    @property
    def deformable(self) -> Body:
        """The body of :attr:`contact` whose nodes are tested (``ContactPair.source``)."""
        return self.problem.body(self.contact.source)

    @property
    def rigid_body(self) -> Body:
        """The body of :attr:`contact` they stay out of (``ContactPair.target``)."""
        return self.problem.body(self.contact.target)

    @cached_property
    def source(self) -> SourceBody:
        """The deformable body's geometry (``stepping.common.SourceBody``)."""
        from tetcontact.stepping.common import SourceBody

        name = self.contact.source
        built = self.geometry.get(name)
        return SourceBody(self.problem.body(name).mesh) if built is None else built

    @cached_property
    def target(self) -> RigidTarget:
        """The rigid body's geometry (``contact.target.RigidTarget``)."""
        from tetcontact.contact.target import RigidTarget

        name = self.contact.target
        built = self.geometry.get(name)
        return RigidTarget(self.problem.body(name).mesh) if built is None else built

    @property
    def material(self) -> MaterialModel:
        """The deformable body's material model."""
        return self.deformable.material

    @property
    def driven(self) -> Driven:
        """The deformable body's prescribed DOFs and their velocities [m/s]."""
        return self.deformable.driven

    @property
    def load(self) -> BodyLoad | None:
        """The deformable body's surface loads (``model.BodyLoad``); None: no load."""
        return self.deformable.load

    @property
    def rigid(self) -> RigidMotion | None:
        """The rigid body's six components when it moves or carries a load
        (``model.RigidMotion``); None: held fixed."""
        return self.rigid_body.motion

    @property
    def rigid_name(self) -> str:
        """The rigid body's name (messages, history columns)."""
        return self.contact.target

    def materials(self) -> tuple[MaterialModel, ...]:
        """The material of every deformable body of the selected pairs, in body order."""
        names = {n for c in self.pairs for n in (c.source, c.target)}
        return tuple(b.material for b in self.problem.bodies
                     if b.name in names and b.material is not None)


@dataclass
class StepperState:
    """A stepper's state at a step boundary, saved by field name (resume).

    Serialised as named entries of the state ``.npz`` (:meth:`to_arrays`): ``format``,
    ``formulation``, ``step``, ``time``, ``counter.NAME`` (one int64 scalar each) and
    ``array.NAME``. Adding a counter or an array adds an entry; no entry changes its
    meaning, and a file of another format is refused (:class:`StateFormatError`).

    Attributes:
        formulation: Registry name of the formulation that wrote it.
        step: Completed steps.
        time: Time of the last completed step [s].
        counters: Run totals by name (sub-steps, contact iterations, ...).
        arrays: The formulation's arrays by name (coordinates, contact set, ...).
        format: :data:`STATE_FORMAT` when written by this version.
    """

    formulation: str
    step: int
    time: float
    counters: dict[str, int] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    format: int = STATE_FORMAT

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The named entries of the ``.npz`` (no pickled objects)."""
        out = {"format": np.int64(self.format), "formulation": np.str_(self.formulation),
               "step": np.int64(self.step), "time": np.float64(self.time)}
        out.update({_COUNTER + k: np.int64(v) for k, v in self.counters.items()})
        out.update({_ARRAY + k: np.asarray(v) for k, v in self.arrays.items()})
        return out

    @classmethod
    def from_arrays(cls, entries: dict[str, np.ndarray]) -> StepperState:
        """Read the entries :meth:`to_arrays` wrote.

        Raises:
            StateFormatError: the entries are of another format (older files have none).
            KeyError, ValueError: an entry is missing or not a scalar.
        """
        fmt = int(entries["format"]) if "format" in entries else None
        if fmt != STATE_FORMAT:
            raise StateFormatError(fmt)
        return cls(
            formulation=str(entries["formulation"][()]),
            step=int(entries["step"][()]),
            time=float(entries["time"][()]),
            counters={k.removeprefix(_COUNTER): int(v[()]) for k, v in entries.items()
                      if k.startswith(_COUNTER)},
            arrays={k.removeprefix(_ARRAY): np.asarray(v) for k, v in entries.items()
                    if k.startswith(_ARRAY)},
            format=fmt)

    def require(self, formulation: str, counters: tuple[str, ...],
                arrays: tuple[str, ...]) -> None:
        """Check that this state is ``formulation``'s and holds the names it reads.

        Raises:
            ValueError: another formulation's state, or a name is missing (the message
                says which).
        """
        if self.formulation != formulation:
            raise ValueError(f"a state of formulation {self.formulation!r}, not "
                             f"{formulation!r}")
        missing = self.lacks(counters, arrays)
        if missing:
            raise ValueError(f"the state has no {', '.join(missing)}")

    def lacks(self, counters: tuple[str, ...], arrays: tuple[str, ...]) -> list[str]:
        """The names of ``counters`` and ``arrays`` this state has not ("counter NAME",
        "array NAME")."""
        return ([f"counter {k}" for k in counters if k not in self.counters]
                + [f"array {k}" for k in arrays if k not in self.arrays])


@runtime_checkable
class Stepper(Protocol):
    """A formulation's step loop, as the run sees it.

    Construction: ``Factory(context: StepperContext, options)`` with the formulation's own
    options dataclass (``stepping/registry.py``).

    Attributes:
        step: Completed steps.
        substeps_total: Sub-steps over the run (a step not split counts one).
        contact_iterations_total: Contact (or active-set) iterations over the run.
        pen_tol: Penetration tolerance [m] (1e-6 of the element size): a node deeper
            inside the target than this counts as penetrating.
        certificate_tolerances: What each step's certificate
            (``StepResult.certificate``, ``stepping/certificate.py``) is checked against.
    """

    step: int
    substeps_total: int
    contact_iterations_total: int
    pen_tol: float
    certificate_tolerances: CertificateTolerances

    def advance(self) -> StepResult:
        """Run the next step and report it."""
        ...

    def state(self) -> StepperState:
        """The state after the last completed step (what a resume needs, nothing else)."""
        ...

    def load_state(self, state: StepperState) -> None:
        """Continue from ``state`` (written by :meth:`state` of the same formulation).

        Raises:
            ValueError: another formulation's state, or one missing a name it reads.
        """
        ...

    def reset_solver_state(self) -> None:
        """Drop solver state carried between steps (AMG hierarchy, warm start), so that a
        step depends only on the saved state (bitwise resume)."""
        ...

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry, None for a step loop without friction."""
        ...
