"""Run a scenario: build the bodies, step, write every completed step, never lose one."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import InputError, RunFailure, TetcontactError
from tetcontact.fem.material import Material
from tetcontact.io.results import ResultWriter, snapshot_label
from tetcontact.scenario import Scenario
from tetcontact.stepping.common import SourceBody, StepResult, Timers, mean_edge_length
from tetcontact.stepping.setup import (
    build_driven,
    build_mesh,
    check_restrains_rigid_motion,
    rigid_translation_velocity,
)

__all__ = ["RunOutcome", "run_scenario", "prepare_output_dir", "Interrupted"]

_OUTPUT_GLOBS = ("source_*.vtu", "target.vtu", "results.pvd", "history.csv", "summary.json",
                 ".*.vtu", ".*.pvd", ".*.json", ".*.csv")


class Interrupted(TetcontactError):
    """SIGINT or SIGTERM arrived; the run stopped after keeping every completed step."""

    exit_code = 130


@dataclass
class RunOutcome:
    status: str
    steps_completed: int
    summary: dict[str, Any]
    out: Path


def prepare_output_dir(out: Path, overwrite: bool, resume: bool) -> None:
    """Create ``out``; refuse a non-empty one unless overwriting (or resuming)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"output path exists and is not a directory ({out})")
    if out.exists() and any(out.iterdir()) and not (overwrite or resume):
        raise InputError(f"output directory exists and is not empty; pass --overwrite to "
                         f"replace it or --resume to continue it ({out})")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"output directory is not writable: {exc.strerror} ({out})") from None
    if overwrite and not resume:
        for pattern in _OUTPUT_GLOBS:
            for f in out.glob(pattern):
                f.unlink()
        for d in ("figures", ".state"):
            if (out / d).is_dir():
                shutil.rmtree(out / d)


def _scenario_hash(scenario: Scenario) -> str:
    return hashlib.sha256(scenario.text.encode()).hexdigest()


def _make_stepper(scenario: Scenario, source: SourceBody, target, driven, translation, timers):
    run = scenario.run
    material = Material(scenario.source.E, scenario.source.nu)
    if run.formulation == "paper":
        from tetcontact.stepping.paper import PaperStepper

        return PaperStepper(source, material, target, driven, run.dt, translation,
                            solver=run.solver, max_contact_iterations=run.max_contact_iterations,
                            timers=timers)
    from tetcontact.stepping.frictionless import FrictionlessStepper

    return FrictionlessStepper(source, material, target, driven, run.dt, solver=run.solver,
                               max_active_set_iterations=run.max_active_set_iterations,
                               timers=timers)


def _check_initial_overlap(scenario: Scenario, source: SourceBody, target) -> None:
    from tetcontact.contact.detect import penetration_depth

    surf = source.surface_nodes
    depth = penetration_depth(target, source.mesh.points[surf])
    tol = 1e-6 * min(source.h, mean_edge_length(target.points, target.tets))
    if depth.size and depth.max() > tol:
        i = int(np.argmax(depth))
        p = source.mesh.points[surf[i]]
        raise InputError(
            f"the bodies already interpenetrate at t = 0: source node {int(surf[i])} at "
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {depth[i] * 1e3:.4g} mm inside the "
            f"target, {int((depth > tol).sum())} node(s) in all ({scenario.path.name}, "
            "source.mesh)")


class _SignalGuard:
    """Turn SIGINT/SIGTERM into a flag checked between steps (a second signal aborts now)."""

    def __init__(self) -> None:
        self.hit: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self):
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handler)
            except ValueError:  # not the main thread
                pass
        return self

    def _handler(self, signum, frame):
        if self.hit is not None:
            raise KeyboardInterrupt
        self.hit = signum

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def run_scenario(scenario: Scenario, out: Path, *, overwrite: bool = False, quiet: bool = False,
                 resume: bool = False) -> RunOutcome:
    """Run ``scenario`` writing into ``out``.

    Raises:
        InputError: bad input found before the first step.
        RunFailure: a physical/numerical failure (completed steps kept, summary written).
        Interrupted: SIGINT/SIGTERM (completed steps kept, summary written).
    """
    from tetcontact.contact.target import RigidTarget

    t_start = time.perf_counter()
    out = Path(out)
    meta_prev = None
    if resume:
        meta_path = out / ".state" / "state.json"
        if not meta_path.exists():
            raise InputError(f"nothing to resume: no saved state in {out} (run without "
                             "--resume first)")
        meta_prev = json.loads(meta_path.read_text())
        if meta_prev["scenario_sha256"] != _scenario_hash(scenario):
            raise InputError(f"the scenario changed since the run in {out} started; resuming "
                             f"would mix two scenarios ({scenario.path.name})")
        if meta_prev["step"] >= scenario.run.steps:
            raise InputError(f"the run in {out} is already finished ({meta_prev['step']} of "
                             f"{scenario.run.steps} steps); nothing to resume")
    prepare_output_dir(out, overwrite, resume)
    timers = Timers()
    name = scenario.path.name
    order = 2 if scenario.source.element == "tet10" else 1
    with timers.phase("mesh"):
        target_mesh = build_mesh(scenario.target.mesh, 1, "target.mesh", name)
        source_mesh = build_mesh(scenario.source.mesh, order, "source.mesh", name)
        target = RigidTarget(target_mesh)
        source = SourceBody(source_mesh)
    driven = build_driven(source_mesh, source.surface_nodes, scenario.source.boundary, name)
    check_restrains_rigid_motion(source_mesh.points, driven.dofs, scenario)
    _check_initial_overlap(scenario, source, target)
    translation = rigid_translation_velocity(scenario.source.boundary)
    stepper = _make_stepper(scenario, source, target, driven, translation, timers)

    run = scenario.run
    snapshots = {int(round(t / run.dt)): t for t in run.snapshots}
    start = 0
    writer = ResultWriter(out, source_mesh.cells, resume_rows=meta_prev["step"] if resume else None)
    history: list[StepResult] = []
    rows: list[list[float]] = []
    if resume:
        with np.load(out / ".state" / "state.npz") as z:
            stepper.load_state({k: z[k] for k in z.files})
        start = stepper.step
        writer.series = [tuple(e) for e in meta_prev["series"]]
        rows = meta_prev["rows"]
        timers.seconds.update(meta_prev.get("timings", {}))
    else:
        with timers.phase("output"):
            writer.write_target(target_mesh.points, target_mesh.cells)
            zeros = np.zeros((source_mesh.n_points, 3))
            writer.write_source(0, 0.0, source_mesh.points, {
                "displacement": zeros, "contact": np.zeros(source_mesh.n_points, np.int8),
                "contact_force": zeros}, {"von_mises": np.zeros(source_mesh.n_cells)})
            if 0 in snapshots:
                _figures(writer, 0.0, target, source, source_mesh.points,
                         np.zeros(source_mesh.n_cells), np.zeros(source_mesh.n_points, bool))

    summary: dict[str, Any] = {
        "scenario": str(scenario.path),
        "formulation": run.formulation,
        "element": scenario.source.element,
        "source": {"nodes": source_mesh.n_points, "elements": source_mesh.n_cells,
                   "surface_nodes": int(source.surface_nodes.size),
                   "element_size": source.h},
        "target": {"nodes": target_mesh.n_points, "elements": target_mesh.n_cells,
                   "layer_thickness": target.layer_thickness, "element_size": mean_edge_length(target.points, target.tets)},
        "steps": run.steps, "dt": run.dt,
    }

    def finish(status: str, message: str = "") -> dict[str, Any]:
        last = rows[-1] if rows else None
        summary.update({
            "status": status,
            "message": message,
            "steps_completed": stepper.step,
            "last_good_step": stepper.step,
            "substeps": stepper.substeps_total,
            "contact_iterations": getattr(stepper, "contact_iterations_total", 0),
            "final_force": list(last[3:6]) if last else [0.0, 0.0, 0.0],
            "final_contact_nodes": int(last[2]) if last else 0,
            "timings": timers.as_dict(),
            "wall_seconds": round(time.perf_counter() - t_start, 3),
        })
        writer.write_summary(summary)
        return summary

    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=run.steps, initial=start, desc="steps", unit="step", file=sys.stderr,
                   dynamic_ncols=True)
    status = "running"
    try:
        with _SignalGuard() as guard:
            for k in range(start + 1, run.steps + 1):
                res = stepper.advance()
                row = [res.step, res.time, res.contact_nodes, *map(float, res.force),
                       res.max_penetration, res.contact_area, res.solve_seconds]
                with timers.phase("output"):
                    if k % run.output_every == 0 or k == run.steps or k in snapshots:
                        writer.write_source(k, res.time, res.points, {
                            "displacement": res.displacement,
                            "contact": res.contact.astype(np.int8),
                            "contact_force": res.contact_force,
                            **res.extra_point_data,
                        }, {"von_mises": res.von_mises})
                    writer.append_history(row)
                    rows.append(row)
                    if k in snapshots:
                        _figures(writer, snapshots[k], target, source, res.points,
                                 res.von_mises, res.contact)
                    writer.save_state(stepper.state(), {
                        "scenario_sha256": _scenario_hash(scenario), "step": k,
                        "series": writer.series, "rows": rows, "timings": timers.as_dict()})
                    finish("running")
                history.append(res)
                if bar is not None:
                    if res.substeps > 1:
                        bar.write(f"step {k}: split into {res.substeps} sub-steps (step-size "
                                  "rule: motion per step above the target's layer thickness)")
                    bar.set_postfix_str(f"t={res.time:g}s contact={res.contact_nodes} "
                                        f"|F|={np.linalg.norm(res.force):.4g}N")
                    bar.update(1)
                if guard.hit is not None:
                    raise KeyboardInterrupt
        status = "done"
        with timers.phase("output"):
            if rows:
                r = np.array(rows)
                from tetcontact.io.figures import plot_force

                plot_force(writer.figures / "force.png", np.r_[0.0, r[:, 1]],
                           np.vstack([np.zeros(3), r[:, 3:6]]), np.r_[0, r[:, 2]])
        finish("done")
    except RunFailure as exc:
        finish("failed", str(exc))
        raise
    except KeyboardInterrupt:
        finish("interrupted", f"stopped by a signal after step {stepper.step}")
        raise Interrupted(f"interrupted after step {stepper.step}; completed steps are in "
                          f"{out} (continue with --resume)") from None
    except OSError as exc:
        try:
            finish("failed", f"I/O error: {exc}")
        except OSError:
            pass
        raise RunFailure(f"I/O error while writing results: {exc.strerror or exc} "
                         f"({getattr(exc, 'filename', None) or out})") from None
    finally:
        if bar is not None:
            bar.close()
        writer.close()
    return RunOutcome(status, stepper.step, summary, out)


def _figures(writer: ResultWriter, t: float, target, source: SourceBody, points: np.ndarray,
             von_mises: np.ndarray, contact: np.ndarray) -> None:
    from tetcontact.io.figures import plot_section, plot_state

    label = snapshot_label(t)
    plot_state(writer.figures / f"state_{label}.png", target.points, target.triangles,
               points, source.surface_tris, contact, title=f"t = {t:g} s")
    plot_section(writer.figures / f"section_{label}.png", points, source.mesh.cells[:, :4],
                 von_mises, target.points, target.tets, title=f"section z = 0, t = {t:g} s")
