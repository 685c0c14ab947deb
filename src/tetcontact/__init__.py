"""tetcontact: contact between 3D bodies with independent tetrahedral FEM meshes.

Array layouts, used everywhere in the package:

* points ``(n, 3)`` float64, metres;
* cells ``(m, 4)`` (tet4) or ``(m, 10)`` (tet10, Gmsh node order) int64;
* boundary faces ``(k, 3)`` or ``(k, 6)`` int64;
* DOF index ``3 * node + component`` (component 0, 1, 2 = x, y, z).
"""

import os

# Waiting threads of the compiled kernels' OpenMP pool (Numba's "omp" threading layer)
# sleep instead of spinning, unless the user chose otherwise: with the cores shared by
# other jobs a spinning thread takes the time slice its partner needs to reach the
# barrier (the W1 CG solve at 2 threads, load 19 on 2 cores: 67-72 s spinning, 1.1 s
# passive, 5.9-7.0 s at 1 thread; docs/performance.md, "Threads, second round"). Set
# before any kernel runs: libgomp reads it when it is loaded.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from tetcontact.errors import InputError, RunFailure, TetcontactError  # noqa: E402
from tetcontact.io.read_results import Results, read_results  # noqa: E402

__version__ = "0.1.0"
__all__ = ["InputError", "Results", "RunFailure", "TetcontactError", "__version__",
           "read_results"]
