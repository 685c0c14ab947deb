"""Global stiffness assembly with a pattern and slot map built once per mesh.

K u = B (paper eq. 10) is re-assembled on moved coordinates at every step; the
connectivity does not change, so the CSR pattern and the slot map (where each
element-matrix entry goes: ``fem/slots.py``) are made once, and ``assemble`` only
evaluates the element matrices and sums them into the data array (``np.bincount``'s
bits).

Generic over the element (``tetcontact.elements``): the element's stiffness kernel
(``fem/stiffness.py``) gives the entries, in the layout the element declares
(``Element.scatter_layout``), which is the layout of the slot map.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import Element, element_for_cells
from tetcontact.errors import InputError
from tetcontact.fem.internal import element_tangents
from tetcontact.fem.kernels import HAVE_NUMBA
from tetcontact.fem.kinematics import element_dofs
from tetcontact.fem.material import Material
from tetcontact.fem.slots import SlotMap, mirror_lower
from tetcontact.fem.stiffness import element_stiffness, stiffness_upper, upper_entries
from tetcontact.materials.base import MaterialModel

__all__ = ["StiffnessAssembler", "assemble_stiffness", "element_dofs", "node_graph", "NodeGraph"]


class NodeGraph(NamedTuple):
    """CSR node graph of a connectivity: node pairs that share an element.

    Attributes:
        ptr: Row pointer ``shape=(n + 1,)`` int64.
        col: Column (neighbour node) of every graph entry ``shape=(nq,)`` int64, sorted
            within each row; diagonal entries included for every used node.
        row: Row node of every entry ``shape=(nq,)`` int64.
        transpose: Position of the entry (col, row) of every entry ``shape=(nq,)`` int64.
        pair_position: Graph position of the pair (min, max) of the element node pairs
            ``np.triu_indices(nn)`` ``shape=(n_pairs, m)`` int64.
        pair_swapped: Where the pair's first local node has the larger global index
            ``shape=(n_pairs, m)`` bool.
    """

    ptr: np.ndarray
    col: np.ndarray
    row: np.ndarray
    transpose: np.ndarray
    pair_position: np.ndarray
    pair_swapped: np.ndarray


def node_graph(cells: np.ndarray, n_points: int) -> NodeGraph:
    """Node graph of ``cells`` ``shape=(m, nn)`` over ``n_points`` nodes.

    One sort of the elements' upper node pairs (nn (nn + 1) / 2 per element, keyed
    ``min * n + max``) gives the distinct pairs in row-major order and each element pair's
    rank among them; the full (symmetric) CSR positions follow arithmetically: row a holds
    its lower neighbours (the transposed strict pairs (b, a), b < a, sorted by b) before
    its upper ones. No binary search is needed.
    """
    cells = np.asarray(cells, dtype=np.int64)
    n = int(n_points)
    m, nn = cells.shape
    pa, pb = np.triu_indices(nn)
    A = cells[:, pa].T  # (n_pairs, m)
    B = cells[:, pb].T
    swapped = A > B
    keys = (np.minimum(A, B) * n + np.maximum(A, B)).ravel()
    del A, B
    order = np.argsort(keys)
    sk = keys[order]
    del keys
    first = np.ones(sk.size, dtype=bool)
    first[1:] = sk[1:] != sk[:-1]
    rank = np.empty(sk.size, dtype=np.int64)
    rank[order] = np.cumsum(first) - 1
    del order
    ua, ub = np.divmod(sk[first], n)  # distinct upper pairs, row-major
    del sk, first
    strict = ua != ub
    udeg = np.bincount(ua, minlength=n)
    ldeg = np.bincount(ub[strict], minlength=n)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(udeg + ldeg, out=ptr[1:])
    uptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(udeg, out=uptr[1:])
    lptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(ldeg, out=lptr[1:])
    # upper pair u = (a, b), a <= b: after the ldeg[a] lower entries of row a
    q_up = np.arange(ua.size, dtype=np.int64) + (ptr[1:] - uptr[1:])[ua]
    # strict pair (a, b) also gives the entry (b, a) of row b; order them by (b, a)
    s = np.flatnonzero(strict)
    s = s[np.argsort(ub[s], kind="stable")]  # ua ascends within equal ub
    sb = ub[s]
    q_low = ptr[sb] + np.arange(s.size, dtype=np.int64) - lptr[sb]
    nq = int(ptr[-1])
    col = np.empty(nq, dtype=np.int64)
    col[q_up] = ub
    col[q_low] = ua[s]
    transpose = np.empty(nq, dtype=np.int64)
    transpose[q_up] = q_up
    transpose[q_up[s]] = q_low
    transpose[q_low] = q_up[s]
    row = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr))
    return NodeGraph(ptr, col, row, transpose, q_up[rank].reshape(pa.size, m), swapped)


class StiffnessAssembler:
    """Assembles the linear-elastic stiffness K ``(3n, 3n)`` of a fixed connectivity.

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int (Gmsh tet10 order): kept
            as given when int32 or int64 (a caller's array, not copied), any other integer
            type as int64. A distributed run's rank passes its own cells as int32 (half
            the bytes of its copy; the kernels take either).
        n_points: Number of mesh nodes n (nodes unused by cells get empty rows).
        element: The element of ``cells`` (default ``element_for_cells(cells)``); another
            element of the same node count chooses another kernel or layout (a test runs
            tet4 through the generic kernel this way).

    Attributes:
        element: The element; its ``stiffness_kernel`` and ``scatter_layout`` are used.
        entry_major: Whether the element entries are entry-major ``(ne, m)`` (else
            ``(m, ne)``).
        slots: Where every element upper entry goes (``fem/slots.py``): each element
            node pair's block base and row stride, int32, 80 B per tet4 (440 B per
            tet10); ``scatter`` gives the whole per-entry map on request.
    """

    def __init__(self, cells: np.ndarray, n_points: int, element: Element | None = None) -> None:
        cells = np.asarray(cells)
        self.element = element_for_cells(cells) if element is None else element
        if cells.ndim != 2 or cells.shape[1] != self.element.n_nodes:
            raise InputError(f"cells of shape {cells.shape} are no {self.element.name} cells "
                             f"({self.element.n_nodes} nodes each)")
        self.entry_major = self.element.scatter_layout == "entry_major"
        if cells.dtype != np.int32:
            cells = cells.astype(np.int64, copy=False)
        if cells.size and (cells.min() < 0 or cells.max() >= n_points):
            raise InputError(
                f"cells reference node {int(cells.max())} or {int(cells.min())} "
                f"outside 0..{n_points - 1}"
            )
        self.cells = cells
        self.n_points = n = int(n_points)
        self.n_dofs = N = 3 * n
        nn = cells.shape[1]
        r, c = upper_entries(self.element)
        self._upper_flat = r * 3 * nn + c
        # Node graph: K has a dense 3x3 block for every pair of nodes sharing an element.
        # Building the pattern on nodes (nn^2 pairs per element) instead of DOFs (9x more)
        # and deriving the DOF layout arithmetically is what keeps this step cheap.
        graph = node_graph(cells, n)
        gptr, gcol, grow, qt = graph.ptr, graph.col, graph.row, graph.transpose
        deg = np.diff(gptr)
        # DOF CSR: row 3I+i holds [3J+0, 3J+1, 3J+2 for J in nbrs(I)]; the entry
        # (3I+i, 3J+j) of graph position q sits at base[q] + i stride[q] + j with
        # base[q] = 9 ptr[I] + 3 (q - ptr[I]) and stride[q] = 3 deg[I].
        q = np.arange(gcol.size, dtype=np.int64)
        stride = 3 * deg[grow]
        base = 9 * gptr[grow] + 3 * (q - gptr[grow])  # (nq,)
        del q
        self.nnz = nnz = 9 * gcol.size
        idx_dtype = np.int32 if max(nnz, N) < 2**31 - 1 else np.int64
        self.indptr = np.zeros(N + 1, dtype=idx_dtype)
        np.cumsum(np.repeat(3 * deg, 3), out=self.indptr[1:])
        indices = np.empty(nnz, dtype=idx_dtype)
        col3 = 3 * gcol
        del grow, gcol
        for i in range(3):  # the 3 x 3 entries of a node block, not nodes
            for j in range(3):
                indices[base + i * stride + j] = col3 + j
        del col3
        # the matrices made share the pattern's arrays (a rank's K holds no copy: 94 B per
        # own tet4, docs/scaling.md): read-only, so that a change in place (SciPy's
        # sort_indices, eliminate_zeros, ...) fails instead of changing every K
        indices.flags.writeable = False
        self.indptr.flags.writeable = False
        self.indices = indices
        del indices
        # Lower-triangle entries are copied from their transposed upper slot: the entry
        # (i, j) of graph position q is the entry (j, i) of position qt[q]; per graph
        # position its block base, row stride and transposed position (int32: 12 B per
        # node pair, where a map per entry was 36 B), for symmetric_csr
        gidx = np.int32 if qt.size < 2**31 - 1 else np.int64
        self._blocks = (base.astype(idx_dtype), stride.astype(np.int32), qt.astype(gidx))
        del qt
        # Slots: element upper entry (r, c) = (3a+i, 3b+j) -> its upper slot, i.e.
        # base + i stride + j at the graph position of the element's node pair (a, b),
        # with i and j exchanged where node a > node b (the slot is the transposed one),
        # computed from each element node pair's block base and stride (fem/slots.py).
        ra, ri, cb, cj = r // 3, r % 3, c // 3, c % 3
        pa, pb = np.triu_indices(nn)
        pair_of = np.full((nn, nn), -1, dtype=np.int64)
        pair_of[pa, pb] = np.arange(pa.size)
        pid = pair_of[ra, cb]  # ra <= cb for upper-triangle entries
        self.slots = SlotMap(graph.pair_position, graph.pair_swapped, base, stride, pid, ri,
                             cj, self.entry_major, nnz)
        del graph, base, stride
        self.n_upper = nnz

    @property
    def scatter(self) -> np.ndarray:
        """Upper slot of every element upper entry ``(n_upper_local * m,)``, in the
        element's layout: made on request from the slot map (``fem/slots.py``), which is
        what the assembler keeps (80 B per tet4 instead of this map's 312 B)."""
        return self.slots.full()

    def _sum_slots(self, weights: np.ndarray) -> np.ndarray:
        """``np.bincount(self.scatter, weights, minlength=n_upper)``: the summed upper
        entries (the same bits at any thread count, ``fem/slots.py``)."""
        return self.slots(weights)

    def element_matrices(self, points: np.ndarray, material: Material) -> np.ndarray:
        """Element stiffness matrices [N/m] ``shape=(m, 3 nn, 3 nn)`` on ``points``
        (``stiffness.element_stiffness``: batched NumPy, any element)."""
        return element_stiffness(points, self.cells, self.element, material)

    def assemble(self, points: np.ndarray, material: Material) -> sp.csr_matrix:
        """Stiffness K [N/m] on the coordinates ``points`` [m] ``shape=(n, 3)``.

        Returns a canonical (sorted, duplicate-free) ``csr_matrix (3n, 3n)`` holding the
        full symmetric matrix. Raises ``RunFailure`` for an inverted element and
        ``InputError`` for a material without a constant isotropic tangent (its tangent
        is ``assemble_tangent``'s).
        """
        if material.isotropic_lame() is None:
            raise InputError(f"material model {material.name!r} has no constant isotropic "
                             "stiffness; this needs a formulation for nonlinear materials")
        points = np.asarray(points, dtype=np.float64)
        if points.shape != (self.n_points, 3):
            raise InputError(f"points must have shape ({self.n_points}, 3), got {points.shape}")
        upper = stiffness_upper(points, self.cells, self.element, material)
        return self.symmetric_csr(self._sum_slots(upper))

    @property
    def full_to_upper(self) -> np.ndarray:
        """The upper slot each entry of the full pattern takes its value from ``(nnz,)``
        (itself for the upper entries, the transposed one for the lower), made on request
        from the node blocks (what ``symmetric_csr`` copies)."""
        base, stride, qt = (b.astype(np.int64) for b in self._blocks)
        q = np.arange(qt.size)
        out = np.empty(self.nnz, dtype=self.indices.dtype)
        for i in range(3):
            for j in range(3):
                dest = base + i * stride + j
                from_lower = (qt <= q) if i > j else (qt < q)
                out[dest] = np.where(from_lower, base[qt] + j * stride[qt] + i, dest)
        return out

    def symmetric_csr(self, half: np.ndarray) -> sp.csr_matrix:
        """The full symmetric CSR matrix ``(3n, 3n)`` of the summed upper entries
        ``half (n_upper,)`` (one value per upper slot of the pattern): its lower entries
        are filled in place from their transposed upper ones, and ``half`` becomes the
        matrix's ``data`` (a float64 array; the callers pass a fresh one).

        Its ``indices`` and ``indptr`` are the assembler's own arrays, read-only (every
        matrix of this assembler shares them): what changes a pattern in place
        (``sort_indices`` on unsorted indices, ``eliminate_zeros``, ``prune``,
        ``K.indices[...] = ...``) raises ``ValueError``; its ``data`` is its own."""
        if HAVE_NUMBA:
            data = np.ascontiguousarray(half, dtype=np.float64)
            mirror_lower(data, *self._blocks)
        else:  # pragma: no cover
            data = half[self.full_to_upper]
        K = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_dofs, self.n_dofs))
        K.has_canonical_format = True
        return K

    def assemble_elements(self, Ke: np.ndarray) -> sp.csr_matrix:
        """Sum symmetric element matrices ``Ke (m, 3 nn, 3 nn)`` [N/m] (DOF ``3 a + i``)
        into the pattern: the same canonical ``csr_matrix (3n, 3n)`` as ``assemble``.

        Only the upper triangles are read (the scatter map holds one slot per upper
        entry), so ``Ke`` must be symmetric, as every hyperelastic tangent is.
        """
        m, nn = self.cells.shape
        if Ke.shape != (m, 3 * nn, 3 * nn):
            raise ValueError(f"element matrices must have shape {(m, 3 * nn, 3 * nn)}, "
                             f"got {Ke.shape}")
        upper = Ke.reshape(m, -1)[:, self._upper_flat]
        if self.entry_major:
            upper = upper.T
        return self.symmetric_csr(self._sum_slots(upper))

    def assemble_tangent(self, points_ref: np.ndarray, u: np.ndarray,
                         material: MaterialModel) -> sp.csr_matrix:
        """Tangent stiffness K_T(u) = d f_int / du [N/m] ``(3n, 3n)`` (``fem/internal.py``).

        For a linear isotropic material (``material.isotropic_lame()`` given) this is
        ``assemble(points_ref, material)``, the very path the steppers use, whatever u
        (K is assembled once where the law is linear); otherwise the element tangents of
        ``internal.element_tangents`` summed by ``assemble_elements``.

        Args:
            points_ref: Reference coordinates X [m] ``shape=(n, 3)``.
            u: Displacements from X [m] ``shape=(3n,)`` or ``(n, 3)``.
            material: Any ``MaterialModel``.

        Raises:
            RunFailure: an element of X with a non-positive Jacobian.
        """
        if material.is_linear and material.isotropic_lame() is not None:
            return self.assemble(points_ref, material)  # type: ignore[arg-type]
        points_ref = np.asarray(points_ref, dtype=np.float64)
        if points_ref.shape != (self.n_points, 3):
            raise InputError(f"points must have shape ({self.n_points}, 3), "
                             f"got {points_ref.shape}")
        return self.assemble_elements(element_tangents(points_ref, self.cells, u, material))


def assemble_stiffness(points: np.ndarray, cells: np.ndarray, material: Material) -> sp.csr_matrix:
    """One-off assembly of K [N/m] ``(3n, 3n)``; use ``StiffnessAssembler`` in loops."""
    return StiffnessAssembler(cells, len(points)).assemble(points, material)
