"""tetcontact: contact between 3D bodies with independent tetrahedral FEM meshes.

Array layouts, used everywhere in the package:

* points ``(n, 3)`` float64, metres;
* cells ``(m, 4)`` (tet4) or ``(m, 10)`` (tet10, Gmsh node order) int64;
* boundary faces ``(k, 3)`` or ``(k, 6)`` int64;
* DOF index ``3 * node + component`` (component 0, 1, 2 = x, y, z).
"""

from tetcontact.errors import InputError, RunFailure, TetcontactError
from tetcontact.io.read_results import Results, read_results

__version__ = "0.1.0"
__all__ = ["InputError", "Results", "RunFailure", "TetcontactError", "__version__",
           "read_results"]
