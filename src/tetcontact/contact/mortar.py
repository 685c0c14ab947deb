"""Dual mortar integrals between a slave and a master surface (segment-to-segment).

For every slave facet (its corner triangle: tri3, or the corners of a tri6) and every
master facet that faces it, the master facet's corners are projected orthogonally onto
the slave facet's plane, the projected triangle is clipped against the slave triangle
(Sutherland-Hodgman, both convex), the clipped polygon is cut into a fan of triangles and
each is integrated with the 6-point degree-4 rule. On flat facets this is exact: the
integrands are polynomials of degree <= 3 in the plane coordinates (a linear dual
function times a linear or quadratic shape function of an affinely mapped triangle).

Multipliers live on the slave facets' corner nodes (tet10 too: the linear multiplier
space on quadratic facets, as CalculiX's LINMORTAR). The dual basis of a triangle is

    psi_j = 3 N_j - N_k - N_l = 4 N_j - 1    (j, k, l the three corners),

biorthogonal to the linear shapes on the whole facet: ``int psi_j N_k = delta_jk int N_k``
(with ``int N_j N_j = A/6``, ``int N_j N_k = A/12``). (``3 N_j - 1`` is the dual basis of a
two-node segment; on a triangle it is not biorthogonal.)

The integrals, per multiplier node j (a slave corner), over the overlap with the master:

    D_jk = sum_seg int_seg psi_j N_k^slave    (k: slave facet nodes, tri3 or tri6)
    M_jk = sum_seg int_seg psi_j N_k^master   (k: master facet nodes, tri3 or tri6)
    d_j  = sum_k D_jk = sum_seg int_seg psi_j   [m^2]

For tri3 slave facets D is used lumped, ``D = diag(d)``: it is diagonal on every slave
facet that the master covers entirely (biorthogonality), and its row sums are kept
exactly on partly covered facets too, so ``sum_k M_jk = d_j`` holds on any overlap (the
master's shapes are a partition of unity): a common translation of both bodies does not
change a weighted gap, and the contact forces on slave and master sum to zero.
For tri6 slave facets D is taken against the quadratic shapes in the hierarchical
basis of the facet (corner functions L_j, the linear hats, and the mid-edge bubbles
``4 L_a L_b``; a displacement ``u`` has corner values ``u_j`` and bubble values
``u_m - (u_a + u_b) / 2``): ``int psi_j L_l = delta_jl int L_l`` on a fully covered facet
(biorthogonality), so the corner block is lumped as for tri3 (``d_j = int_seg psi_j``)
and the bubble columns ``B_jm = int_seg psi_j 4 L_a L_b`` are kept. ``D_full`` is that
matrix in the nodal basis (corner l: ``d_j delta_jl - sum_{m at l} B_jm / 2``; mid-edge m:
``B_jm``): on a fully covered facet it equals ``int psi_j N_k`` of the tri6 shapes
(corner 2A/15, other corners -A/15, mid-edge nodes A/5 and -A/15 opposite); its row
sums are d_j. In the hierarchical basis no row holds another multiplier node's corner,
which is what lets the stepper eliminate the constraints.

The weighted gap of multiplier node j (positive open, ``n_j`` the slave's outward nodal
normal, the normalised area-weighted mean of the normals of its slave facets that
overlap the master):

    g_j = n_j . (sum_k M_jk x_k^master - sum_k D_jk x_k^slave)   [m^3]

Candidate pairs: a KD-tree over the facet centroids of each side
(``cKDTree.sparse_distance_matrix``: centroid distance below the sum of the two facet
radii plus ``search_distance``), then the centroids' distance in the slave facet's plane
below the sum of the radii (farther apart the projected triangles cannot meet: only
pairs that cannot overlap are dropped), then facing normals (``n_s . n_m < -0.5``,
:data:`FACING_COS`: within 60 degrees of anti-parallel) and master corners whose signed
distances from the slave facet's plane span a range that meets
``[-search_distance, search_distance]``. The clipping and the integration run in one
Numba kernel over the candidate pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from tetcontact.elements import TRI_DEGREE4, Element, element_for_faces

__all__ = ["FACING_COS", "MortarCoupling", "mortar_coupling", "candidate_pairs", "weighted_gap",
           "facet_frames"]

# a master facet is integrated with a slave facet only if their normals make an angle
# above 120 degrees (facing within 60 degrees): a facet seen nearly edge-on (a side face
# of a block beside the contact face) projects to a sliver whose shapes are ill-posed
FACING_COS = 0.5

# a clipped polygon below this fraction of its slave facet's area is dropped
_AREA_EPS = 1e-12


@dataclass(frozen=True)
class MortarCoupling:
    """The mortar integrals of one slave/master surface pair at one configuration.

    Attributes:
        nodes: Slave multiplier nodes (corners of slave facets with a positive overlap)
            ``shape=(s,)`` int64, sorted, slave-body numbering.
        d: ``d_j = sum_k D_jk`` ``shape=(s,)`` [m^2] (the lumped, diagonal D).
        D_full: ``shape=(s, n_slave)`` CSR [m^2]: D against the slave facet's own shapes
            (tri3: ``diag(d)`` at ``nodes``; tri6: the lumped hierarchical D in the nodal
            basis, module text).
        D_hier: ``shape=(s, n_slave)`` CSR [m^2]: the same in the hierarchical basis
            (tri6: ``d_j`` at corner j, ``B_jm`` at the mid-edge nodes; tri3: ``D_full``).
        M: ``shape=(s, n_master)`` CSR [m^2]: ``int psi_j N_k^master``.
        normals: Slave outward unit nodal normals at ``nodes`` ``shape=(s, 3)``.
        area: Overlap area [m^2] (sum of the clipped polygons, on the slave planes).
        pairs: Candidate (slave facet, master facet) pairs examined.
        segments: Pairs with a positive overlap.
    """

    nodes: np.ndarray
    d: np.ndarray
    D_full: sp.csr_matrix
    D_hier: sp.csr_matrix
    M: sp.csr_matrix
    normals: np.ndarray
    area: float
    pairs: int
    segments: int


def facet_frames(x: np.ndarray, corners: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per facet: unit normal, in-plane axes e1, e2, centroid ``(k, 3)`` each, and the
    radius (largest centroid-corner distance) ``(k,)`` [m]. ``x (n, 3)`` [m], ``corners
    (k, 3)`` int (counter-clockwise seen from outside)."""
    p = x[corners]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    nrm = c / np.linalg.norm(c, axis=1)[:, None]
    e1 = p[:, 1] - p[:, 0]
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(nrm, e1)
    cen = p.mean(axis=1)
    rad = np.linalg.norm(p - cen[:, None, :], axis=2).max(axis=1)
    return nrm, e1, e2, cen, rad


def candidate_pairs(xs: np.ndarray, slave_corners: np.ndarray, xm: np.ndarray,
                    master_corners: np.ndarray, search_distance: float,
                    frames=None) -> tuple[np.ndarray, np.ndarray]:
    """Candidate (slave facet, master facet) pairs ``(P,)`` int64 each (see the module
    text). ``search_distance`` [m]: the largest normal distance of a pair; ``frames``:
    the slave facets' :func:`facet_frames`, if already computed.

    Each side is first cut to the facets whose nearest facet centroid of the other side
    (one KD-tree query, k = 1) is within reach; the pairs are then drawn among those."""
    ns, _, _, cs, rs = frames if frames is not None else facet_frames(xs, slave_corners)
    nm, _, _, cm, rm = facet_frames(xm, master_corners)
    if not len(cs) or not len(cm):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r = float(rs.max() + rm.max() + search_distance)
    ds, _ = cKDTree(cm).query(cs, k=1, distance_upper_bound=r)
    si = np.flatnonzero(np.isfinite(ds))
    dmn, _ = cKDTree(cs[si] if si.size else cs[:1]).query(cm, k=1, distance_upper_bound=r)
    mi = np.flatnonzero(np.isfinite(dmn)) if si.size else np.zeros(0, np.int64)
    if not si.size or not mi.size:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    dm = cKDTree(cs[si]).sparse_distance_matrix(cKDTree(cm[mi]), r, output_type="ndarray")
    i = si[dm["i"].astype(np.int64)]
    j = mi[dm["j"].astype(np.int64)]
    keep = dm["v"] <= rs[i] + rm[j] + search_distance
    i, j = i[keep], j[keep]
    # in the slave facet's plane the facet lies in the disc of radius rs about its
    # centroid and the master facet's projected corners in the disc rm about its
    # centroid's projection (the projection does not lengthen): centroids farther apart
    # than rs + rm in that plane give an empty clipped polygon, whatever their distance
    d = cm[j] - cs[i]
    inplane = d - np.einsum("ij,ij->i", d, ns[i])[:, None] * ns[i]
    reach = (rs[i] + rm[j]) * (1.0 + 1e-6)
    close = np.einsum("ij,ij->i", inplane, inplane) <= reach * reach
    i, j = i[close], j[close]
    facing = np.einsum("ij,ij->i", ns[i], nm[j]) < -FACING_COS
    i, j = i[facing], j[facing]
    # signed distances of the master corners from the slave plane: their range must
    # meet [-search_distance, search_distance]
    h = np.einsum("pai,pi->pa", xm[master_corners[j]] - cs[i][:, None, :], ns[i])
    near = (h.min(axis=1) <= search_distance) & (h.max(axis=1) >= -search_distance)
    order = np.lexsort((j[near], i[near]))
    return i[near][order], j[near][order]


@numba.njit(cache=True, nogil=True)
def _shapes(L0, L1, L2, mid_edges, out):  # pragma: no cover - compiled
    # the facet's Lagrange shapes at barycentrics (L0, L1, L2): linear without mid-edge
    # nodes; with one on each edge mid_edges[k] (corner pair), the quadratic ones
    if mid_edges.shape[0] == 0:
        out[0] = L0
        out[1] = L1
        out[2] = L2
        return
    L = (L0, L1, L2)
    for a in range(3):
        out[a] = L[a] * (2.0 * L[a] - 1.0)
    for k in range(mid_edges.shape[0]):
        out[3 + k] = 4.0 * L[mid_edges[k, 0]] * L[mid_edges[k, 1]]


@numba.njit(cache=True, nogil=True)
def _bary(px, py, t, inv):  # pragma: no cover - compiled
    # barycentric coordinates of (px, py) in the 2D triangle t (3, 2), inv its inverse map
    dx = px - t[0, 0]
    dy = py - t[0, 1]
    L1 = inv[0, 0] * dx + inv[0, 1] * dy
    L2 = inv[1, 0] * dx + inv[1, 1] * dy
    return 1.0 - L1 - L2, L1, L2


@numba.njit(cache=True, nogil=True)
def _inverse(t, inv):  # pragma: no cover - compiled
    a = t[1, 0] - t[0, 0]
    b = t[2, 0] - t[0, 0]
    c = t[1, 1] - t[0, 1]
    d = t[2, 1] - t[0, 1]
    det = a * d - b * c
    if det == 0.0:
        return 0.0
    inv[0, 0] = d / det
    inv[0, 1] = -b / det
    inv[1, 0] = -c / det
    inv[1, 1] = a / det
    return det


@numba.njit(cache=True, nogil=True)
def _segment_kernel(ps, pm, xs, sc, xm, mc, nrm, e1, e2, qL, qw, smid, mmid,
                    Dloc, Mloc, area):  # pragma: no cover - compiled
    P = ps.size
    ts = np.empty((3, 2))
    tm = np.empty((3, 2))
    invs = np.empty((2, 2))
    invm = np.empty((2, 2))
    poly = np.empty((16, 2))
    nxt = np.empty((16, 2))
    ns = 3 + smid.shape[0]  # slave / master facet nodes: corners, then mid-edge nodes
    nm = 3 + mmid.shape[0]
    Ns = np.empty(ns)
    Nm = np.empty(nm)
    nq = qw.size
    for p in range(P):
        f = ps[p]
        g = pm[p]
        o0 = xs[sc[f, 0], 0]
        o1 = xs[sc[f, 0], 1]
        o2 = xs[sc[f, 0], 2]
        for a in range(3):
            v = sc[f, a]
            d0 = xs[v, 0] - o0
            d1 = xs[v, 1] - o1
            d2 = xs[v, 2] - o2
            ts[a, 0] = d0 * e1[f, 0] + d1 * e1[f, 1] + d2 * e1[f, 2]
            ts[a, 1] = d0 * e2[f, 0] + d1 * e2[f, 1] + d2 * e2[f, 2]
            v = mc[g, a]
            d0 = xm[v, 0] - o0
            d1 = xm[v, 1] - o1
            d2 = xm[v, 2] - o2
            tm[a, 0] = d0 * e1[f, 0] + d1 * e1[f, 1] + d2 * e1[f, 2]
            tm[a, 1] = d0 * e2[f, 0] + d1 * e2[f, 1] + d2 * e2[f, 2]
        dets = _inverse(ts, invs)
        detm = _inverse(tm, invm)
        # a master facet seen edge-on from the slave plane covers nothing
        if dets == 0.0 or abs(detm) <= _AREA_EPS * abs(dets):
            area[p] = 0.0
            continue
        # Sutherland-Hodgman: the projected master triangle clipped by the slave triangle
        # (counter-clockwise in (e1, e2): keep the left side of each edge)
        n = 3
        for a in range(3):
            poly[a, 0] = tm[a, 0]
            poly[a, 1] = tm[a, 1]
        for a in range(3):
            if n == 0:
                break
            ax = ts[a, 0]
            ay = ts[a, 1]
            bx = ts[(a + 1) % 3, 0] - ax
            by = ts[(a + 1) % 3, 1] - ay
            m = 0
            for k in range(n):
                cx = poly[k, 0]
                cy = poly[k, 1]
                qx = poly[(k + 1) % n, 0]
                qy = poly[(k + 1) % n, 1]
                sc_ = bx * (cy - ay) - by * (cx - ax)
                sq = bx * (qy - ay) - by * (qx - ax)
                if sc_ >= 0.0:
                    nxt[m, 0] = cx
                    nxt[m, 1] = cy
                    m += 1
                if (sc_ >= 0.0) != (sq >= 0.0):
                    s = sc_ / (sc_ - sq)
                    nxt[m, 0] = cx + s * (qx - cx)
                    nxt[m, 1] = cy + s * (qy - cy)
                    m += 1
            n = m
            for k in range(n):
                poly[k, 0] = nxt[k, 0]
                poly[k, 1] = nxt[k, 1]
        tot = 0.0
        if n >= 3:
            for k in range(1, n - 1):
                ux = poly[k, 0] - poly[0, 0]
                uy = poly[k, 1] - poly[0, 1]
                wx = poly[k + 1, 0] - poly[0, 0]
                wy = poly[k + 1, 1] - poly[0, 1]
                tri = 0.5 * abs(ux * wy - uy * wx)
                if tri <= 0.0:
                    continue
                tot += tri
                for q in range(nq):
                    px = poly[0, 0] + qL[q, 1] * ux + qL[q, 2] * wx
                    py = poly[0, 1] + qL[q, 1] * uy + qL[q, 2] * wy
                    w = qw[q] * tri
                    s0, s1, s2 = _bary(px, py, ts, invs)
                    m0, m1, m2 = _bary(px, py, tm, invm)
                    _shapes(s0, s1, s2, smid, Ns)
                    _shapes(m0, m1, m2, mmid, Nm)
                    psi0 = w * (4.0 * s0 - 1.0)
                    psi1 = w * (4.0 * s1 - 1.0)
                    psi2 = w * (4.0 * s2 - 1.0)
                    for k2 in range(ns):
                        Dloc[p, 0, k2] += psi0 * Ns[k2]
                        Dloc[p, 1, k2] += psi1 * Ns[k2]
                        Dloc[p, 2, k2] += psi2 * Ns[k2]
                    for k2 in range(nm):
                        Mloc[p, 0, k2] += psi0 * Nm[k2]
                        Mloc[p, 1, k2] += psi1 * Nm[k2]
                        Mloc[p, 2, k2] += psi2 * Nm[k2]
        if tot <= _AREA_EPS * 0.5 * abs(dets):
            tot = 0.0
            for a in range(3):
                for k2 in range(ns):
                    Dloc[p, a, k2] = 0.0
                for k2 in range(nm):
                    Mloc[p, a, k2] = 0.0
        area[p] = tot


def _rule() -> tuple[np.ndarray, np.ndarray]:
    xi = TRI_DEGREE4.points
    L = np.column_stack([1.0 - xi[:, 0] - xi[:, 1], xi[:, 0], xi[:, 1]])
    w = TRI_DEGREE4.weights / TRI_DEGREE4.weights.sum()
    return np.ascontiguousarray(L), np.ascontiguousarray(w)


_QL, _QW = _rule()


def _mid_edges(fac: Element) -> np.ndarray:
    """The corner pairs of a facet element's mid-edge nodes ``(k, 2) int64`` (mid-edge
    node ``n_corners + i`` on edge ``i``; ``(0, 2)`` for a facet without them)."""
    return np.ascontiguousarray(fac.edges[:fac.edge_nodes.size], dtype=np.int64)


def _lumped_hierarchical(Dloc: np.ndarray, fac: Element) -> np.ndarray:
    """``int psi_a N_k`` per segment ``(S, 3, n_nodes)`` of facets ``fac`` with mid-edge
    nodes -> the same with the corner block lumped in the hierarchical basis (module
    text): ``e_a = sum_k Dloc[a, k]`` on the diagonal, mid-edge columns unchanged, corner
    column l less half the mid-edge columns of the edges at l. Equal to the input on a
    fully covered facet."""
    nc = fac.n_corners
    e = Dloc.sum(axis=2)  # (S, 3): int_seg psi_a
    out = Dloc.copy()
    out[:, :, :nc] = 0.0
    out[:, np.arange(nc), np.arange(nc)] = e
    mids = Dloc[:, :, fac.edge_nodes]
    for corner in range(nc):  # a triangle's corner: the two edges at it, summed in order
        at = np.flatnonzero((_mid_edges(fac) == corner).any(axis=1))
        out[:, :, corner] -= 0.5 * (mids[:, :, at[0]] + mids[:, :, at[1]])
    return out


def mortar_coupling(xs: np.ndarray, slave_faces: np.ndarray, xm: np.ndarray,
                    master_faces: np.ndarray, search_distance: float) -> MortarCoupling:
    """The mortar integrals of slave facets ``slave_faces`` against master facets.

    Args:
        xs: Slave body's current node positions ``(n_s, 3)`` [m].
        slave_faces: Slave facets ``(k_s, 3)`` (tri3) or ``(k_s, 6)`` (tri6), outward
            (counter-clockwise seen from outside the slave body).
        xm: Master body's current node positions ``(n_m, 3)`` [m].
        master_faces: Master facets ``(k_m, 3)`` or ``(k_m, 6)``, outward of the master.
        search_distance: Largest normal distance [m] between a slave facet and a master
            facet that are integrated together (a pair farther apart cannot come into
            contact within the current solve).

    Returns:
        :class:`MortarCoupling` (the module text defines every entry).
    """
    sfac = element_for_faces(slave_faces, "mortar slave facets")
    mfac = element_for_faces(master_faces, "mortar master facets")
    slave_faces = np.ascontiguousarray(slave_faces, dtype=np.int64)
    master_faces = np.ascontiguousarray(master_faces, dtype=np.int64)
    sc = np.ascontiguousarray(slave_faces[:, :3])
    mc = np.ascontiguousarray(master_faces[:, :3])
    xs = np.ascontiguousarray(xs, dtype=np.float64)
    xm = np.ascontiguousarray(xm, dtype=np.float64)
    frames = facet_frames(xs, sc)
    nrm, e1, e2, _, _ = frames
    ps, pm = candidate_pairs(xs, sc, xm, mc, float(search_distance), frames)
    P = ps.size
    ns_loc, nm_loc = sfac.n_nodes, mfac.n_nodes
    Dloc = np.zeros((P, 3, ns_loc))
    Mloc = np.zeros((P, 3, nm_loc))
    area = np.zeros(P)
    if P:
        _segment_kernel(ps, pm, xs, sc, xm, mc, nrm, e1, e2, _QL, _QW, _mid_edges(sfac),
                        _mid_edges(mfac), Dloc, Mloc, area)
    hit = area > 0.0
    ps, pm = ps[hit], pm[hit]
    Dloc, Mloc = Dloc[hit], Mloc[hit]
    seg_area = area[hit]
    # multiplier nodes: corners of slave facets with an overlap
    rows_g = sc[ps]  # (S, 3)
    nodes, inv = np.unique(rows_g.ravel(), return_inverse=True)
    rows = inv.reshape(-1, 3)
    s = nodes.size
    # nodal normals: area-weighted mean of the overlapping facets' normals
    fac, first = np.unique(ps, return_index=True)
    fa = 0.5 * np.linalg.norm(np.cross(xs[sc[fac, 1]] - xs[sc[fac, 0]],
                                       xs[sc[fac, 2]] - xs[sc[fac, 0]]), axis=1)
    nsum = np.zeros((s, 3))
    np.add.at(nsum, rows[first].ravel(), np.repeat(fa[:, None] * nrm[fac], 3, axis=0))
    normals = nsum / np.linalg.norm(nsum, axis=1)[:, None] if s else nsum
    n_s, n_m = len(xs), len(xm)
    r = np.repeat(rows, ns_loc, axis=1).ravel()
    cols = np.tile(slave_faces[ps], (1, 3)).ravel()
    d = np.zeros(s)
    np.add.at(d, rows.ravel(), Dloc.sum(axis=2).ravel())
    lumped = sp.csr_matrix((d, (np.arange(s), nodes)), shape=(s, n_s))
    if sfac.edge_nodes.size:  # the hierarchical basis of the facet's mid-edge nodes
        D_full = sp.csr_matrix((_lumped_hierarchical(Dloc, sfac).ravel(), (r, cols)),
                               shape=(s, n_s))
        bub = Dloc.copy()
        bub[:, :, :sfac.n_corners] = 0.0
        D_hier = (lumped + sp.csr_matrix((bub.ravel(), (r, cols)), shape=(s, n_s))).tocsr()
        D_hier.eliminate_zeros()
    else:
        D_full = D_hier = lumped
    r = np.repeat(rows, nm_loc, axis=1).ravel()
    M = sp.csr_matrix((Mloc.ravel(), (r, np.tile(master_faces[pm], (1, 3)).ravel())),
                      shape=(s, n_m))
    return MortarCoupling(nodes=nodes, d=d, D_full=D_full, D_hier=D_hier, M=M,
                          normals=normals,
                          area=float(seg_area.sum()), pairs=int(P), segments=int(hit.sum()))


def weighted_gap(c: MortarCoupling, xs: np.ndarray, xm: np.ndarray) -> np.ndarray:
    """Weighted gaps ``g_j = n_j . (M x^master - D x^slave)_j`` ``(s,)`` [m^3], positive
    open; ``xs (n_s, 3)``, ``xm (n_m, 3)`` [m]. Divided by ``c.d`` it is a length."""
    return np.einsum("ij,ij->i", c.normals, c.M @ xm - c.D_full @ xs)
