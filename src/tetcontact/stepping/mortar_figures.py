"""The snapshot figures of a two-body mortar run (``figures/state_tTTT.png`` and
``figures/section_tTTT.png``), drawn from the snapshot VTUs when the run completes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.io.results import ResultWriter, snapshot_label, source_vtu_name
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["MortarFigures"]


class MortarFigures:
    """The snapshot figures of a mortar run, drawn from the snapshot VTUs in OUT when the
    run completes (so a resumed run's earlier snapshots are drawn too), each through
    ``io.figures.draw_snapshot_files``: the slave in the role of the one-body run's
    source, the master in that of its target, both coloured by von Mises with one range
    (0 to the largest 99.5th percentile over the snapshots and bodies), the slave's
    contact pressure from 0 to the largest 99th percentile of its active nodes. A rigid
    master carries no stress: it is drawn grey, as the one-body run's target, where it is
    at the snapshot (a moving one: its points plus its ``displacement``, v t, from its
    VTU of that step; a fixed one: its mesh).

    The section plane (unless ``[output] section`` gives one): through the centroid of the
    slave's active nodes (else of the slave) of the last snapshot with contact (else the
    last), containing the direction from the slave's centroid to the master's
    (``io.section.plane_containing``); the second view of the state figure looks at the
    slave along that direction.

    Args:
        meshes: Every body's mesh by name.
        slave, master: The pair's bodies.
        deformable: The deformable bodies' names (their snapshot VTUs are read).
        section: ``[output] section`` (point, normal) or None.
        moving: The rigid bodies written as a VTU series (those that translate).
    """

    def __init__(self, meshes: dict[str, TetMesh], slave: str, master: str,
                 deformable: tuple[str, ...], section: tuple | None,
                 moving: tuple[str, ...] = ()):
        self.meshes, self.slave, self.master = meshes, slave, master
        self.deformable, self.section = tuple(deformable), section
        self.moving = tuple(moving)
        self.surface = {n: boundary_faces(m)[:, :3] for n, m in meshes.items()}

    def read(self, out: Path, step: int, files=source_vtu_name
             ) -> dict[str, dict[str, np.ndarray]]:
        """The slave's and the master's state at ``step`` from its VTUs in ``out``:
        ``points (n, 3)`` [m] deformed, ``von_mises (m,)`` [Pa], ``pressure (n,)`` [Pa].
        ``files(step, body)``: a body's file of a step (``ResultWriter.step_file``'s
        order of arguments reversed; ``.pvtu`` in a distributed run)."""
        from tetcontact.io.read_results import read_vtu

        states = {}
        for n in (self.slave, self.master):
            if n not in self.deformable:  # a rigid master: no stress, no pressure
                m = self.meshes[n]
                points = m.points
                if n in self.moving:  # where its VTU of the step places it
                    v = read_vtu(out / source_vtu_name(step, n))  # written whole
                    points = (np.asarray(v.points, dtype=float)
                              + np.asarray(v.point_data["displacement"], dtype=float))
                states[n] = {"points": points, "von_mises": np.zeros(m.n_cells),
                             "pressure": np.zeros(m.n_points)}
                continue
            # a distributed run's pieces put back together (read_vtu of its .pvtu)
            m = read_vtu(out / files(step, n))
            # the VTU's points are the reference coordinates: the figures show the
            # deformed bodies
            states[n] = {"points": np.asarray(m.points, dtype=float)
                         + np.asarray(m.point_data["displacement"], dtype=float),
                         "von_mises": np.asarray(m.cell_data["von_mises"][0], dtype=float),
                         "pressure": np.asarray(m.point_data["contact_pressure"], float)}
        return states

    def draw(self, writer: ResultWriter, snapshots: dict[int, float]) -> dict[str, Any]:
        """Draw every snapshot's two figures; returns what summary.json records."""
        from tetcontact.io.figures import draw_snapshot_files, nodal_average
        from tetcontact.io.section import SectionPlane, plane_containing

        sl, ma = self.slave, self.master
        states = [(k, t, self.read(writer.out, k, lambda j, b: writer.step_file(b, j)))
                  for k, t in sorted(snapshots.items())]
        if not states:
            return {}
        stressed = [n for n in (sl, ma) if n in self.deformable]
        vm_top = max(float(np.percentile(s[n]["von_mises"], 99.5))
                     for _, _, s in states for n in stressed)
        p_top = max([float(np.percentile(p[p > 0], 99.0)) for _, _, s in states
                     for p in [s[sl]["pressure"]] if (p > 0).any()] or [0.0])
        contact = [s for s in states if (s[2][sl]["pressure"] > 0).any()]
        _, _, last = (contact or states)[-1]
        xs, xm = last[sl]["points"], last[ma]["points"]
        toward = xm.mean(axis=0) - xs.mean(axis=0)
        toward = toward / np.linalg.norm(toward) if np.linalg.norm(toward) > 0 else \
            np.array([1.0, 0.0, 0.0])
        on = last[sl]["pressure"] > 0
        if self.section is not None:
            plane, rule = SectionPlane.from_point_normal(*self.section), "scenario"
        else:
            plane = plane_containing((xs[on] if on.any() else xs).mean(axis=0), toward)
            rule = "contact" if on.any() else "approach"
        cells = {n: m.cells for n, m in self.meshes.items()}
        files = {}
        for _k, t, s in states:
            label = snapshot_label(t)
            vm_nodes = {n: nodal_average(cells[n], s[n]["von_mises"], len(s[n]["points"]))
                        for n in stressed}
            state_png = writer.figure_path(f"state_{label}.png")
            section_png = writer.figure_path(f"section_{label}.png")
            draw_snapshot_files(
                state_png, section_png,
                (s[ma]["points"], self.surface[ma], s[sl]["points"], self.surface[sl],
                 s[sl]["pressure"] > 0),
                {"title": f"t = {t:g} s", "node_von_mises": vm_nodes[sl],
                 "pressure": s[sl]["pressure"], "vm_range": (0.0, vm_top),
                 "p_range": (0.0, p_top), "toward_target": toward,
                 "target_node_von_mises": vm_nodes.get(ma), "names": (ma, sl)},
                (s[sl]["points"], cells[sl][:, :4], s[sl]["von_mises"], s[ma]["points"],
                 cells[ma][:, :4]),
                {"title": f"t = {t:g} s: section {plane.describe()}", "plane": plane,
                 "vm_range": (0.0, vm_top),
                 "target_values": s[ma]["von_mises"] if ma in stressed else None,
                 "source_name": f"'{sl}'"})
            files[label] = [f"figures/state_{label}.png", f"figures/section_{label}.png"]
        return {"snapshots": files,
                "section": {"point": plane.point.tolist(), "normal": plane.normal.tolist(),
                            "rule": rule},
                "von_mises_range": [0.0, vm_top], "contact_pressure_range": [0.0, p_top]}
