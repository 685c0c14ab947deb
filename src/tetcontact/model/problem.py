"""A contact problem: N bodies, the contact pairs between them, one DOF numbering."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from tetcontact.model.body import DEFORMABLE, RIGID, Body
from tetcontact.model.dofmap import DofMap

__all__ = ["ContactPair", "Problem"]


@dataclass(frozen=True)
class ContactPair:
    """Contact of body ``source``'s surface nodes against body ``target``'s surface.

    Attributes:
        source: The body whose nodes are tested (deformable).
        target: The body they must stay out of.
        formulation: The registered formulation (``stepping/registry.py``).
        friction: The pair's Coulomb coefficient mu [-] (0: frictionless).
    """

    source: str
    target: str
    formulation: str
    friction: float = 0.0


@dataclass(frozen=True)
class Problem:
    """Bodies (each with its global DOF range set from :attr:`dofmap`) and contact pairs.

    Build it with :meth:`from_bodies`.
    """

    bodies: tuple[Body, ...]
    pairs: tuple[ContactPair, ...]
    dofmap: DofMap

    @classmethod
    def from_bodies(cls, bodies: Sequence[Body], pairs: Sequence[ContactPair]) -> Problem:
        """Number the bodies' DOFs in the given order and check the pairs.

        Raises:
            ValueError: repeated body names, or a pair naming an unknown body or a body
                twice.
        """
        names = [b.name for b in bodies]
        dofmap = DofMap.from_sizes(names, [b.n_dofs for b in bodies])
        for p in pairs:
            for n in (p.source, p.target):
                if n not in names:
                    raise ValueError(f"contact pair ({p.source}, {p.target}) names no body "
                                     f"{n!r} (bodies: {', '.join(names)})")
            if p.source == p.target:
                raise ValueError(f"contact pair of body {p.source!r} with itself")
        numbered = tuple(dataclasses.replace(b, dofs=dofmap.range_of(b.name)) for b in bodies)
        return cls(numbered, tuple(pairs), dofmap)

    def body(self, name: str) -> Body:
        """The body called ``name``."""
        return self.bodies[self.dofmap.index(name)]

    def of_kind(self, kind: str) -> tuple[Body, ...]:
        """The bodies of ``kind`` (:data:`DEFORMABLE` or :data:`RIGID`), in order."""
        if kind not in (DEFORMABLE, RIGID):
            raise ValueError(f"kind must be {DEFORMABLE!r} or {RIGID!r}, got {kind!r}")
        return tuple(b for b in self.bodies if b.kind == kind)
