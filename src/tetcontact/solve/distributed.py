"""The element partition of a distributed run: which elements each rank assembles.

Under ``mpirun -n P`` the source mesh's nodes are split into P parts once, at the start
(``partition_nodes_of_cells``): METIS (pymetis) on the node graph of the cells, on every
rank (the same graph gives the same parts every time: the ranks' parts are the same, and
a run and its resume are the same computation; rank 0's parts, sent with the start
message, are what a rank that differed builds with: ``parallel.ranks.Coordinator``).
Every element goes to the part that holds most of its corner nodes (the lowest such
part on a tie), so an element's rows are mostly its own rank's rows. The same node parts
give the rows each rank owns in the PETSc matrix (``solve.petsc.PetscSolver.factor_sum``):
rank r owns the unknowns of the nodes of part r.

Each rank then assembles K only over its own elements (``ElementShare.elements``): its
K is a part of the whole, ``K = sum_r K_r``, with rows on its own nodes and the halo
nodes its elements touch. Sums over the ranks (``ElementShare.sum``: the diagonal, the
right-hand side of the Dirichlet reduction, reactions ``K u``) are an ``MPI_Allreduce``:
for a fixed rank count and vector length Open MPI applies the same reduction order every
time (the MPI standard's advice to implementors; with two ranks a + b = b + a exactly),
so the result does not depend on timing. No rank holds the whole K.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import element_for_cells

__all__ = ["ElementShare", "share_elements", "share_bodies", "partition_nodes_of_bodies",
           "partition_nodes_of_cells", "node_graph_of_cells", "element_owners"]


@dataclass
class ElementShare:
    """This rank's share of a distributed run's elements.

    Attributes:
        elements: Indices of the cells this rank assembles ``(m_r,)`` int64.
        node_part: Part (rank) of every node ``(n,)`` int64.
        rank: This rank.
        size: Ranks in all.
        comm: The mpi4py communicator of the sums.
        checkpoint: Called before every collective (``parallel.ranks``; None: none).
        stats: The partition's figures (nodes and elements per part, edge cut, edges).
    """

    elements: np.ndarray
    node_part: np.ndarray
    rank: int
    size: int
    comm: Any
    checkpoint: Callable[[], None] | None = None
    stats: dict[str, Any] = field(default_factory=dict)

    def elements_between(self, lo: int, hi: int) -> np.ndarray:
        """This rank's elements among ``lo..hi-1``, from ``lo`` (one body's own cells
        when the elements number several bodies' cells in turn, ``share_bodies``)."""
        e = self.elements
        return e[(e >= lo) & (e < hi)] - lo

    def sum(self, a: np.ndarray) -> np.ndarray:
        """``a`` (any shape, float64) summed over the ranks, on every rank."""
        if self.checkpoint is not None:
            self.checkpoint()
        a = np.ascontiguousarray(a, dtype=np.float64)
        out = np.empty_like(a)
        from mpi4py import MPI

        self.comm.Allreduce(a, out, op=MPI.SUM)
        return out

    def max(self, x: float) -> float:
        """The largest of every rank's ``x``, on every rank (exact: no round-off)."""
        if self.checkpoint is not None:
            self.checkpoint()
        from mpi4py import MPI

        return float(self.comm.allreduce(float(x), op=MPI.MAX))

    def gather_cells(self, a: np.ndarray, lo: int = 0, hi: int | None = None
                     ) -> np.ndarray | None:
        """Rank 0: the whole mesh's per-cell array ``(m, ...)`` from every rank's rows of
        its own cells (``a``: ``(m_r, ...)`` in the order of ``elements``, or of
        ``elements_between(lo, hi)`` for one body of several); the others: None. What
        only rank 0 needs whole (a figure, the saved state) and only when it needs it."""
        if self.checkpoint is not None:
            self.checkpoint()
        own = self.elements if hi is None else self.elements_between(lo, hi)
        a = np.ascontiguousarray(a)
        if a.shape[0] != own.size:
            raise ValueError(f"{a.shape[0]} rows for this rank's {own.size} cells")
        got = self.comm.gather((own, a), root=0)
        if got is None:
            return None
        out = np.empty((sum(e.size for e, _ in got), *a.shape[1:]), dtype=a.dtype)
        for e, v in got:
            out[e] = v
        return out


def node_graph_of_cells(cells: np.ndarray, n_points: int) -> sp.csr_matrix:
    """Node adjacency ``(n, n)`` (no diagonal, sorted): nodes that share an element."""
    cells = np.asarray(cells, dtype=np.int64)
    nn = cells.shape[1]
    a, b = np.nonzero(~np.eye(nn, dtype=bool))
    rows = cells[:, a].ravel()
    cols = cells[:, b].ravel()
    G = sp.csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)),
                      shape=(n_points, n_points))
    G.sort_indices()
    G.data[:] = 1
    return G


def element_owners(cells: np.ndarray, node_part: np.ndarray,
                   corners: int | None = None) -> np.ndarray:
    """Part of every element ``(m,)``: the part holding most of its corner nodes, the
    lowest on a tie (vectorized over elements). ``corners``: how many of each row's
    first nodes are its corners (None: the cells' element's; 3 for the facets of a
    boundary, the heat equation's faces, ``stepping/thermal.py``)."""
    if corners is None:
        corners = element_for_cells(cells).n_corners
    p = np.sort(node_part[np.asarray(cells)[:, :corners]], axis=1)  # (m, c)
    counts = (p[:, :, None] == p[:, None, :]).sum(axis=2)  # (m, c): count of each entry
    best = counts.max(axis=1, keepdims=True)
    # the lowest part among those with the largest count: rows are sorted, first hit
    first = np.argmax(counts == best, axis=1)
    return p[np.arange(p.shape[0]), first]


def partition_nodes_of_cells(cells: np.ndarray, n_points: int, parts: int
                             ) -> tuple[np.ndarray, dict[str, Any]]:
    """Part of every node ``(n,)`` int32 in ``0..parts-1`` (METIS on the node graph of
    the cells; no communication: every rank calls this) and the cut
    ``{"edges", "edge_cut", "partitioner"}``.

    Raises:
        MissingDependencyError: pymetis is not installed (``make mpi`` installs it).
    """
    if parts == 1:
        return np.zeros(n_points, dtype=np.int32), {"edges": 0, "edge_cut": 0,
                                                   "partitioner": "none"}
    try:
        import pymetis
    except ImportError:
        from tetcontact.errors import MissingDependencyError

        raise MissingDependencyError(
            "a distributed run needs pymetis to partition the mesh (make mpi, or "
            "pip install 'tetcontact[mpi]')") from None
    G = node_graph_of_cells(cells, n_points)
    if hasattr(pymetis, "CSRAdjacency"):
        _, p = pymetis.part_graph(parts, pymetis.CSRAdjacency(G.indptr, G.indices))
    else:  # pymetis before 2025
        _, p = pymetis.part_graph(parts, xadj=G.indptr, adjncy=G.indices)
    p = np.asarray(p, dtype=np.int32)
    Gc = G.tocoo()
    stats = {"edges": int(Gc.nnz // 2),
             "edge_cut": int(np.count_nonzero(p[Gc.row] != p[Gc.col]) // 2),
             "partitioner": "metis"}
    return p, stats


def share_elements(cells: np.ndarray, node_part: np.ndarray, comm, checkpoint=None,
                   stats: dict[str, Any] | None = None) -> ElementShare:
    """This rank's ``ElementShare`` from the part of every node (the same on every
    rank; ``partition_nodes_of_cells``): no communication.

    Args:
        cells: Connectivity ``(m, 4)`` or ``(m, 10)``.
        node_part: Part of every node ``(n,)``.
        comm: mpi4py communicator of the sums.
        checkpoint: Called before the collectives of ``ElementShare.sum``.
        stats: The partition's cut (``partition_nodes_of_cells``), recorded.
    """
    parts = np.asarray(node_part, dtype=np.int64)
    owners = element_owners(cells, parts)
    return _share(owners, parts, comm, checkpoint, stats)


def _share(owners: np.ndarray, parts: np.ndarray, comm, checkpoint,
           stats: dict[str, Any] | None) -> ElementShare:
    """This rank's ``ElementShare`` of the elements ``owners`` assigns to it, with the
    partition's counts added to ``stats``."""
    size, rank = comm.Get_size(), comm.Get_rank()
    stats = dict(stats or {})
    stats.update(parts=size,
                 nodes_per_part=np.bincount(parts, minlength=size).tolist(),
                 elements_per_part=np.bincount(owners, minlength=size).tolist())
    return ElementShare(elements=np.flatnonzero(owners == rank), node_part=parts, rank=rank,
                        size=size, comm=comm, checkpoint=checkpoint, stats=stats)


def partition_nodes_of_bodies(cells: list[np.ndarray], n_points: list[int], parts: int
                              ) -> tuple[np.ndarray, dict[str, Any]]:
    """Part of every node of several bodies numbered in turn ``(sum n_points,)`` int32:
    each body's node graph split into ``parts`` parts by itself
    (``partition_nodes_of_cells``), so every rank holds a share of every body (the bodies
    may differ in element order); the cut summed over the bodies."""
    got = [partition_nodes_of_cells(c, n, parts) for c, n in zip(cells, n_points, strict=True)]
    stats = {"edges": sum(s["edges"] for _, s in got),
             "edge_cut": sum(s["edge_cut"] for _, s in got),
             "partitioner": got[0][1]["partitioner"] if got else "none",
             "bodies": len(got)}
    parts_all = (np.concatenate([p for p, _ in got]) if got
                 else np.zeros(0, dtype=np.int32))
    return parts_all, stats


def share_bodies(cells: list[np.ndarray], n_points: list[int], node_part: np.ndarray, comm,
                 checkpoint=None, stats: dict[str, Any] | None = None) -> ElementShare:
    """This rank's ``ElementShare`` of several bodies whose nodes (and cells) are
    numbered in turn, body after body (a ``model.DofMap``'s order): ``node_part`` over
    all their nodes (``partition_nodes_of_bodies``; ``n_points`` each body's node
    count); ``elements`` index the bodies' cells in turn
    (``ElementShare.elements_between`` gives one body's). Each element goes to the part
    holding most of its corners, as ``share_elements``. No communication.
    """
    parts = np.asarray(node_part, dtype=np.int64)
    starts = np.r_[0, np.cumsum(np.asarray(n_points, dtype=np.int64))]
    if starts[-1] != parts.size:
        raise ValueError(f"node_part has {parts.size} nodes, the bodies {starts[-1]}")
    owners = np.concatenate([np.zeros(0, np.int64)] + [
        element_owners(c, parts[lo:hi]) for c, lo, hi in
        zip(cells, starts[:-1], starts[1:], strict=True) if len(c)])
    return _share(owners, parts, comm, checkpoint, stats)
