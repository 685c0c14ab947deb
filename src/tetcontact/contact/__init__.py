"""contact stage of the tetcontact pipeline: contact surfaces (moving or frozen: the rigid
target), detection (paper eq. 11), projection onto the surface."""

from tetcontact.contact.detect import Collisions, find_collision_nodes, penetration_depth
from tetcontact.contact.geometry import (
    barycentric,
    closest_point_on_triangles,
    segments_reach_box,
    tet_volume_sum_test,
    volume_criterion_inside,
)
from tetcontact.contact.project import Projection, project_to_surface
from tetcontact.contact.rays import (
    inward_thickness,
    ray_triangle_distance,
    segments_across,
    segments_through,
    thickness_up_to,
)
from tetcontact.contact.surface import ContactSurface, FrozenSurfaceError
from tetcontact.contact.target import RigidTarget

__all__ = [
    "Collisions",
    "ContactSurface",
    "FrozenSurfaceError",
    "Projection",
    "RigidTarget",
    "barycentric",
    "closest_point_on_triangles",
    "find_collision_nodes",
    "inward_thickness",
    "penetration_depth",
    "project_to_surface",
    "ray_triangle_distance",
    "segments_across",
    "segments_through",
    "segments_reach_box",
    "tet_volume_sum_test",
    "thickness_up_to",
    "volume_criterion_inside",
]
