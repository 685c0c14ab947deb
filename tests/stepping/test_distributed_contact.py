"""Per-rank contact detection and projection (``stepping.common.collided_nodes``,
``project_nodes``), on one process: two ranks simulated by their contributions (each
rank's sum returns its own part), whose sum must equal the serial result bit for bit."""

import numpy as np

from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.structured import box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.stepping.common import collided_nodes, project_nodes


class _OneRank:
    """A share whose sum returns this rank's contribution alone (the other rank's is
    added by the test)."""

    def __init__(self, node_part, rank):
        self.node_part, self.rank, self.size = node_part, rank, 2

    def sum(self, a):
        return np.asarray(a, dtype=np.float64)


def _case():
    p, c = box_tets(3, lower=(-1.0, -1.0, -1.0), upper=(1.0, 1.0, 0.0))
    target = RigidTarget(TetMesh(points=p, cells=c))
    rng = np.random.default_rng(5)
    x = rng.uniform(-1.2, 1.2, size=(40, 3)) * [1.0, 1.0, 0.5]  # about half inside
    nodes = np.arange(100, 140)
    node_part = np.zeros(200, dtype=np.int64)
    node_part[nodes[rng.permutation(40)[:17]]] = 1
    return target, nodes, x, node_part


def test_projection_of_own_nodes_summed_is_the_serial_projection():
    target, nodes, x, part = _case()
    ref = project_nodes(None, target, nodes, x)
    a = project_nodes(_OneRank(part, 0), target, nodes, x)
    b = project_nodes(_OneRank(part, 1), target, nodes, x)
    for field in ("points", "normals", "signed_distance", "weights"):
        got = getattr(a, field) + getattr(b, field)
        np.testing.assert_array_equal(got, getattr(ref, field))
    np.testing.assert_array_equal(a.triangle + b.triangle, ref.triangle)
    # each rank computed only its own nodes: the others are zero
    assert np.all(a.signed_distance[part[nodes] == 1] == 0.0)


def test_detection_of_own_nodes_summed_is_the_serial_set():
    target, nodes, x, part = _case()
    ref = np.sort(collided_nodes(None, target, nodes, x))
    assert 5 < ref.size < 35
    hits = [collided_nodes(_OneRank(part, r), target, nodes, x) for r in (0, 1)]
    assert all(np.all(part[nodes[h]] == r) for r, h in enumerate(hits))
    np.testing.assert_array_equal(np.sort(np.concatenate(hits)), ref)
