"""PETSc backend (``solver = "petsc"``): CG + GAMG over MPI, through petsc4py.

For runs that outgrow one machine (docs/scaling.md). Serially tetcontact's own AMG stays
the default: it is faster on one process (REFERENCE.md, "Distributed runs"). The
backend follows the ``LinearSolver`` protocol of :mod:`tetcontact.solve.base`:

- ``factor(A, hints)``: ``A`` (N, N) is the reduced system the ``DirichletSolver`` built,
  the same on every rank (the stepping logic is replicated, docs/scaling.md). Under
  ``mpirun -n P`` (P > 1) its node graph is partitioned into P parts by METIS (pymetis;
  reproducible) or else PT-Scotch through PETSc's ``MatPartitioning``
  (``partition_nodes``), the nodes renumbered part by part, and each rank
  gives PETSc the rows of its own nodes: a ``MATMPIAIJ`` of block size 3 preallocated
  and filled from their exact pattern (``MatMPIAIJSetPreallocationCSR``). The near-null
  space is
  ``hints.near_null_space`` (the rigid-body modes, already rotated by the nodal frames
  and cut to the reduced rows by the ``DirichletSolver``, as the AMG path does),
  orthonormalized across ranks and set with ``MatSetNearNullSpace``. KSP is CG with the
  unpreconditioned residual norm (``rtol`` relative to ``||b||``, as the AMG backend),
  PC GAMG by plain aggregation (``GAMG_SMOOTHS``); both can be changed through the
  options database (``[run.petsc]``, ``set_petsc_options``).
- ``factor_sum(A_part, hints, node_part)``: the distributed run's path
  (``solve/distributed.py``): ``A`` is the sum over the ranks of their ``A_part`` (each
  rank's own elements), never formed on one rank; rank r owns the rows of the nodes of
  part r; the rows of other ranks' nodes in a rank's part go to their owners (one
  ``alltoall`` of node blocks) and are added there, and each rank gives PETSc its rows
  by ``MatMPIAIJSetPreallocationCSR``, as ``factor`` does.
- ``solve(b, x0)``: every rank gets the whole solution (an ``Allgatherv``), in the
  reduced system's order.

``last_partition`` records the last partition (parts, node-graph edges, edge cut,
partitioner) and ``last_timing`` the setup and solve seconds, for the benchmarks.
"""

from __future__ import annotations

import importlib.util
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import InputError, MissingDependencyError, RunFailure
from tetcontact.solve.hints import SolverHints, resolve
from tetcontact.solve.interface import SingularSystemError

__all__ = ["INSTALL_HINT", "PetscSolver", "petsc_available", "petsc_comm_size", "petsc_module",
           "set_petsc_options",
           "OPTIONS_PREFIX", "partition_nodes", "set_checkpoint"]

OPTIONS_PREFIX = "tetcontact_"
"""Prefix of the options ``[run.petsc]`` puts into PETSc's options database."""

INSTALL_HINT = ("solver 'petsc' needs petsc4py and mpi4py: run 'make mpi' (Debian's "
            "libpetsc-real3.18-dev, then pip install 'tetcontact[mpi]' with "
            "PETSC_DIR=/usr/lib/petscdir/petsc3.18/x86_64-linux-gnu-real, docs/scaling.md)")

PRODUCT_DEFAULTS = {"mat_product_clear": "true"}
"""Options of the matrix products inside GAMG's set-up, put into PETSc's database
(without the prefix: the products' matrices have none) unless already there (the
``PETSC_OPTIONS`` environment variable, a ``petscrc``). ``mat_product_clear``: each
product's intermediate data (kept for a numeric re-run with the same pattern, which a
fresh hierarchy per factor never makes) freed once the product is formed; the same
values (docs/scaling.md, "The distributed matrix by rows")."""

GAMG_SMOOTHS = 0
"""Jacobi smoothings of GAMG's prolongators (``-pc_gamg_agg_nsmooths``; PETSc's default is
1): none, plain aggregation. About 2.5 times the CG iterations, but a set-up without
the products A P of every level, the largest transient of a distributed run: less
memory per rank and less time in all for every formulation measured (docs/scaling.md,
"Large blocks mapped again, and plain aggregation"). ``[run.petsc] pc_gamg_agg_nsmooths
= 1`` restores PETSc's."""

_set_options: list[str] = []  # the option names set_petsc_options put in the database
_defaults_set: list[bool] = []  # PRODUCT_DEFAULTS are in the database
_malloc_restored: list[bool] = []  # _map_large_blocks has run
_checkpoint: list = [None]  # called before every collective sequence (parallel.ranks)


def set_checkpoint(fn) -> None:
    """``fn()`` is called by every rank before each ``factor`` and ``solve`` (their PETSc
    calls are collective): the distributed run's rank protocol (``parallel.ranks``), so
    that a rank that failed before is noticed there instead of leaving the others in a
    collective. None: no checkpoint (serial)."""
    _checkpoint[0] = fn


def _at_checkpoint() -> None:
    if _checkpoint[0] is not None:
        _checkpoint[0]()


def petsc_available() -> bool:
    """True when petsc4py and mpi4py are importable (without importing them)."""
    return all(importlib.util.find_spec(m) is not None for m in ("petsc4py", "mpi4py"))


def petsc_module():
    """The ``petsc4py.PETSc`` module (its first import initializes PETSc: collective under
    ``mpirun``), with glibc's large-block mapping restored (``_map_large_blocks``), or
    ``MissingDependencyError`` (one line)."""
    try:
        from petsc4py import PETSc
    except ImportError as exc:
        raise MissingDependencyError(INSTALL_HINT) from exc
    if not _malloc_restored:
        _map_large_blocks()
        _malloc_restored.append(True)
    return PETSc


MMAP_THRESHOLD = 32 << 20
"""Blocks at least this large [bytes] are mapped by glibc once PETSc is loaded (glibc's
own default above its dynamic threshold's ceiling, 32 MiB on 64-bit)."""


def _map_large_blocks() -> None:
    """Undo what a library that PETSc loads does to glibc's allocator: Debian's
    SuperLU_DIST (a dependency of libpetsc, unused here) sets ``M_MMAP_MAX = 0`` and
    ``M_TRIM_THRESHOLD = -1`` when it is loaded, so every later array, however large,
    comes from the heap and nothing freed is returned: a rank's resident set becomes
    its heap's high-water mark plus its fragmentation (docs/scaling.md, "Large blocks
    mapped again, and plain aggregation"). Blocks from ``MMAP_THRESHOLD`` up are mapped
    again, and the heap's free top is returned past twice that, as glibc's dynamic
    thresholds settle. A no-op without glibc."""
    import ctypes

    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return
    m_trim_threshold, m_mmap_threshold, m_mmap_max = -1, -3, -4
    mallopt(m_mmap_max, 65536)  # glibc's default count of mapped blocks
    mallopt(m_mmap_threshold, MMAP_THRESHOLD)
    mallopt(m_trim_threshold, 2 * MMAP_THRESHOLD)


def _set_product_defaults(PETSc) -> None:
    """``PRODUCT_DEFAULTS`` into PETSc's database once, where it has no value of its own."""
    if _defaults_set:
        return
    opts = PETSc.Options()
    for name, value in PRODUCT_DEFAULTS.items():
        if not opts.hasName(name):
            opts.setValue(name, value)
    _defaults_set.append(True)


def petsc_comm_size() -> int:
    """Ranks of PETSc's world communicator (1 outside ``mpirun``)."""
    return int(petsc_module().COMM_WORLD.getSize())


def set_petsc_options(options: dict[str, Any] | tuple[tuple[str, Any], ...]) -> None:
    """Put ``[run.petsc]`` into PETSc's options database, prefixed ``OPTIONS_PREFIX``.

    ``{"ksp_type": "cg", "pc_type": "gamg"}`` is ``-ksp_type cg -pc_type gamg`` for the
    backend's KSP; booleans become ``true``/``false``. The options of an earlier call are
    removed first (one run's choice does not leak into the next in the same process).

    Raises:
        MissingDependencyError: petsc4py is not installed.
        InputError: a name that is not a PETSc option name (letters, digits, ``_``).
    """
    PETSc = petsc_module()
    opts = PETSc.Options()
    for name in _set_options:
        opts.delValue(name)
    _set_options.clear()
    for name, value in dict(options).items():
        if not name.replace("_", "").isalnum() or name.startswith("_"):
            raise InputError(f"run.petsc.{name}: not a PETSc option name (write e.g. "
                             "ksp_type = \"cg\", without the leading '-')")
        if isinstance(value, bool):
            value = "true" if value else "false"
        full = OPTIONS_PREFIX + name
        opts.setValue(full, str(value))
        _set_options.append(full)


def _node_graph(A: sp.csr_matrix, dofs: int = 3) -> sp.csr_matrix:
    """The node adjacency ``(n, n)`` (no diagonal) of a system with ``dofs`` DOFs per
    node."""
    n = A.shape[0] // dofs
    C = sp.csr_matrix(A, copy=False).tocoo()
    G = sp.csr_matrix((np.ones(C.nnz, dtype=np.int8), (C.row // dofs, C.col // dofs)),
                      shape=(n, n))
    G.setdiag(0)
    G.eliminate_zeros()
    G.sort_indices()
    return G


def partition_nodes(G: sp.csr_matrix, comm) -> tuple[np.ndarray, str]:
    """Part of every node ``(n,)`` int (0..P-1) of the node graph ``G``, the same on every
    rank, and the partitioner's name.

    METIS (pymetis, part of the ``mpi`` extra) on rank 0, sent to the others: the same
    graph always gives the same parts, so a run and its resume are the same computation
    bit for bit. Without pymetis: PT-Scotch through PETSc (below), whose parts vary from
    run to run (round-off differences of ~1e-8 between two runs).
    """
    if importlib.util.find_spec("pymetis") is not None:
        import pymetis

        parts = None
        if comm.getRank() == 0:
            _, parts = pymetis.part_graph(comm.getSize(), xadj=G.indptr, adjncy=G.indices)
            parts = np.asarray(parts, dtype=np.int64)
        return comm.tompi4py().bcast(parts, root=0), "metis"
    return _partition_ptscotch(G, comm)


def _partition_ptscotch(G: sp.csr_matrix, comm) -> tuple[np.ndarray, str]:
    """PT-Scotch through PETSc's ``MatPartitioning``.

    Each rank hands PETSc's ``MatPartitioning`` a contiguous range of the rows; PT-Scotch
    splits the graph into ``P`` parts of nearly equal node
    counts with few cut edges; the parts are gathered on every rank.
    """
    PETSc = petsc_module()
    size, rank = comm.getSize(), comm.getRank()
    n = G.shape[0]
    bounds = np.linspace(0, n, size + 1).astype(np.int64)
    lo, hi = bounds[rank], bounds[rank + 1]
    indptr = (G.indptr[lo:hi + 1] - G.indptr[lo]).astype(PETSc.IntType)
    indices = G.indices[G.indptr[lo]:G.indptr[hi]].astype(PETSc.IntType)
    # an AIJ graph (petsc4py 3.18 does not wrap MatCreateMPIAdj): the partitioner
    # converts it to MATMPIADJ itself
    adj = PETSc.Mat().createAIJ(((hi - lo, n), (hi - lo, n)), comm=comm)
    adj.setPreallocationCSR((indptr, indices, np.ones(indices.size, PETSc.ScalarType)))
    adj.assemble()
    part = PETSc.MatPartitioning().create(comm=comm)
    try:
        part.setAdjacency(adj)
        kind = "ptscotch" if "ptscotch" in _partitioners() else "current"
        part.setType(kind)
        isp = PETSc.IS()
        part.apply(isp)
        mine = np.asarray(isp.getIndices(), dtype=np.int64)
        isp.destroy()
    finally:
        part.destroy()
        adj.destroy()
    parts = np.concatenate(comm.tompi4py().allgather(mine))
    return parts, kind


def _partitioners() -> set[str]:
    PETSc = petsc_module()

    return {"ptscotch"} if PETSc.Sys.hasExternalPackage("ptscotch") else set()


class PetscSolver:
    """CG + GAMG from PETSc with the rigid-body near-null space, over ``COMM_WORLD``.

    Args:
        rtol: Relative residual ``||b - A x|| / ||b||`` at which CG stops (``hints.rtol``
            replaces it for the solves after a ``factor``).
        maxiter: Iteration limit; beyond it ``RunFailure``.
        dofs: Unknowns per node, the matrix's block size: 3 (displacements), 1 (a
            scalar field: the temperature, ``stepping/thermal.py``).
    """

    name = "petsc"

    def __init__(self, rtol: float = 1e-10, maxiter: int = 2000, dofs: int = 3) -> None:
        PETSc = petsc_module()
        _set_product_defaults(PETSc)  # before any KSP of this backend is set up
        self.dofs = int(dofs)
        self.comm = PETSc.COMM_WORLD
        self.rtol = float(rtol)
        self._rtol = self.rtol
        self.maxiter = int(maxiter)
        self.iterations = 0
        self.residual = np.nan
        self.A: sp.csr_matrix | None = None
        self.last_partition: dict[str, Any] | None = None
        self.last_timing: dict[str, float] = {}
        self._ksp = None
        self._mat = None
        self._rows: np.ndarray | None = None  # reduced DOFs of this rank, in PETSc's order
        self._perm: np.ndarray | None = None  # PETSc index of every reduced DOF
        self._counts: np.ndarray | None = None  # rows per rank

    def reset(self) -> None:
        """Forget the matrix and the GAMG hierarchy (destroying them is collective)."""
        if self._ksp is not None or self._mat is not None:
            _at_checkpoint()
        for obj in (self._ksp, self._mat):
            if obj is not None:
                obj.destroy()
        self._ksp = self._mat = None
        self.A = None

    def _layout(self, A: sp.csr_matrix) -> None:
        """Which rows each rank owns: all of them on one rank, else the nodes of its part
        of the node graph (renumbered part by part)."""
        size = self.comm.getSize()
        N = A.shape[0]
        if size == 1:
            self._layout_of_parts(np.zeros(N // self.dofs, dtype=np.int64))
            return
        G = _node_graph(A, self.dofs)
        parts, kind = partition_nodes(G, self.comm)
        self._layout_of_parts(parts)
        Gc = G.tocoo()
        cut = int(np.count_nonzero(parts[Gc.row] != parts[Gc.col]) // 2)
        self.last_partition = {"parts": size, "nodes": int(G.shape[0]),
                               "edges": int(Gc.nnz // 2), "edge_cut": cut,
                               "partitioner": kind,
                               "nodes_per_part": (self._counts // self.dofs).tolist()}

    def _layout_of_parts(self, parts: np.ndarray) -> None:
        """Rows of every rank from the part of every node ``(N/dofs,)``: the nodes of part
        0 first, then part 1, ... (each in its order); rank r owns part r's rows."""
        size, rank = self.comm.getSize(), self.comm.getRank()
        d = self.dofs
        N = d * parts.size
        order = np.argsort(parts, kind="stable")
        new_node = np.empty_like(order)
        new_node[order] = np.arange(order.size)
        self._new_node = new_node
        self._perm = (d * new_node[:, None] + np.arange(d)).ravel()
        counts = d * np.bincount(parts, minlength=size)
        start = int(counts[:rank].sum())
        inv = np.empty(N, dtype=np.int64)
        inv[self._perm] = np.arange(N)
        self._rows = inv[start:start + counts[rank]]
        self._counts = counts

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        PETSc = petsc_module()
        _at_checkpoint()
        t0 = time.perf_counter()
        self._begin(hints)
        A = sp.csr_matrix(A)
        A.sort_indices()
        N = A.shape[0]
        if N % self.dofs:
            raise InputError(f"the petsc backend needs {self.dofs} DOFs per node; the system "
                             f"has {N} rows")
        self.A = A
        self._layout(A)
        rows = self._rows
        nloc = rows.size
        # this rank's rows in PETSc's numbering: the exact pattern (CSR) preallocates
        Al = A[rows]
        Al = sp.csr_matrix((Al.data, self._perm[Al.indices], Al.indptr), shape=(nloc, N))
        Al.sort_indices()
        M = self._new_matrix(N)
        M.setPreallocationCSR((Al.indptr.astype(PETSc.IntType),
                               Al.indices.astype(PETSc.IntType),
                               Al.data.astype(PETSc.ScalarType)))
        M.assemble()
        self._setup(M, N, hints, t0)

    def factor_sum(self, A_part: sp.spmatrix | list, hints: SolverHints | None,
                   node_part: np.ndarray) -> None:
        """Factor ``A = sum over ranks of A_part`` without forming A on any rank.

        Args:
            A_part: This rank's part of the reduced system ``(N, N)`` (the sum over its
                own elements, duplicates allowed; rows of other ranks' nodes allowed:
                they are sent to their owners and added there, ``_own_rows``). A list
                ``[A_part]`` hands the matrix over: it is emptied, and the matrix freed
                as soon as its own rows are copied out (before PETSc's preallocation
                and GAMG's set-up), when the caller holds no other reference.
            hints: As ``factor``'s (the near-null space, the tolerance).
            node_part: Part (rank) of every node of the reduced system ``(N/dofs,)``: rank
                r owns the rows of part r's nodes (``solve.distributed``).
        """
        _at_checkpoint()
        t0 = time.perf_counter()
        self._begin(hints)
        if isinstance(A_part, list):
            A_part = A_part.pop()
        N = A_part.shape[0]
        if N % self.dofs or np.asarray(node_part).size != N // self.dofs:
            raise InputError(f"the petsc backend needs {self.dofs} DOFs per node and a part "
                             f"per node; "
                             f"the system has {N} rows, {np.asarray(node_part).size} parts")
        self.A = None
        self._layout_of_parts(np.asarray(node_part, dtype=np.int64))
        handed = [A_part]
        del A_part
        rows = self._own_rows(handed, np.asarray(node_part))
        M = self._new_matrix(N)
        M.setPreallocationCSR(rows)  # (copied into PETSc's diagonal and off-diagonal parts)
        del rows
        M.assemble()
        self._setup(M, N, hints, t0)

    def _own_rows(self, handed: list, node_part: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This rank's rows of ``A = sum over ranks of A_part``, as the CSR arrays
        ``(indptr, indices, data)`` in PETSc's numbering (local rows, global columns,
        sorted), for ``MatMPIAIJSetPreallocationCSR`` (collective).

        The rows of other ranks' nodes in ``A_part`` (its elements on the parts'
        interface) go to their owners in one ``alltoall``; each rank adds what it
        receives to its own rows in rank order (on two ranks an entry has at most two
        terms: the same bits in any order). Node blocks throughout: the column
        renumbering and the sums are on the ``dofs x dofs`` blocks, one scalar CSR at
        the end. (PETSc's COO assembly did the same sums but kept a permutation and
        offsets per entry, ~40 B per stored entry at its peak, for the whole matrix.)
        """
        d, rank = self.dofs, self.comm.getRank()
        B = handed.pop()
        if not (sp.isspmatrix_bsr(B) and B.blocksize == (d, d)):
            B = sp.bsr_matrix(B, blocksize=(d, d))
        elif not B.has_canonical_format:  # a copy: the caller may still use its order
            B = B.copy()
        B.sum_duplicates()
        new, count, owner = self._new_node, self._counts // d, node_part
        lengths = np.diff(B.indptr)

        size = self.comm.getSize()
        nonempty = lengths > 0
        sends = []
        for r in range(size):
            if r == rank:
                sends.append(None)
                continue
            sel = np.flatnonzero(nonempty & (owner == r))
            sends.append((new[sel] - int(count[:r].sum()), *_block_rows(B, sel, new)) if sel.size
                         else None)
        got = self.comm.tompi4py().alltoall(sends) if size > 1 else [None]
        del sends
        mine = np.flatnonzero(owner == rank)
        mine = mine[np.argsort(new[mine], kind="stable")]  # PETSc's (local) row order
        shape = (mine.size * d, self._counts.sum())
        ptr, cols, blocks = _block_rows(B, mine, new)
        del B
        own = sp.bsr_matrix((blocks, cols, ptr), shape=shape)
        del blocks, cols, ptr
        own.sort_indices()
        for part in got:  # in rank order
            if part is None:
                continue
            at, ptr, cols, blocks = part
            full = np.zeros(mine.size + 1, dtype=np.int64)  # the received rows in place
            full[at + 1] = np.diff(ptr)
            np.cumsum(full, out=full)
            other = sp.bsr_matrix((blocks, cols, full), shape=shape)
            other.sort_indices()
            own = own + other
        own.sort_indices()
        C = own.tocsr()
        del own
        PETSc = petsc_module()
        return (C.indptr.astype(PETSc.IntType), C.indices.astype(PETSc.IntType, copy=False),
                C.data.astype(PETSc.ScalarType, copy=False))

    def _begin(self, hints: SolverHints | None) -> None:
        hints = hints or SolverHints()
        self._rtol = self.rtol if hints.rtol is None else float(hints.rtol)
        for obj in (self._ksp, self._mat):  # after the caller's checkpoint
            if obj is not None:
                obj.destroy()
        self._ksp = self._mat = None

    def _new_matrix(self, N: int):
        PETSc = petsc_module()
        M = PETSc.Mat().create(comm=self.comm)
        M.setSizes(((self._rows.size, N), (self._rows.size, N)), bsize=self.dofs)
        M.setType(PETSc.Mat.Type.AIJ)
        return M

    def _setup(self, M, N: int, hints: SolverHints | None, t0: float) -> None:
        """The near-null space, CG + GAMG on ``M``; every rank."""
        PETSc = petsc_module()
        hints = hints or SolverHints()
        rows = self._rows
        if hints.near_null_rows is not None:  # this rank's rows only
            Bl = hints.near_null_rows(rows)
        else:
            B = resolve(hints.near_null_space)
            if B is not None and B.shape[0] != N:
                raise InputError(f"near-null space has {B.shape[0]} rows, matrix has {N}")
            Bl = None if B is None else np.asarray(B, dtype=np.float64)[rows]
            del B
        if Bl is not None:
            Q = self._orthonormal(np.asarray(Bl, dtype=np.float64))
            del Bl
            vecs = []
            for col in Q.T:
                v = M.createVecRight()
                v.setArray(col)  # (copied into the Vec)
                vecs.append(v)
            del Q, col
            M.setNearNullSpace(PETSc.NullSpace().create(vectors=vecs, comm=self.comm))
        ksp = PETSc.KSP().create(comm=self.comm)
        ksp.setOperators(M)
        ksp.setType(PETSc.KSP.Type.CG)
        ksp.getPC().setType(PETSc.PC.Type.GAMG)
        ksp.getPC().setGAMGSmooths(GAMG_SMOOTHS)  # the options database may change it
        ksp.setTolerances(rtol=self._rtol, atol=0.0, max_it=self.maxiter)
        ksp.setOptionsPrefix(OPTIONS_PREFIX)
        ksp.setFromOptions()
        if ksp.getType() == PETSc.KSP.Type.CG:  # rtol relative to ||b||, as AMGSolver
            ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        ksp.setUp()
        self._ksp, self._mat = ksp, M
        self.last_timing = {"setup": time.perf_counter() - t0}

    def _orthonormal(self, Bl: np.ndarray) -> np.ndarray:
        """Columns spanning the rows ``Bl`` of this rank, orthonormal over all ranks
        (PETSc's MatNullSpace wants orthonormal vectors)."""
        G = self.comm.tompi4py().allreduce(Bl.T @ Bl)
        w, V = np.linalg.eigh(G)
        keep = w > 1e-12 * max(w.max(), 0.0)
        return Bl @ (V[:, keep] / np.sqrt(w[keep]))

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        petsc_module()  # the import error, if any, before the state check
        if self._ksp is None:
            raise RuntimeError("PetscSolver.solve called before factor")
        _at_checkpoint()
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64)
        bnorm = np.linalg.norm(b)
        if bnorm == 0.0:
            self.iterations, self.residual = 0, 0.0
            return np.zeros_like(b)
        rows = self._rows
        bv = self._mat.createVecLeft()
        bv.setArray(b[rows])
        xv = self._mat.createVecRight()
        if x0 is not None:
            xv.setArray(np.asarray(x0, dtype=np.float64)[rows])
        if x0 is not None and self._warm_start_helps(bv, xv):
            self._ksp.setInitialGuessNonzero(True)
        else:
            xv.set(0.0)
            self._ksp.setInitialGuessNonzero(False)
        self._ksp.solve(bv, xv)
        reason = self._ksp.getConvergedReason()
        self.iterations = int(self._ksp.getIterationNumber())
        mine = np.array(xv.getArray(), dtype=np.float64)
        if self.A is None:  # factor_sum: ||b - A x|| by PETSc (no rank holds A)
            rv = bv.duplicate()
            self._mat.mult(xv, rv)
            rv.aypx(-1.0, bv)
            resid = rv.norm()
            rv.destroy()
        bv.destroy()
        xv.destroy()
        full = np.empty(b.size)
        self.comm.tompi4py().Allgatherv(mine, [full, self._counts])
        x = full[self._perm]
        self.last_timing["solve"] = time.perf_counter() - t0
        if not np.all(np.isfinite(x)) or reason in (-5, -8, -9, -10, -11):  # breakdown, NaN,
            # indefinite PC or matrix, PC failure
            raise _singular(self.iterations, reason)
        if self.A is not None:
            resid = np.linalg.norm(b - self.A @ x)
        self.residual = float(resid / bnorm)
        if reason < 0 and self.residual > 10 * self._rtol:
            raise RunFailure(
                f"PETSc {self._ksp.getType()}/{self._ksp.getPC().getType()} did not converge: "
                f"{self.iterations} iterations, relative residual {self.residual:.3e} > rtol "
                f"{self._rtol:.1e} (KSP reason {reason})")
        return x


    def _warm_start_helps(self, bv, xv) -> bool:
        """Whether the start ``xv`` has a smaller residual than the zero start
        (``||b - A x0|| < ||b||``; collective).

        A caller's warm start may be unrelated to the new system: the finite-strain
        stepper's ``DirichletSolver`` offers the previous Newton correction for the next
        one, whose right-hand side (the out-of-balance force) is orders of magnitude
        smaller. From such a start PETSc's KSP stops at iteration 0 with
        ``KSP_DIVERGED_DTOL`` (its residual above 1e5 ||b||, the default ``divtol``
        relative to ||b|| for a nonzero guess); tetcontact's AMG applies the same test
        (``solve.parallel.warm_start_helps``). Starting from zero instead gives the same
        solution to the same tolerance, in fewer iterations.
        """
        rv = bv.duplicate()
        self._mat.mult(xv, rv)
        rv.aypx(-1.0, bv)
        helps = rv.norm() < bv.norm()
        rv.destroy()
        return bool(helps)


def _block_rows(B: sp.bsr_matrix, sel: np.ndarray, new: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The block rows ``sel`` of ``B`` (in that order): indptr, block columns renumbered
    by ``new`` (int32) and the blocks ``(nnzb, d, d)`` (copies)."""
    lengths = np.diff(B.indptr)[sel]
    ptr = np.zeros(sel.size + 1, dtype=np.int64)
    np.cumsum(lengths, out=ptr[1:])
    pos = np.repeat(B.indptr[sel] - ptr[:-1], lengths) + np.arange(ptr[-1])
    return ptr, new[B.indices[pos]].astype(np.int32), B.data[pos]


def _singular(iterations: int, reason: int) -> SingularSystemError:
    return SingularSystemError(
        "the system is singular: rigid-body motion possible (PETSc CG broke down after "
        f"{iterations} iterations, KSP reason {reason})")
