"""tetcontact: contact between 3D bodies with independent tetrahedral FEM meshes.

Array layouts, used everywhere in the package:

* points ``(n, 3)`` float64, metres;
* cells ``(m, 4)`` (tet4) or ``(m, 10)`` (tet10, Gmsh node order) int64;
* boundary faces ``(k, 3)`` or ``(k, 6)`` int64;
* DOF index ``3 * node + component`` (component 0, 1, 2 = x, y, z).
"""

import os

# Waiting threads of the compiled kernels' OpenMP pool (Numba's "omp" threading layer)
# spin for 10 000 iterations before they sleep (libgomp's default: 300 000), unless the
# user chose a wait policy or a spin count: with the cores shared by other jobs a long
# spin takes the time slice its partner needs to reach the barrier (the W1 CG solve at
# 2 threads, load 19: 67-72 s with the default spin, 4.9 s with 10 000, 1.1 s passive,
# 5.9-7.0 s at 1 thread), while on a quiet machine passive waiting cost W1 25 % and the
# short spin nothing (docs/performance.md, "Waiting threads"). Set before any kernel
# runs: libgomp reads it when it is loaded.
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ.setdefault("GOMP_SPINCOUNT", "10000")

from tetcontact.errors import InputError, RunFailure, TetcontactError  # noqa: E402
from tetcontact.io.read_results import Results, read_results  # noqa: E402

__version__ = "0.1.0"
__all__ = ["InputError", "Results", "RunFailure", "TetcontactError", "__version__",
           "read_results"]
