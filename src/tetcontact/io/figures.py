"""Figures of a run (matplotlib, headless): 3D state views, sections, force history.

The 3D view is an orthographic projection drawn as a 2D polygon collection (back faces
culled, painter's order, Lambert shading), which is much faster than mplot3d for the
~10^4 surface triangles of a body and looks the same. Screen units are metres, so a
scale bar gives lengths.

State figure: the scene (both bodies, source coloured by von Mises) and the source seen
from the target's side (target left out) coloured by contact pressure, so the contact
zone is visible. Section figure: both bodies cut by a :class:`SectionPlane`, the source's
cells coloured by von Mises. Colour ranges are passed in (``vm_range``, ``p_range``) so
that every snapshot of a run shares them (docs/scenario.md, "Figures").
"""

from __future__ import annotations

from pathlib import Path

# matplotlib.figure.Figure without pyplot: no global figure state (and no backend
# choice: Figure.savefig renders with Agg), so figures may be drawn in a background
# thread (stepping/snapshots.py)
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from tetcontact.io.section import SectionPlane, cut_tets

__all__ = ["plot_state", "plot_section", "force_figure", "plot_force", "section_polygons",
           "nodal_average",
           "draw_snapshot_files", "temperature_figure", "plot_temperature",
           "heat_flow_figure", "plot_heat_flow"]

_TARGET_RGB = (0.7, 0.72, 0.78)
_FREE_RGB = (0.86, 0.86, 0.88)


def nodal_average(cells: np.ndarray, values: np.ndarray, n_points: int) -> np.ndarray:
    """Mean of the cell values ``(m,)`` over the cells ``(m, k)`` at each node ``(n,)``."""
    c = cells[:, :4].ravel()
    s = np.bincount(c, np.repeat(values, 4), minlength=n_points)
    cnt = np.bincount(c, minlength=n_points)
    return np.divide(s, cnt, out=np.zeros(n_points), where=cnt > 0)


def _basis_towards(toward: np.ndarray) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer (unit ``toward``)."""
    toward = np.asarray(toward, dtype=float) / np.linalg.norm(toward)
    up0 = np.array([0.0, 0.0, 1.0]) if abs(toward[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up0, toward)
    right /= np.linalg.norm(right)
    return np.vstack([right, np.cross(toward, right), toward])


def _view_basis(elev: float, azim: float) -> np.ndarray:
    e, a = np.radians(elev), np.radians(azim)
    return _basis_towards(np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]))


def _fit_limits(ax, polys: np.ndarray, margin: float) -> float:
    """Equal-aspect limits around polygons ``(k, v, 2)``; returns the larger span [m]."""
    allp = polys.reshape(-1, 2)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float((hi - lo).max())
    pad = margin * span
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    return span


def _scale_bar(ax, span: float) -> None:
    """A bar of a round length (1, 2 or 5 x 10^k m) near a fifth of ``span`` [m]."""
    if span <= 0:
        return
    raw = span / 5
    mag = 10 ** np.floor(np.log10(raw))
    length = mag * max(m for m in (1, 2, 5) if m * mag <= raw)
    label = f"{length * 1e3:g} mm" if length < 1 else f"{length:g} m"
    ax.add_artist(AnchoredSizeBar(ax.transData, length, label, "lower right", frameon=False,
                                  size_vertical=span / 200, pad=0.3))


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
    light = 0.45 + 0.55 * facing[vis]
    base = np.asarray(rgb, dtype=float)
    base = base[vis] if base.ndim == 2 else np.broadcast_to(base, (vis.sum(), 3))
    col = np.clip(base * light[:, None], 0, 1)
    return scr, depth, col


def _draw_surfaces(ax, bodies: list[tuple[np.ndarray, np.ndarray, np.ndarray | tuple]],
                   basis: np.ndarray, edge_width: float = 0.1) -> None:
    parts = [_surface_polys(p, t, basis, c) for p, t, c in bodies]
    scr = np.concatenate([s for s, _, _ in parts])
    depth = np.concatenate([d for _, d, _ in parts])
    col = np.concatenate([c for _, _, c in parts])
    order = np.argsort(depth, kind="stable")
    ax.add_collection(PolyCollection(scr[order], facecolors=col[order],
                                     edgecolors=(0, 0, 0, 0.35), linewidths=edge_width))
    _scale_bar(ax, _fit_limits(ax, scr, 0.04))
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)


def _range(values: np.ndarray, given: tuple[float, float] | None
           ) -> tuple[float, float, bool]:
    """``(lo, hi, empty)``: the colour range, and whether it is empty (all values equal,
    e.g. zero stress at t = 0): then no colour bar is drawn, the figure says so."""
    if given is not None:
        lo, hi = given
    else:
        lo, hi = 0.0, float(np.nanmax(values)) if values.size else 0.0
    empty = not hi > lo
    return lo, hi if not empty else lo + 1.0, empty


def _note(ax, text: str) -> None:
    ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=9, color="0.25")


def _extend(values: np.ndarray, lo: float, hi: float) -> str:
    """Colour-bar arrows for values outside ``[lo, hi]``."""
    v = values[np.isfinite(values)]
    below, above = bool((v < lo).any()), bool((v > hi).any())
    return {(True, True): "both", (True, False): "min", (False, True): "max"}.get(
        (below, above), "neither")


def _pressure_mappable(lo: float, hi: float) -> ScalarMappable:
    """Sequential red for pressure >= 0; diverging (tension blue, 0 white) when the range
    includes negative values (the paper scheme does not release pulling nodes)."""
    if lo < 0 < hi:
        return ScalarMappable(TwoSlopeNorm(0.0, lo, hi), "RdBu_r")
    return ScalarMappable(Normalize(lo, hi), "Reds")


def plot_state(path: Path, target_points: np.ndarray, target_tris: np.ndarray,
               source_points: np.ndarray, source_tris: np.ndarray,
               contact: np.ndarray | None = None, title: str = "",
               elev: float = 20.0, azim: float = -70.0, *,
               node_von_mises: np.ndarray | None = None,
               pressure: np.ndarray | None = None,
               vm_range: tuple[float, float] | None = None,
               p_range: tuple[float, float] | None = None,
               toward_target: np.ndarray | None = None,
               target_node_von_mises: np.ndarray | None = None,
               names: tuple[str, str] = ("target", "source")) -> None:
    """The scene and the source's contact side.

    Args:
        target_tris, source_tris: Corner triangles ``(k, 3)``.
        contact: Source nodes in contact ``(n,)`` bool, optional.
        node_von_mises: Von Mises stress at the source nodes [Pa] ``(n,)``; colours the
            source in the scene (else a plain colour, contact faces red).
        pressure: Contact pressure at the source nodes [Pa] ``(n,)``; with
            ``toward_target`` adds the second view.
        vm_range, p_range: Colour ranges [Pa] (default 0 to the maximum).
        toward_target: Direction ``(3,)`` from the source to the target: the second view
            looks at the source from there.
        target_node_von_mises: Von Mises stress at the target's nodes [Pa] (a deformable
            "target", the master of a mortar pair): colours the target with the source's
            range (needs ``node_von_mises``); None: the target in grey.
        names: What the titles call the target and the source.
    """
    second = pressure is not None and toward_target is not None
    fig = Figure(figsize=(12.5 if second else 8, 5.4), dpi=110)
    axes = fig.subplots(1, 2 if second else 1, squeeze=False)
    ax = axes[0, 0]
    if node_von_mises is not None:
        lo, hi, vm_empty = _range(node_von_mises, vm_range)
        sm = ScalarMappable(Normalize(lo / 1e6, hi / 1e6), "viridis")
        face_vm = node_von_mises[source_tris].mean(axis=1)
        src_rgb = sm.to_rgba(face_vm / 1e6)[:, :3]
        if not vm_empty:
            fig.colorbar(sm, ax=ax, shrink=0.75, label="von Mises [MPa] (nodal mean)",
                         extend=_extend(face_vm / 1e6, lo / 1e6, hi / 1e6))
    else:
        src_rgb = np.tile([0.95, 0.62, 0.3], (len(source_tris), 1))
        if contact is not None:
            src_rgb[contact[source_tris].all(axis=1)] = [0.85, 0.1, 0.1]
    tgt_rgb, scene = _TARGET_RGB, f"scene, {names[0]} grey"
    if target_node_von_mises is not None and node_von_mises is not None:
        tgt_rgb = sm.to_rgba(target_node_von_mises[target_tris].mean(axis=1) / 1e6)[:, :3]
        scene = f"{names[1]} and {names[0]} by von Mises"
    _draw_surfaces(ax, [(target_points, target_tris, tgt_rgb),
                        (source_points, source_tris, src_rgb)], _view_basis(elev, azim))
    ax.set_title(f"{title}: {scene}" if title else scene)
    if node_von_mises is not None and vm_empty:
        _note(ax, f"von Mises stress {lo / 1e6:g} MPa everywhere")
    if second:
        ax = axes[0, 1]
        lo, hi, p_empty = _range(pressure, p_range)
        sm = _pressure_mappable(lo / 1e6, hi / 1e6)
        face_p = pressure[source_tris].mean(axis=1)
        rgb = sm.to_rgba(face_p / 1e6)[:, :3]
        loaded = (contact[source_tris].any(axis=1) if contact is not None
                  else np.zeros(len(source_tris), bool)) | (face_p != 0)
        rgb[~loaded] = _FREE_RGB
        _draw_surfaces(ax, [(source_points, source_tris, rgb)],
                       _basis_towards(np.asarray(toward_target, dtype=float)), 0.15)
        n_c = int(contact.sum()) if contact is not None else 0
        ax.set_title(f"{names[1]} seen from {names[0]}, {n_c} contact nodes")
        if p_empty or not loaded.any():
            _note(ax, "no contact pressure" if not loaded.any()
                  else f"contact pressure {lo / 1e6:g} MPa everywhere")
        else:
            fig.colorbar(sm, ax=ax, shrink=0.75, label="contact pressure [MPa]",
                         extend=_extend(face_p[loaded] / 1e6, lo / 1e6, hi / 1e6))
    fig.tight_layout()
    fig.savefig(path)


def section_polygons(points: np.ndarray, tets: np.ndarray, z0: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Cut tetrahedra ``(m, 4)`` by the plane z = z0.

    Returns:
        polys: ``(c, 4, 2)`` (x, y) vertices of each cut polygon (triangles repeat a vertex).
        cut: ``(c,)`` indices of the cut tetrahedra.
    """
    return cut_tets(points, tets, SectionPlane.from_point_normal((0.0, 0.0, z0), (0, 0, 1)))


def _axis_label(axis: np.ndarray, name: str, unit: str = "m") -> str:
    k = np.flatnonzero(np.abs(axis) > 1 - 1e-12)
    if k.size == 1:
        return f"{'-' if axis[k[0]] < 0 else ''}{'xyz'[k[0]]} [{unit}]"
    return f"{name} [{unit}], along ({', '.join(f'{c:.3g}' for c in axis)})"


def _label_section_axes(ax, plane: SectionPlane) -> None:
    """Label a section's in-plane axes (drawn in metres) by ``plane.u`` and ``plane.v``;
    in millimetres when the frame is under 1 m across, the scale bars' rule, so that the
    ticks of a small body read 5, 10, 15 rather than overlapping 0.0050, 0.0075, ..."""
    span = max(np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()))
    unit = "mm" if span < 1.0 else "m"
    if unit == "mm":
        mm = FuncFormatter(lambda v, _pos: f"{v * 1e3:.6g}".replace("-", "\N{MINUS SIGN}"))
        ax.xaxis.set_major_formatter(mm)
        ax.yaxis.set_major_formatter(mm)
    ax.set_xlabel(_axis_label(plane.u, "u", unit))
    ax.set_ylabel(_axis_label(plane.v, "v", unit))


def plot_section(path: Path, source_points: np.ndarray, source_tets: np.ndarray,
                 values: np.ndarray, target_points: np.ndarray | None = None,
                 target_tets: np.ndarray | None = None, title: str = "",
                 vmax: float | None = None, value_label: str = "von Mises [MPa]", *,
                 plane: SectionPlane | None = None,
                 vm_range: tuple[float, float] | None = None,
                 target_values: np.ndarray | None = None,
                 source_name: str = "the source") -> bool:
    """Both bodies cut by ``plane`` (default z = 0); source cells coloured by ``values``.

    Args:
        source_tets, target_tets: Corner tetrahedra ``(m, 4)``.
        values: Source cell values ``(m,)`` [Pa] (drawn in MPa).
        vmax: Upper colour limit [Pa] (older form of ``vm_range``).
        plane: The section plane.
        vm_range: Colour range [Pa] (default 0 to the 99th percentile of the cut cells).
        target_values: Target cell values ``(m_t,)`` [Pa] (a deformable target, the
            master of a mortar pair): its cut cells coloured with the source's range;
            None: grey.
        source_name: What the figure calls the source when the plane misses it
            (``'part'``: a body's name).

    Returns:
        Whether the plane cuts the source. When it does not, the figure says so.
    """
    plane = plane or SectionPlane.from_point_normal((0.0, 0.0, 0.0), (0, 0, 1))
    fig = Figure(figsize=(7.5, 5.5), dpi=110)
    ax = fig.subplots()
    tp = np.zeros((0, 4, 2))
    t_cut = np.zeros(0, np.int64)
    if target_points is not None and target_tets is not None:
        tp, t_cut = cut_tets(target_points, target_tets, plane)
        if target_values is None:
            ax.add_collection(PolyCollection(tp, facecolors=(0.85, 0.85, 0.88),
                                             edgecolors=(0.55, 0.55, 0.6), linewidths=0.15))
    sp, cut = cut_tets(source_points, source_tets, plane)
    if sp.size:
        vals = values[cut] / 1e6
        if vm_range is None:
            top = vmax if vmax else float(np.percentile(values[cut], 99))
            vm_range = (0.0, top)
        lo, hi, empty = _range(vals, (vm_range[0] / 1e6, vm_range[1] / 1e6))
        if target_values is not None and tp.size:
            tc = PolyCollection(tp, array=np.asarray(target_values)[t_cut] / 1e6,
                                cmap="viridis", edgecolors=(0.1, 0.1, 0.1, 0.5),
                                linewidths=0.2)
            tc.set_clim(lo, hi)
            ax.add_collection(tc)
        pc = PolyCollection(sp, array=vals, cmap="viridis", edgecolors=(0.1, 0.1, 0.1, 0.5),
                            linewidths=0.2)
        pc.set_clim(lo, hi)
        ax.add_collection(pc)
        if empty:
            _note(ax, f"{value_label.split(' [')[0]} {lo:g} MPa everywhere")
        else:
            fig.colorbar(pc, ax=ax, shrink=0.8, label=value_label,
                         extend=_extend(vals, lo, hi))
        # frame the source and the target near it
        lo_s, hi_s = sp.reshape(-1, 2).min(axis=0), sp.reshape(-1, 2).max(axis=0)
        span = float((hi_s - lo_s).max())
        if tp.size and target_values is not None:  # two deformable bodies: both whole
            frame = np.concatenate([sp.reshape(-1, 2), tp.reshape(-1, 2)])
        elif tp.size:
            c = tp.reshape(-1, 2)
            near = c[(np.abs(c - (lo_s + hi_s) / 2) <= 0.75 * span).all(axis=1)]
            frame = np.concatenate([sp.reshape(-1, 2), near]) if near.size else sp
        else:
            frame = sp
        _fit_limits(ax, np.asarray(frame).reshape(-1, 1, 2), 0.06)
    else:
        if tp.size:
            _fit_limits(ax, tp, 0.06)
        ax.text(0.5, 0.5, f"the section ({plane.describe()})\ndoes not cut {source_name}",
                transform=ax.transAxes, ha="center", va="center", color="tab:red",
                fontsize=12)
    ax.set_aspect("equal")
    _label_section_axes(ax, plane)
    ax.set_title(title or f"section {plane.describe()}")
    fig.tight_layout()
    fig.savefig(path)
    return bool(sp.size)


#: the force components' line colours and styles of a one-pair force figure, none the
#: contact-node line's (a twin axis: the colours alone tell the lines apart)
_COMPONENT_COLOURS = {"x": "tab:red", "y": "tab:green", "z": "tab:orange"}
#: a several-pair figure: one colour per pair, the components told apart by their style
_COMPONENT_STYLES = {"x": "--", "y": "-.", "z": ":"}
_NODES_COLOUR = "tab:blue"


def force_figure(time: np.ndarray, force: np.ndarray | dict[str, np.ndarray],
                 contact_nodes: np.ndarray | dict[str, np.ndarray],
                 title: str = "Contact force on the source") -> Figure:
    """Contact force magnitude and components [N] (left axis) and contact-node count
    (right axis) vs time [s]; the legend names every line (``|F|``, ``Fx`` ...,
    ``contact nodes (right axis)``, each followed by the pair's label with several).

    One pair: |F| black with markers, Fx / Fy / Fz red / green / orange dashed, the
    contact nodes blue, dotted steps. Several pairs: one colour per pair, |F| solid with
    markers, Fx ``--``, Fy ``-.``, Fz ``:``, the contact nodes dotted steps.

    Args:
        time: ``(k,)`` [s].
        force: ``(k, 3)`` [N], or one such array per contact pair ``{label: (k, 3)}``
            (every pair drawn, one colour each, its label in the legend).
        contact_nodes: ``(k,)``, or ``{label: (k,)}`` with the labels of ``force``.
    """
    pairs = force if isinstance(force, dict) else {"": force}
    nodes = contact_nodes if isinstance(contact_nodes, dict) else {"": contact_nodes}
    one = len(pairs) == 1
    fig = Figure(figsize=(7, 4.2), dpi=110)
    ax = fig.subplots()
    ax2 = ax.twinx()
    for j, (label, f) in enumerate(pairs.items()):
        f = np.asarray(f, dtype=float)
        tag = f" {label}" if label else ""
        colour = "k" if one else f"C{j}"
        mag = np.linalg.norm(f, axis=1) if len(f) else np.zeros(0)
        ax.plot(time, mag, "-o", color=colour, ms=3, label=f"|F|{tag}")
        for i, c in enumerate("xyz"):
            if len(f) and np.abs(f[:, i]).max() > 1e-3 * max(mag.max(), 1e-300):
                ax.plot(time, f[:, i], linestyle="--" if one else _COMPONENT_STYLES[c],
                        color=_COMPONENT_COLOURS[c] if one else colour,
                        alpha=1.0 if one else 0.6, label=f"F{c}{tag}")
        # a count: steps (held until the next step's count)
        ax2.plot(time, nodes[label], linestyle=":", drawstyle="steps-post",
                 color=_NODES_COLOUR if one else colour, alpha=0.8, lw=1.5 if one else 1,
                 label=f"contact nodes{tag} (right axis)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.grid(alpha=0.3)
    ax2.set_ylabel("contact nodes", color=_NODES_COLOUR if one else "k")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=None if one else 8)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_force(path: Path, time: np.ndarray, force: np.ndarray | dict[str, np.ndarray],
               contact_nodes: np.ndarray | dict[str, np.ndarray],
               title: str = "Contact force on the source") -> list[str]:
    """Save :func:`force_figure` to ``path``; returns the legend's labels, in order."""
    fig = force_figure(time, force, contact_nodes, title)
    fig.savefig(path)
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def draw_snapshot_files(state_path: Path, section_path: Path, state_args: tuple,
                        state_kw: dict, section_args: tuple, section_kw: dict) -> bool:
    """Draw one snapshot's two figures, each written atomically onto its path:
    ``plot_state(tmp, *state_args, **state_kw)`` and ``plot_section(tmp, *section_args,
    **section_kw)``. Module-level and of picklable arguments, so that a background
    process can run it (stepping/snapshots.py). Returns whether the section cut the
    source."""
    from tetcontact.io.atomic import atomic_write

    atomic_write(state_path, lambda p: plot_state(p, *state_args, **state_kw))
    cut: list[bool] = []
    atomic_write(section_path,
                 lambda p: cut.append(plot_section(p, *section_args, **section_kw)))
    return bool(cut and cut[-1])


# --------------------------------------------------------------------------- thermal runs

_T_CMAP = "inferno"


def temperature_figure(bodies: list[tuple], plane: SectionPlane, title: str = "",
                       t_range: tuple[float, float] | None = None, elev: float = 20.0,
                       azim: float = -70.0) -> tuple[Figure, dict[str, dict[str, np.ndarray]]]:
    """The temperature of a thermal run's snapshot: the scene (every body's surface by its
    facets' mean nodal temperature) and the section by ``plane`` (each cut cell by the
    mean of its corners' temperatures), one colour bar [K].

    Args:
        bodies: ``(name, points (n, 3) [m] deformed, tris (k, 3), tets (m, 4),
            temperature)`` per body: ``temperature`` nodal ``(n,)`` [K], or a number (an
            isothermal rigid body, drawn in the colour of its temperature).
        plane: The section plane (that of the run's section figures).
        t_range: Colour range [K] (default the range of the values drawn).

    Returns:
        The figure and what it draws [K]: ``{"scene": {name: (k,) per facet}, "section":
        {name: (c,) per cut cell, in the order of io.section.cut_tets}}``.
    """
    def mean(T, entities: np.ndarray) -> np.ndarray:  # an isothermal body: its T exactly
        return (np.asarray(T, dtype=float)[entities].mean(axis=1) if np.ndim(T)
                else np.full(len(entities), float(T)))

    cuts = {n: cut_tets(p, tets, plane) for n, p, _, tets, _ in bodies}
    scene = {n: mean(T, tris) for n, _, tris, _, T in bodies}
    section = {n: mean(T, tets[cuts[n][1]]) for n, _, _, tets, T in bodies}
    if t_range is None:
        vals = np.concatenate([*scene.values(), *section.values()])
        t_range = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 0.0)
    lo, hi = t_range
    empty = not hi > lo
    hi = hi if not empty else lo + 1.0
    sm = ScalarMappable(Normalize(lo, hi), _T_CMAP)
    fig = Figure(figsize=(12.5, 5.4), dpi=110)
    ax, ax2 = fig.subplots(1, 2)
    _draw_surfaces(ax, [(p, tris, sm.to_rgba(scene[n])[:, :3]) for n, p, tris, _, _ in bodies],
                   _view_basis(elev, azim))
    ax.set_title(f"{title}: temperature" if title else "temperature")
    drawn = False
    for n, _, _, _, _ in bodies:
        polys, _ = cuts[n]
        if not len(polys):
            continue
        pc = PolyCollection(polys, array=section[n], cmap=_T_CMAP,
                            edgecolors=(0.1, 0.1, 0.1, 0.4), linewidths=0.2)
        pc.set_clim(lo, hi)
        pc.set_gid(f"temperature:{n}")
        ax2.add_collection(pc)
        drawn = True
    if drawn:
        _fit_limits(ax2, np.concatenate([cuts[n][0] for n in cuts if len(cuts[n][0])])
                    .reshape(-1, 1, 2), 0.06)
    else:
        ax2.text(0.5, 0.5, f"the section ({plane.describe()})\ncuts no body",
                 transform=ax2.transAxes, ha="center", va="center", color="tab:red")
    ax2.set_aspect("equal")
    _label_section_axes(ax2, plane)
    ax2.set_title(f"section {plane.describe()}")
    if empty:
        _note(ax, f"temperature {lo:g} K everywhere")
    else:
        values = np.concatenate([*scene.values(), *section.values()])
        fig.colorbar(sm, ax=[ax, ax2], shrink=0.8, label="temperature [K]",
                     extend=_extend(values, lo, hi))
    return fig, {"scene": scene, "section": section}


def plot_temperature(path: Path, bodies: list[tuple], plane: SectionPlane, **kw) -> None:
    """:func:`temperature_figure` saved to ``path``."""
    fig, _ = temperature_figure(bodies, plane, **kw)
    fig.savefig(path)


def heat_flow_figure(time: np.ndarray, columns: dict[str, np.ndarray],
                     title: str = "Heat across the contact pairs") -> Figure:
    """History of a thermal run's heat columns (``PAIR_heat_flow``, ``PAIR_frictional_heat``)
    [W] against time [s], one line each (step 0: no flow)."""
    fig = Figure(figsize=(7, 4.2), dpi=110)
    ax = fig.subplots()
    for name, v in columns.items():
        ax.plot(time, v, "-o", ms=3, label=name)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("heat flow [W]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_heat_flow(path: Path, time: np.ndarray, columns: dict[str, np.ndarray],
                   **kw) -> None:
    """:func:`heat_flow_figure` saved to ``path``."""
    heat_flow_figure(time, columns, **kw).savefig(path)
