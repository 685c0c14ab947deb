"""Figures of a run (matplotlib, headless): 3D state views, z = 0 sections, force history.

The 3D view is an orthographic projection drawn as a 2D polygon collection (back faces
culled, painter's order, Lambert shading), which is much faster than mplot3d for the
~10^4 surface triangles of a body and looks the same.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

__all__ = ["plot_state", "plot_section", "plot_force", "section_polygons"]


def _view_basis(elev: float, azim: float) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer."""
    e, a = np.radians(elev), np.radians(azim)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    up0 = np.array([0.0, 0.0, 1.0]) if abs(toward[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up0, toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return np.vstack([right, up, toward])


def _fit_limits(ax, polys: np.ndarray, margin: float) -> None:
    """Equal-aspect axis limits around polygons ``(k, v, 2)``, padded by ``margin`` of the span."""
    allp = polys.reshape(-1, 2)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = margin * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")


def _surface_polys(points: np.ndarray, tris: np.ndarray, basis: np.ndarray,
                   rgb: np.ndarray | tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Visible triangles in screen coordinates, their depth and shaded colour."""
    p = points[tris]  # (k, 3, 3)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-300
    facing = n @ basis[2]
    vis = facing > 0
    scr = p[vis] @ basis[:2].T  # (v, 3, 2)
    depth = (p[vis] @ basis[2]).mean(axis=1)
    light = 0.35 + 0.65 * facing[vis]
    base = np.asarray(rgb, dtype=float)
    base = base[vis] if base.ndim == 2 else np.broadcast_to(base, (vis.sum(), 3))
    col = np.clip(base * light[:, None], 0, 1)
    return scr, depth, col


def plot_state(path: Path, target_points: np.ndarray, target_tris: np.ndarray,
               source_points: np.ndarray, source_tris: np.ndarray,
               contact: np.ndarray | None = None, title: str = "",
               elev: float = 20.0, azim: float = -70.0) -> None:
    """Both bodies' surfaces with their mesh edges; source faces in contact in red.

    Args:
        target_tris, source_tris: Corner triangles ``(k, 3)``.
        contact: Source nodes in contact ``(n,)`` bool, optional.
    """
    basis = _view_basis(elev, azim)
    src_rgb = np.tile([0.95, 0.62, 0.3], (len(source_tris), 1))
    if contact is not None:
        src_rgb[contact[source_tris].all(axis=1)] = [0.85, 0.1, 0.1]
    s1, d1, c1 = _surface_polys(target_points, target_tris, basis, (0.7, 0.72, 0.78))
    s2, d2, c2 = _surface_polys(source_points, source_tris, basis, src_rgb)
    scr = np.concatenate([s1, s2])
    depth = np.concatenate([d1, d2])
    col = np.concatenate([c1, c2])
    order = np.argsort(depth)
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    ax.add_collection(PolyCollection(scr[order], facecolors=col[order], edgecolors="k",
                                     linewidths=0.12))
    _fit_limits(ax, scr, 0.04)
    ax.axis("off")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def section_polygons(points: np.ndarray, tets: np.ndarray, z0: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Cut tetrahedra ``(m, 4)`` by the plane z = z0.

    Returns:
        polys: ``(c, 4, 2)`` (x, y) vertices of each cut polygon (triangles repeat a vertex).
        cut: ``(c,)`` indices of the cut tetrahedra.
    """
    z = points[tets, 2] - z0  # (m, 4)
    cut = np.flatnonzero((z.min(axis=1) < 0) & (z.max(axis=1) > 0))
    if cut.size == 0:
        return np.zeros((0, 4, 2)), cut
    edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    pa = points[tets[cut][:, edges[:, 0]]]  # (c, 6, 3)
    pb = points[tets[cut][:, edges[:, 1]]]
    za, zb = z[cut][:, edges[:, 0]], z[cut][:, edges[:, 1]]
    crosses = (za * zb) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(crosses, za / (za - zb), 0.0)
    q = pa[..., :2] + s[..., None] * (pb[..., :2] - pa[..., :2])  # (c, 6, 2)
    cnt = crosses.sum(axis=1, keepdims=True)
    centre = (q * crosses[..., None]).sum(axis=1) / cnt
    ang = np.arctan2(q[..., 1] - centre[:, None, 1], q[..., 0] - centre[:, None, 0])
    ang = np.where(crosses, ang, np.inf)
    order = np.argsort(ang, axis=1)[:, :4]
    poly = np.take_along_axis(q, order[..., None], axis=1)
    tri = cnt[:, 0] == 3
    poly[tri, 3] = poly[tri, 2]
    return poly, cut


def plot_section(path: Path, source_points: np.ndarray, source_tets: np.ndarray,
                 values: np.ndarray, target_points: np.ndarray | None = None,
                 target_tets: np.ndarray | None = None, title: str = "",
                 vmax: float | None = None, value_label: str = "von Mises [MPa]") -> None:
    """The source's mesh cut by z = 0, cells coloured by ``values`` ``(m,)`` [Pa]."""
    fig, ax = plt.subplots(figsize=(7, 5.5), dpi=110)
    if target_points is not None and target_tets is not None:
        tp, _ = section_polygons(target_points, target_tets)
        ax.add_collection(PolyCollection(tp, facecolors=(0.88, 0.88, 0.9),
                                         edgecolors=(0.6, 0.6, 0.65), linewidths=0.15))
    sp, cut = section_polygons(source_points, source_tets)
    vals = values[cut] / 1e6
    top = vmax / 1e6 if vmax else (float(np.percentile(vals, 99)) if vals.size else 1.0)
    pc = PolyCollection(sp, array=vals, cmap="viridis", edgecolors=(0.1, 0.1, 0.1, 0.6),
                        linewidths=0.25)
    pc.set_clim(0, max(top, 1e-12))
    ax.add_collection(pc)
    fig.colorbar(pc, ax=ax, shrink=0.8, label=value_label)
    if sp.size:
        _fit_limits(ax, sp, 0.15)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_force(path: Path, time: np.ndarray, force: np.ndarray, contact_nodes: np.ndarray,
               title: str = "Contact force on the source") -> None:
    """Contact force magnitude and components [N] and contact-node count vs time [s]."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    mag = np.linalg.norm(force, axis=1) if len(force) else np.zeros(0)
    ax.plot(time, mag, "k-o", ms=3, label="|F|")
    for i, c in enumerate("xyz"):
        if len(force) and np.abs(force[:, i]).max() > 1e-3 * max(mag.max(), 1e-300):
            ax.plot(time, force[:, i], "--", label=f"F{c}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(time, contact_nodes, color="tab:blue", alpha=0.5, lw=1)
    ax2.set_ylabel("contact nodes", color="tab:blue")
    ax.legend(loc="upper left")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
