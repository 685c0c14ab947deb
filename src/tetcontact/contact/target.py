"""The rigid, fixed target body: a frozen :class:`~tetcontact.contact.surface.ContactSurface`.

The target never moves or deforms, so its geometry is computed once: corner tets,
boundary triangles with outward normals, node and edge normals, the surface layer of
elements, and KD-trees over tet and triangle centroids (built on first use).
"""

from __future__ import annotations

from tetcontact.contact.surface import ContactSurface
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["RigidTarget"]


class RigidTarget(ContactSurface):
    """The rigid, fixed target: a frozen :class:`ContactSurface` named ``"target"``.

    Every attribute of :class:`ContactSurface` is available and computed once;
    :meth:`~ContactSurface.update` raises
    :class:`~tetcontact.contact.surface.FrozenSurfaceError`.

    Attributes:
        mesh: The mesh it was built from (the rigid body's ``model.Body.mesh``).
    """

    def __init__(self, mesh: TetMesh) -> None:
        super().__init__(mesh, frozen=True, name="target")
        self.mesh = mesh
