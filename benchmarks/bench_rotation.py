"""R^T K R of a stiffness in nodal frames: SciPy's ``(R.T @ K @ R).tocsr()`` against
``solve.rotation.FrameRotation`` (the node-block kernel), on the source ball of W1
(tet4, 3.3 mm) and W8's hemisphere-sized tet10 ball, with frames at the surface nodes
of one side (as an active contact set).

CPU time of the process (every thread's user + sys) and wall time, the minimum of
``--repeat`` calls after a warm-up call (the kernel's layout is found at the warm-up, as
in a run where K's pattern is fixed); on a shared machine read the CPU column. The two
results are checked to be the same bits.

    .venv/bin/python benchmarks/bench_rotation.py [--repeat 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from bench_tet4_kernel import measure  # (min CPU, min wall) of repeated calls

from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_cached
from tetcontact.solve.rotation import FrameRotation
from tetcontact.stepping.active_set import normal_rotation


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for label, order, size in (("W1 source, tet4 3.3 mm", 1, 0.0033),
                               ("ball tet10 6 mm", 2, 0.006)):
        m = generate_cached("sphere", order=order, center=[0.0, 0.0, 0.0], radius=0.05,
                            size=size)
        K = StiffnessAssembler(m.cells, m.n_points).assemble(m.points, Material(5e7, 0.3))
        x = m.points
        r = np.linalg.norm(x, axis=1)
        nodes = np.flatnonzero((r > 0.0499) & (x[:, 0] < -0.02))  # one side's surface
        R = normal_rotation(m.n_points, nodes, x[nodes] / r[nodes, None])
        rotate = FrameRotation()
        ref = (R.T @ K @ R).tocsr()
        C = rotate(K, R)
        same = (np.array_equal(C.indptr, ref.indptr) and np.array_equal(C.indices, ref.indices)
                and np.array_equal(C.data.view(np.int64), ref.data.view(np.int64)))
        c_s, w_s = measure(lambda K=K, R=R: (R.T @ K @ R).tocsr(), args.repeat)
        c_k, w_k = measure(lambda K=K, R=R, rotate=rotate: rotate(K, R), args.repeat)
        print(f"{label}: {m.n_points} nodes, {K.nnz} entries, {nodes.size} framed nodes; "
              f"SciPy {1e3 * c_s:.1f} ms CPU / {1e3 * w_s:.1f} ms wall, kernel "
              f"{1e3 * c_k:.1f} / {1e3 * w_k:.1f} ms ({w_s / w_k:.1f}x wall); same bits: {same}")


if __name__ == "__main__":
    main()
