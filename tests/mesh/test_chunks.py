"""The whole-mesh checks made by chunks of elements (mesh/chunks.py) give the bits of
the same computation made at once, whatever the chunk size."""

import numpy as np
import pytest

from tetcontact.elements import TET10
from tetcontact.mesh import boundary, checks, chunks
from tetcontact.mesh.order import to_order
from tetcontact.mesh.structured import box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.stepping.common import mean_edge_length


def test_element_chunks_cover_the_range_in_order():
    assert [(s.start, s.stop) for s in chunks.element_chunks(10, 4)] == [(0, 4), (4, 8),
                                                                         (8, 10)]
    assert list(chunks.element_chunks(0, 4)) == []


def _results(p, c):
    bad = np.concatenate([c, c[:5], c[10:15][:, [0, 2, 1, 3] + list(range(4, c.shape[1]))]])
    return {"volumes": checks.tet_volumes(p, c), "oriented": checks.orient_and_check(p, c),
            "edge": np.array([mean_edge_length(p, c)]),
            "boundary": boundary.extract_boundary(c),
            "boundary32": boundary.extract_boundary(c.astype(np.int32)),
            "overlaps": checks.find_overlapping_cells(bad),
            "no overlaps": checks.find_overlapping_cells(c)}


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("size", [1, 7, 100])
def test_chunked_checks_are_the_whole_computation(monkeypatch, order, size):
    p, c = box_tets(6, jitter=0.2, seed=2)
    c = checks.orient_and_check(p, c)
    if order == 2:
        m = to_order(TetMesh(p, c), 2)
        p, c = m.points, m.cells
        assert c.shape[1] == TET10.n_nodes
    whole = _results(p, c)  # one chunk: the computation made at once
    assert len(whole["overlaps"]) >= 5 and len(whole["no overlaps"]) == 0
    for module in (checks, boundary):
        monkeypatch.setattr(module, "element_chunks",
                            lambda m, s=size: chunks.element_chunks(m, s))
    import tetcontact.stepping.common as common
    monkeypatch.setattr(common, "element_chunks", lambda m, s=size: chunks.element_chunks(m, s))
    chunked = _results(p, c)
    for name, value in whole.items():
        assert value.dtype == chunked[name].dtype and np.array_equal(value, chunked[name]), name
