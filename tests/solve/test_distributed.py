"""The element partition of a distributed run (``solve/distributed.py``), on one process:
the node graph of the cells, the owner of every element, METIS's parts and their cut."""

import importlib.util

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.mesh.structured import box_tets
from tetcontact.solve.distributed import (
    element_owners,
    node_graph_of_cells,
    partition_nodes_of_cells,
)


def test_node_graph_links_the_nodes_of_each_element():
    cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    G = node_graph_of_cells(cells, 6)
    dense = G.toarray()
    assert (dense == dense.T).all() and not dense.diagonal().any()
    expected = np.zeros((6, 6), dtype=bool)
    for c in cells:
        expected[np.ix_(c, c)] = True
    np.fill_diagonal(expected, False)
    np.testing.assert_array_equal(dense.astype(bool), expected)  # node 5: no element


def test_element_goes_to_the_part_with_most_of_its_corners():
    parts = np.array([0, 0, 1, 1, 1, 2, 2, 0])
    cells = np.array([[0, 1, 2, 3],     # 0, 0, 1, 1: a tie -> the lower part, 0
                      [2, 3, 4, 0],     # 1, 1, 1, 0 -> 1
                      [5, 6, 7, 2],     # 2, 2, 0, 1 -> 2
                      [7, 5, 3, 0]])    # 0, 2, 1, 0 -> 0
    np.testing.assert_array_equal(element_owners(cells, parts), [0, 1, 2, 0])


def test_tet10_owner_counts_corner_nodes_only():
    parts = np.r_[np.zeros(4, int), np.ones(6, int)]  # mid-edge nodes all in part 1
    cells = np.arange(10)[None, :]
    assert element_owners(cells, parts)[0] == 0


@pytest.mark.skipif(importlib.util.find_spec("pymetis") is None,
                    reason="pymetis not installed (make mpi)")
def test_metis_parts_are_balanced_reproducible_and_their_cut_is_counted():
    p, c = box_tets(8, jitter=0.2, seed=3)
    parts, stats = partition_nodes_of_cells(c, len(p), 2)
    again, _ = partition_nodes_of_cells(c, len(p), 2)
    np.testing.assert_array_equal(parts, again)
    counts = np.bincount(parts, minlength=2)
    assert abs(counts[0] - counts[1]) <= 0.05 * len(p)
    G = sp.triu(node_graph_of_cells(c, len(p)), 1).tocoo()
    assert stats["edges"] == G.nnz
    assert stats["edge_cut"] == int(np.count_nonzero(parts[G.row] != parts[G.col]))
    # a cube split in two: the cut is a plane's worth of edges, far below half of them
    assert 0 < stats["edge_cut"] < 0.1 * stats["edges"]
    owners = element_owners(c, parts)
    assert set(np.unique(owners)) == {0, 1}


class _Comm:
    """The two calls ``share_bodies`` makes of a communicator, as rank ``rank`` of
    ``size``."""

    def __init__(self, rank: int, size: int) -> None:
        self.rank, self.size = rank, size

    def Get_rank(self) -> int:  # noqa: N802 - mpi4py's name
        return self.rank

    def Get_size(self) -> int:  # noqa: N802 - mpi4py's name
        return self.size


@pytest.mark.skipif(importlib.util.find_spec("pymetis") is None,
                    reason="pymetis not installed (make mpi)")
def test_two_bodies_each_split_and_their_elements_numbered_in_turn():
    """Every rank gets a share of each body (each split by itself), the element
    shares of the ranks cover each body's cells once, and an element is owned as in a
    body of its own (``element_owners`` on the body's slice of the parts)."""
    from tetcontact.solve.distributed import partition_nodes_of_bodies, share_bodies

    pa, ca = box_tets(5, jitter=0.2, seed=1)
    pb, cb = box_tets(4, jitter=0.2, seed=2)
    parts, stats = partition_nodes_of_bodies([ca, cb], [len(pa), len(pb)], 2)
    assert parts.shape == (len(pa) + len(pb),) and stats["bodies"] == 2
    for lo, hi in ((0, len(pa)), (len(pa), len(pa) + len(pb))):
        assert set(np.unique(parts[lo:hi])) == {0, 1}
    shares = [share_bodies([ca, cb], [len(pa), len(pb)], parts, _Comm(r, 2)) for r in (0, 1)]
    for lo, hi, cells, body_parts in ((0, len(ca), ca, parts[:len(pa)]),
                                      (len(ca), len(ca) + len(cb), cb, parts[len(pa):])):
        mine = [s.elements_between(lo, hi) for s in shares]
        np.testing.assert_array_equal(np.sort(np.concatenate(mine)), np.arange(len(cells)))
        owners = element_owners(cells, body_parts)
        for r in (0, 1):
            np.testing.assert_array_equal(mine[r], np.flatnonzero(owners == r))
    assert sum(shares[0].stats["elements_per_part"]) == len(ca) + len(cb)
