"""mesh stage of the tetcontact pipeline: TetMesh, boundary, checks, transforms, generators.

The generators (``tetcontact.mesh.generate``) import Gmsh lazily, so importing this
package never needs Gmsh.
"""

from tetcontact.mesh.boundary import (
    Boundary,
    boundary_nodes,
    compute_boundary,
    extract_boundary,
    face_normals,
    orient_like_boundary,
)
from tetcontact.mesh.checks import orient_and_check, tet_quality, tet_volumes
from tetcontact.mesh.generate import (
    Refinement,
    generate_box,
    generate_cached,
    generate_cylinder,
    generate_hemisphere,
    generate_sphere,
    gmsh_api,
    write_msh,
)
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.mesh.transform import rotate, rotation_matrix, scale, translate

__all__ = [
    "TetMesh",
    "Boundary",
    "boundary_nodes",
    "compute_boundary",
    "extract_boundary",
    "face_normals",
    "orient_like_boundary",
    "orient_and_check",
    "tet_quality",
    "tet_volumes",
    "Refinement",
    "generate_box",
    "generate_cached",
    "generate_cylinder",
    "generate_hemisphere",
    "generate_sphere",
    "gmsh_api",
    "write_msh",
    "rotate",
    "rotation_matrix",
    "scale",
    "translate",
]
