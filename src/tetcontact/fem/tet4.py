"""Linear tetrahedron (tet4): gradients, volumes, B matrices, element stiffness.

Weak form (paper eqs. 7-9, Galerkin): for every test function w = N_a e_i,

    sum_b,j  int_Omega  [ lambda dN_a/dx_i dN_b/dx_j + mu dN_a/dx_j dN_b/dx_i
                          + mu delta_ij grad N_a . grad N_b ] dOmega  u_bj  =  int_Gamma w . p

with lambda = f2, mu = f3, lambda + 2 mu = f1 (eq. 5); collecting the terms of eqs. 7-9
gives exactly this. Local DOF order is ``3 * a + i`` (node a, component i).
"""

from __future__ import annotations

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.fem import kernels
from tetcontact.fem.material import Material

__all__ = [
    "tet4_gradients",
    "tet4_volumes",
    "tet4_b_matrices",
    "tet4_stiffness",
    "stiffness_from_gradients",
    "tet4_stiffness_upper",
    "tet4_stiffness_upper_compiled",
    "TET4_UPPER_ROWS",
    "TET4_UPPER_COLS",
]

TET4_UPPER_ROWS, TET4_UPPER_COLS = np.triu_indices(12)
"""Local (row, col) of the 78 upper-triangle entries of a tet4 element matrix."""


def tet4_gradients(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant shape-function gradients and signed volumes of linear tets.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``shape=(m, 4)`` (only the 4 corner columns are used).

    Returns:
        ``(grads, volumes)``: ``grads[e, a, i] = dN_a/dx_i`` [1/m] ``shape=(m, 4, 3)``,
        signed volumes [m^3] ``shape=(m,)`` (positive for positively oriented tets).
    """
    x = points[cells[:, :4]]  # (m, 4, 3)
    e1, e2, e3 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]
    # Rows of J^-1 (J's columns are the edges 01, 02, 03) are the cross products of the
    # other two edges over det J: no batched LU (np.linalg.inv was 3x slower).
    c1 = np.cross(e2, e3)
    det = np.einsum("ij,ij->i", e1, c1)
    grads = np.empty((len(cells), 4, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det[:, None]
    grads[:, 1] = c1 * inv
    grads[:, 2] = np.cross(e3, e1) * inv
    grads[:, 3] = np.cross(e1, e2) * inv
    grads[:, 0] = -(grads[:, 1] + grads[:, 2] + grads[:, 3])
    return grads, det / 6.0


def tet4_volumes(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed corner volumes [m^3] ``shape=(m,)``."""
    x = points[cells[:, :4]]
    a, b, c = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]
    return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0


def tet4_b_matrices(grads: np.ndarray) -> np.ndarray:
    """Strain-displacement matrices ``shape=(m, 6, 3 * nn)`` [1/m] from ``grads (m, nn, 3)``.

    eps = B u_e in Voigt order (xx, yy, zz, yz, xz, xy) with engineering shear (paper
    eq. 3); works for any element whose gradients are given at one point.
    """
    m, nn, _ = grads.shape
    B = np.zeros((m, 6, nn, 3))
    gx, gy, gz = grads[..., 0], grads[..., 1], grads[..., 2]
    B[:, 0, :, 0] = gx
    B[:, 1, :, 1] = gy
    B[:, 2, :, 2] = gz
    B[:, 3, :, 1] = gz
    B[:, 3, :, 2] = gy
    B[:, 4, :, 0] = gz
    B[:, 4, :, 2] = gx
    B[:, 5, :, 0] = gy
    B[:, 5, :, 1] = gx
    return B.reshape(m, 6, 3 * nn)


def stiffness_from_gradients(scaled_grads: np.ndarray, lam: float, mu: float) -> np.ndarray:
    """Isotropic element stiffness from quadrature-weighted gradients.

    Args:
        scaled_grads: ``sqrt(w_q |J_q|) dN_a/dx_i`` ``shape=(m, q, nn, 3)`` [m^(1/2)].
        lam, mu: Lamé parameters [Pa].

    Returns:
        ``K[e, 3a+i, 3b+j]`` [N/m] ``shape=(m, 3 nn, 3 nn)`` of the weak form in the module
        docstring, ``sum_q w_q |J_q| (lam g_ai g_bj + mu g_aj g_bi + mu d_ij g_a.g_b)``.
    """
    m, q, nn, _ = scaled_grads.shape
    G = scaled_grads.reshape(m, q, 3 * nn)
    X = np.matmul(G.transpose(0, 2, 1), G).reshape(m, nn, 3, nn, 3)  # sum_q g_ai g_bj
    K = lam * X
    K += mu * X.transpose(0, 1, 4, 3, 2)  # g_aj g_bi
    dot = np.einsum("maibi->mab", X)  # g_a . g_b
    for i in range(3):
        K[:, :, i, :, i] += mu * dot
    return K.reshape(m, 3 * nn, 3 * nn)


def tet4_stiffness(
    points: np.ndarray, cells: np.ndarray, material: Material, check: bool = True
) -> np.ndarray:
    """Element stiffness matrices of linear tets [N/m] ``shape=(m, 12, 12)``.

    Exact (the integrand is constant). Raises ``RunFailure`` naming the first element with
    a non-positive volume when ``check`` is set (an inverted element after a step).
    """
    grads, vol = tet4_gradients(points, cells)
    if check:
        _check_volumes(vol)
    lam, mu = material.lame()
    sg = grads * np.sqrt(np.abs(vol))[:, None, None]
    return stiffness_from_gradients(sg[:, None], lam, mu)


def tet4_stiffness_upper(
    points: np.ndarray, cells: np.ndarray, material: Material, check: bool = True
) -> np.ndarray:
    """Upper-triangle entries of the tet4 element matrices, entry-major ``shape=(78, m)``.

    Row ``p`` holds ``K[e, TET4_UPPER_ROWS[p], TET4_UPPER_COLS[p]]`` for all elements e
    [N/m]. Same values as ``tet4_stiffness``; the transposed layout keeps every operation
    on contiguous length-m arrays, which is what makes re-assembly fast.
    """
    pt = np.ascontiguousarray(points.T)  # (3, n)
    x0 = pt[:, cells[:, 0]]
    e1 = pt[:, cells[:, 1]] - x0
    e2 = pt[:, cells[:, 2]] - x0
    e3 = pt[:, cells[:, 3]] - x0
    c1 = np.cross(e2, e3, axis=0)
    # e1 . c1 in the order einsum("im,im->m") takes here (x + z, then + y), written out
    # so that the compiled kernel can repeat it bit for bit
    det = (e1[0] * c1[0] + e1[2] * c1[2]) + e1[1] * c1[1]
    if check:
        _check_volumes(det / 6.0)
    # sqrt(V) * grad N_a, V = det / 6, grad N_1 = (e2 x e3) / det, ...
    s = 1.0 / np.sqrt(6.0 * np.abs(det))
    G = np.empty((4, 3, len(det)))
    G[1] = c1 * s
    G[2] = np.cross(e3, e1, axis=0) * s
    G[3] = np.cross(e1, e2, axis=0) * s
    G[0] = -(G[1] + G[2] + G[3])
    lam, mu = material.lame()
    G = G.reshape(12, -1)
    # P = g_ai g_bj for the upper entries; the mu terms g_aj g_bi and g_a.g_b are other
    # upper entries of P (index tables below). Loops run over the 78 entries, each a
    # contiguous length-m operation (cache friendly), never over elements.
    m = G.shape[1]
    P = np.empty((78, m))
    for k in range(78):
        np.multiply(G[TET4_UPPER_ROWS[k]], G[TET4_UPPER_COLS[k]], out=P[k])
    K = P * lam
    tmp = np.empty(m)
    for k in range(78):
        np.multiply(P[_SWAP[k]], mu, out=tmp)
        K[k] += tmp
    for k, (d0, d1, d2) in zip(_DIAG, _DOT, strict=True):
        np.add(P[d0], P[d1], out=tmp)
        tmp += P[d2]
        tmp *= mu
        K[k] += tmp
    return K


def tet4_stiffness_upper_compiled(
    points: np.ndarray, cells: np.ndarray, material: Material, check: bool = True
) -> np.ndarray:
    """``tet4_stiffness_upper`` by one compiled element-parallel pass (``fem.kernels.
    linear_tet_upper``: the same operations, the same bits, for any thread count), the
    NumPy function without Numba. The NumPy path makes ~8 passes over (78, m) arrays;
    this one writes the entries once."""
    lam, mu = material.lame()
    out = kernels.linear_tet_upper(points, cells, lam, mu, TET4_UPPER_ROWS,
                                   TET4_UPPER_COLS, _SWAP, _DOTS)
    if out is None:  # pragma: no cover - without Numba
        return tet4_stiffness_upper(points, cells, material, check)
    K, det = out
    if check:
        _check_volumes(det / 6.0)
    return K


def _upper_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r, c = TET4_UPPER_ROWS, TET4_UPPER_COLS
    slot = {(int(x), int(y)): k for k, (x, y) in enumerate(zip(r, c, strict=True))}

    def upper(x: int, y: int) -> int:
        return slot[(min(x, y), max(x, y))]

    a, i, b, j = r // 3, r % 3, c // 3, c % 3
    swap = np.array([upper(3 * a[k] + j[k], 3 * b[k] + i[k]) for k in range(78)])
    diag = np.flatnonzero(i == j)
    dot = np.array([[upper(3 * a[k] + q, 3 * b[k] + q) for q in range(3)] for k in diag])
    return swap, diag, dot


_SWAP, _DIAG, _DOT = _upper_tables()
_DOTS = np.full((78, 3), -1, dtype=np.int64)  # the compiled kernel's form of _DIAG, _DOT
_DOTS[_DIAG] = _DOT


def _check_volumes(vol: np.ndarray) -> None:
    bad = np.flatnonzero(~(vol > 0.0))
    if bad.size:
        e = int(bad[0])
        raise RunFailure(
            f"element {e} has non-positive volume {vol[e]:.3e} m^3 "
            f"({bad.size} inverted or degenerate elements)"
        )
