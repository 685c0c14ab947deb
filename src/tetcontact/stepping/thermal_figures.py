"""The figures of a thermal run (``run.thermal``), drawn when the run completes, beside
the mechanics' own: ``figures/heat_flow.png`` (every heat column of history.csv against
time) and, per snapshot, ``figures/temperature_tTTT.png`` (``io.figures.
temperature_figure``: the scene and the section coloured by temperature [K], read from
the snapshot VTUs, so a resumed run's earlier snapshots are drawn too).

One colour range over the snapshots: from the smallest to the largest temperature of
the deformable bodies and the rigid bodies' fixed temperatures. The section plane is
that of the run's section figures (summary.json ``figures.section``), else
``[output] section``, else the plane through the deformable bodies' centroid containing
z (normal x)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tetcontact.io.results import ResultWriter, snapshot_label, source_vtu_name
from tetcontact.io.section import SectionPlane
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["draw_thermal_figures", "read_temperature_bodies"]


def read_temperature_bodies(out, step: int, thermal: dict[str, TetMesh],
                            series: dict[str, tuple[TetMesh, float]],
                            static: dict[str, tuple[TetMesh, float]],
                            files=source_vtu_name) -> list[tuple]:
    """The bodies of ``io.figures.temperature_figure`` at ``step`` from the VTUs in
    ``out``: each thermal body deformed (points + displacement) with its ``temperature``
    (``files(step, body)``: its file of a step, a ``.pvtu`` of pieces in a distributed
    run, read back whole); each rigid body at its fixed temperature, moved by its series
    (``series``: a moving rigid body written per step, whole) or at rest (``static``)."""
    import meshio.vtu

    from tetcontact.io.read_results import read_vtu

    bodies = []
    for name, mesh in thermal.items():
        m = read_vtu(out / files(step, name))
        x = np.asarray(m.points, float) + np.asarray(m.point_data["displacement"], float)
        bodies.append((name, x, boundary_faces(mesh)[:, :3], mesh.cells[:, :4],
                       np.asarray(m.point_data["temperature"], float)))
    for name, (mesh, t) in series.items():
        m = meshio.vtu.read(str(out / source_vtu_name(step, name)))
        x = np.asarray(m.points, float) + np.asarray(m.point_data["displacement"], float)
        bodies.append((name, x, boundary_faces(mesh)[:, :3], mesh.cells[:, :4], t))
    for name, (mesh, t) in static.items():
        bodies.append((name, mesh.points, boundary_faces(mesh)[:, :3], mesh.cells[:, :4], t))
    return bodies


def draw_thermal_figures(writer: ResultWriter, thermal: dict[str, TetMesh],
                         series: dict[str, tuple[TetMesh, float]],
                         static: dict[str, tuple[TetMesh, float]],
                         columns: Sequence[str], rows: list, snapshots: dict[int, float],
                         section: dict | tuple | None) -> dict[str, Any]:
    """Draw the heat-flow history and every snapshot's temperature figure.

    Args:
        thermal: The deformable bodies' meshes by name. series, static: The rigid bodies
            ``(mesh, temperature [K])`` written per step and once.
        columns: The heat columns, the last of each history row.
        rows: The committed history rows (time at index 1).
        snapshots: ``{step: time [s]}``.
        section: The section figures' plane (``{"point", "normal"}``), ``[output]
            section`` ``(point, normal)``, or None.

    Returns:
        What summary.json's ``figures`` adds: ``heat_flow``, ``temperature`` (per
        snapshot label) and ``temperature_range`` [K].
    """
    from tetcontact.io.figures import plot_heat_flow, plot_temperature

    out: dict[str, Any] = {}
    if rows:
        t = np.r_[0.0, [float(r[1]) for r in rows]]
        k = len(columns)
        data = {c: np.r_[0.0, [float(r[len(r) - k + i]) for r in rows]]
                for i, c in enumerate(columns)}
        writer.write_figure("heat_flow.png", lambda p: plot_heat_flow(p, t, data))
        out["heat_flow"] = "figures/heat_flow.png"
    states = [(t, read_temperature_bodies(writer.out, k, thermal, series, static,
                                          lambda j, b: writer.step_file(b, j)))
              for k, t in sorted(snapshots.items())]
    if not states:
        return out
    values = [np.ravel(b[4]) for _, bodies in states for b in bodies]
    t_range = (min(float(v.min()) for v in values), max(float(v.max()) for v in values))
    if isinstance(section, dict):
        plane = SectionPlane.from_point_normal(section["point"], section["normal"])
    elif section is not None:
        plane = SectionPlane.from_point_normal(*section)
    else:
        centre = np.vstack([b[1] for b in states[-1][1] if b[0] in thermal]).mean(axis=0)
        plane = SectionPlane.from_point_normal(centre, (1.0, 0.0, 0.0))
    files = {}
    for t, bodies in states:
        label = snapshot_label(t)
        writer.write_figure(f"temperature_{label}.png", lambda p, b=bodies, t=t: plot_temperature(
            p, b, plane, title=f"t = {t:g} s", t_range=t_range))
        files[label] = f"figures/temperature_{label}.png"
    return {**out, "temperature": files, "temperature_range": list(t_range)}
