"""What every node-to-surface active set shares: the ping-pong guard's threshold and the
nodal rotation that turns an active node's normal DOF into a Dirichlet DOF.

Used by the frictionless and Coulomb active sets (stepping/frictionless.py,
stepping/coulomb.py) and the finite-strain Newton (stepping/finite_strain.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.contact.frames import tangent_basis
from tetcontact.solve.hints import frames_matrix

__all__ = ["MAX_FLIPS", "normal_rotation"]

# A node that changed state this many times within one step is frozen active (ping-pong).
# At 4 the guard fired in active-set iterations that converge on their own (the Hertz
# cases settle in 6-9 iterations without it) and changed the answer: pressing the tet10
# hemisphere to 1 mm in one step gave 560.8 N with 7 frozen nodes against 562.2 N
# through 0.25 and 0.5 mm; tet4 at nu = 0.49 kept a pulling node. At 8 it does not fire
# in the validation suite and both paths give 562.197 N.
MAX_FLIPS = 8


def normal_rotation(n_nodes: int, nodes: np.ndarray, normals: np.ndarray) -> sp.csr_matrix:
    """Block-diagonal R ``(3 n_nodes, 3 n_nodes)``: identity, and at ``nodes`` ``(k,)`` the
    columns (n, t1, t2) of their unit ``normals`` ``(k, 3)`` (``u = R u'``: the first
    local DOF of such a node is its normal displacement)."""
    blocks = np.tile(np.eye(3), (n_nodes, 1, 1))
    if nodes.size:
        t1, t2 = tangent_basis(normals)
        blocks[nodes] = np.stack([normals, t1, t2], axis=2)  # columns
    return frames_matrix(blocks)
