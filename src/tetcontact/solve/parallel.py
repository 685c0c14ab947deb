"""Multithreaded sparse kernels whose results do not depend on the thread count (Numba).

Every kernel here gives the same bits with 1 or N threads (``numba.set_num_threads``,
``solve/threads.py``):

- matrix-vector products are row-parallel: each output entry is the sum over its row's
  stored entries in storage order, computed by one thread (CSR and BSR of any block
  shape: the level matrices, restrictions and prolongations of the V-cycle);
- reductions (dot products, squared norms) are summed over fixed chunks of
  ``CHUNK`` entries (each chunk in a fixed order, four interleaved partial sums), then
  the chunk sums in chunk order: the split is a function of the vector length, never of
  the threads;
- element-wise updates (CG's ``x += alpha p``, ``r -= alpha q``, ``p = z + beta p``) have
  no order at all.

``pcg`` is preconditioned CG on these kernels (the stopping rule of SciPy's ``cg``:
``||r|| < rtol ||b||`` checked before each iteration, on the recursively updated residual).
Without Numba (``HAVE_NUMBA`` false) the callers keep SciPy's products and ``cg``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

__all__ = ["HAVE_NUMBA", "CHUNK", "ParallelMatrix", "dot", "pcg", "warm_start_helps"]

try:  # pragma: no cover - the import itself is what is tested
    import numba
    from numba import prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

CHUNK = 4096
"""Entries per partial sum of a reduction (fixed: the sums do not depend on threads)."""


if HAVE_NUMBA:

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _dot(x, y):  # pragma: no cover - compiled
        n = x.size
        nc = (n + CHUNK - 1) // CHUNK
        part = np.empty(nc)
        for c in prange(nc):
            lo = c * CHUNK
            hi = min(n, lo + CHUNK)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            i = lo
            while i + 4 <= hi:
                s0 += x[i] * y[i]
                s1 += x[i + 1] * y[i + 1]
                s2 += x[i + 2] * y[i + 2]
                s3 += x[i + 3] * y[i + 3]
                i += 4
            while i < hi:
                s0 += x[i] * y[i]
                i += 1
            part[c] = (s0 + s1) + (s2 + s3)
        t = 0.0
        for c in range(nc):
            t += part[c]
        return t

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _cg_update(x, r, p, q, alpha):  # pragma: no cover - compiled
        # x += alpha p, r -= alpha q; returns r . r (chunked as in _dot)
        n = x.size
        nc = (n + CHUNK - 1) // CHUNK
        part = np.empty(nc)
        for c in prange(nc):
            lo = c * CHUNK
            hi = min(n, lo + CHUNK)
            s = 0.0
            for i in range(lo, hi):
                x[i] += alpha * p[i]
                ri = r[i] - alpha * q[i]
                r[i] = ri
                s += ri * ri
            part[c] = s
        t = 0.0
        for c in range(nc):
            t += part[c]
        return t

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _xpby(z, beta, p):  # pragma: no cover - compiled
        # p = z + beta p
        for i in prange(p.size):
            p[i] = z[i] + beta * p[i]

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _csr_matvec(indptr, indices, data, x, y, b, mode):  # pragma: no cover
        # mode 0: y = A x; 1: y += A x; 2: y = b - A x
        n = indptr.size - 1
        for i in prange(n):
            s = 0.0
            for jj in range(indptr[i], indptr[i + 1]):
                s += data[jj] * x[indices[jj]]
            if mode == 0:
                y[i] = s
            elif mode == 1:
                y[i] += s
            else:
                y[i] = b[i] - s

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _bsr3_matvec(indptr, indices, data, x, y, b, mode):  # pragma: no cover
        # 3x3 blocks, unrolled (the fine level of elasticity)
        n = indptr.size - 1
        for i in prange(n):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for jj in range(indptr[i], indptr[i + 1]):
                j = indices[jj]
                x0 = x[3 * j]
                x1 = x[3 * j + 1]
                x2 = x[3 * j + 2]
                s0 += data[jj, 0, 0] * x0 + data[jj, 0, 1] * x1 + data[jj, 0, 2] * x2
                s1 += data[jj, 1, 0] * x0 + data[jj, 1, 1] * x1 + data[jj, 1, 2] * x2
                s2 += data[jj, 2, 0] * x0 + data[jj, 2, 1] * x1 + data[jj, 2, 2] * x2
            if mode == 0:
                y[3 * i] = s0
                y[3 * i + 1] = s1
                y[3 * i + 2] = s2
            elif mode == 1:
                y[3 * i] += s0
                y[3 * i + 1] += s1
                y[3 * i + 2] += s2
            else:
                y[3 * i] = b[3 * i] - s0
                y[3 * i + 1] = b[3 * i + 1] - s1
                y[3 * i + 2] = b[3 * i + 2] - s2

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _bsr_matvec(indptr, indices, data, x, y, b, mode):  # pragma: no cover
        # any block shape (R, C): transfers (3x6, 6x3, 6x6) and coarse levels
        n = indptr.size - 1
        R = data.shape[1]
        C = data.shape[2]
        for i in prange(n):
            for a in range(R):
                s = 0.0
                for jj in range(indptr[i], indptr[i + 1]):
                    j = indices[jj] * C
                    for c in range(C):
                        s += data[jj, a, c] * x[j + c]
                if mode == 0:
                    y[i * R + a] = s
                elif mode == 1:
                    y[i * R + a] += s
                else:
                    y[i * R + a] = b[i * R + a] - s


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """``x . y`` of two float64 vectors, the same bits for any thread count."""
    if not HAVE_NUMBA:  # pragma: no cover
        return float(np.dot(x, y))
    return float(_dot(x, y))


class ParallelMatrix:
    """A CSR or BSR matrix ``(n, m)`` with row-parallel products (``HAVE_NUMBA``), else
    SciPy's. ``dtype`` of the stored values: float64 or float32 (the mixed-precision
    V-cycle); vectors must be C-contiguous and of the same dtype.
    """

    def __init__(self, M: sp.spmatrix, dtype: type = np.float64) -> None:
        if not sp.issparse(M) or M.format not in ("csr", "bsr"):
            M = sp.csr_matrix(M)
        if M.dtype != dtype:
            # the values only: SciPy's astype first sums duplicates, which sorts a matrix
            # not known to be canonical (a transposed interpolation); the products below
            # sum duplicates as they come
            data = M.data.astype(dtype)
            M = (sp.csr_matrix((data, M.indices, M.indptr), shape=M.shape)
                 if M.format == "csr" else
                 sp.bsr_matrix((data, M.indices, M.indptr), shape=M.shape,
                               blocksize=M.blocksize))
        self.M = M
        self.shape = M.shape
        self.dtype = np.dtype(dtype)
        self._kernel = None
        if HAVE_NUMBA:
            self.indptr = M.indptr
            self.indices = M.indices
            self.data = M.data
            if M.format == "csr":
                self._kernel = _csr_matvec
            elif M.blocksize == (3, 3):
                self._kernel = _bsr3_matvec
            else:
                self._kernel = _bsr_matvec

    def _run(self, x, y, b, mode) -> None:
        self._kernel(self.indptr, self.indices, self.data, x, y, b, mode)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``M x`` ``(n,)``."""
        if self._kernel is None:  # pragma: no cover
            return self.M @ x
        y = np.empty(self.shape[0], dtype=self.dtype)
        self._run(x, y, y, 0)
        return y

    def add_matvec(self, y: np.ndarray, x: np.ndarray) -> None:
        """``y += M x`` in place."""
        if self._kernel is None:  # pragma: no cover
            y += self.M @ x
            return
        self._run(x, y, y, 1)

    def residual(self, b: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``b - M x`` ``(n,)``."""
        if self._kernel is None:  # pragma: no cover
            return b - self.M @ x
        y = np.empty(self.shape[0], dtype=self.dtype)
        self._run(x, y, b, 2)
        return y


def warm_start_helps(b: np.ndarray, r0: np.ndarray) -> bool:
    """Whether CG should start from a warm start ``x0`` rather than from zero: its residual
    ``r0 = b - A x0`` is smaller than the zero start's, ``b`` (``(n,)`` each; the PETSc
    backend's test too). A Newton correction warm-started from the previous correction
    fails it: that one is larger by the convergence factor (``||r0||`` up to 10^4
    ``||b||``), and CG would first have to undo it."""
    return dot(r0, r0) < dot(b, b)


def pcg(A: ParallelMatrix, b: np.ndarray, x0: np.ndarray | None,
        M: Callable[[np.ndarray], np.ndarray], rtol: float,
        maxiter: int) -> tuple[np.ndarray, int, int]:
    """Preconditioned CG for SPD ``A``: ``(x, info, iterations)``.

    ``info``: 0 converged (``||r|| < rtol ||b||`` on the updated residual), 1 the iteration
    limit, -1 a breakdown (``p . A p`` not positive or not finite: ``A`` or ``M`` is not
    positive definite). ``M(r)`` returns the preconditioned residual (a new array).
    ``x0`` is the start only where it beats zero (``warm_start_helps``).
    """
    b = np.ascontiguousarray(b, dtype=np.float64)
    x = r = None
    if x0 is not None:
        x = np.array(x0, dtype=np.float64, copy=True).ravel()
        r = A.residual(b, x)
        if not warm_start_helps(b, r):
            x = r = None
    if x is None:
        x = np.zeros_like(b)
        r = b.copy()
    tol2 = (rtol * np.sqrt(dot(b, b))) ** 2
    rr = dot(r, r)
    p = None
    rho_prev = 0.0
    for it in range(maxiter):
        if rr < tol2:
            return x, 0, it
        z = np.ascontiguousarray(M(r), dtype=np.float64)
        rho = dot(r, z)
        if p is None:
            p = z.copy()
        else:
            if HAVE_NUMBA:
                _xpby(z, rho / rho_prev, p)
            else:  # pragma: no cover
                p = z + (rho / rho_prev) * p
        q = A.matvec(p)
        pq = dot(p, q)
        if not (np.isfinite(pq) and pq > 0.0):
            return x, -1, it
        alpha = rho / pq
        if HAVE_NUMBA:
            rr = float(_cg_update(x, r, p, q, alpha))
        else:  # pragma: no cover
            x += alpha * p
            r -= alpha * q
            rr = float(np.dot(r, r))
        rho_prev = rho
    return x, (0 if rr < tol2 else 1), maxiter
