"""The moving rigid body cases of ``tetcontact validate``: motion equivalence and force
control, records, checks and the report's section (docs/validation_rigid.md).

One case, small enough for the quick mode (~10 s each): a rigid plate wider than a block
(40 x 40 x 20 mm, held at its bottom face, frictionless), 0.25 mm above its top face.

- Motion equivalence (linear-elastic and Neo-Hookean): the plate moving down 0.25 mm per step
  (three steps: 2.5 % compression at the end) onto the held block, and the block driven up
  0.25 mm per step against the held plate: the contact forces of every step agree to
  ``EQUIVALENCE_TOL`` = 1e-10 of the largest (the finite-strain Newton's residual
  tolerance; a frame-indifferent model gives the same state up to the rigid translation).
- Force control (Neo-Hookean): the plate under the force table through the
  displacement-controlled run's forces finds its approach to ``APPROACH_TOL`` = 1e-8
  at every step in contact (the step before contact: zero load, the plate stays), and
  its NAME_fz equals the requested force and the pair's force to ``FORCE_TOL`` = 1e-8.
"""

from __future__ import annotations

import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["APPROACH_TOL", "EQUIVALENCE_TOL", "FORCE_TOL", "Equivalence", "ForceControl",
           "RigidStudy", "plate_scenario", "rigid_checks", "rigid_lines", "rigid_study"]

EQUIVALENCE_TOL = 1e-10
APPROACH_TOL = 1e-8
FORCE_TOL = 1e-8
_SPEED = 2.5e-4  # [m/s], dt = 1 s: the initial gap per step
_STEPS = 3


def plate_scenario(plate: str = "", bottom: str = "z = 0.0", model: str = "linear-elastic") -> str:
    """The scenario text of the plate case (module text): ``plate`` the rigid body's
    ``motion`` / ``load`` lines, ``bottom`` the block's bottom z velocity."""
    return textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = {_STEPS}
        solver = "superlu"

        [[bodies]]
        name = "plate"
        kind = "rigid"
        mesh = {{ shape = "box", lower = [-0.03, -0.03, 0.00025], upper = [0.03, 0.03, 0.005], size = 0.01 }}
        {plate}

        [[bodies]]
        name = "block"
        kind = "deformable"
        mesh = {{ shape = "box", lower = [-0.02, -0.02, -0.02], upper = [0.02, 0.02, 0.0], size = 0.004 }}
        material = {{ E = 1.0e7, nu = 0.3, model = "{model}" }}

        [[bodies.boundary]]
        select = {{ group = "zmin" }}
        velocity = {{ x = 0.0, y = 0.0, {bottom} }}

        [[contact]]
        pair = ["block", "plate"]
        formulation = "frictionless"
    """)  # noqa: E501 - the meshes on one line, as a user writes them


#: the pair's history columns' prefix (``[[contact]].pair`` joined by "-": io.history)
_PAIR = "block-plate"


def _run(text: str, work: Path, name: str) -> np.ndarray:
    """history.csv of the scenario ``text`` run in ``work/name`` (``io.read_results``)."""
    from tetcontact.io.read_results import read_results
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    path = work / f"{name}.toml"
    path.write_text(text)
    run_scenario(load_scenario(path), work / name, overwrite=True, quiet=True)
    return read_results(work / name).history


def _forces(h: np.ndarray) -> np.ndarray:
    """The pair's contact force on the block per step [N] ``(steps, 3)``."""
    return np.column_stack([h[f"{_PAIR}_force_{c}"] for c in "xyz"])


@dataclass(frozen=True)
class Equivalence:
    """The plate moving vs the block driven (module text).

    Attributes:
        model: The block's material model.
        moving, driven: Each step's contact force on the block [N] ``(steps, 3)``.
        contact_nodes: Each step's contact nodes of the moving run ``(steps,)``.
    """

    model: str
    moving: np.ndarray
    driven: np.ndarray
    contact_nodes: np.ndarray

    @property
    def error(self) -> float:
        """max |F_moving - F_driven| / max |F_driven|."""
        return float(np.abs(self.moving - self.driven).max()
                     / max(float(np.abs(self.driven).max()), 1e-300))


@dataclass(frozen=True)
class ForceControl:
    """The plate under a force table vs the displacement run (module text).

    Attributes:
        requested: The load's z force at each step [N] ``(steps,)`` (towards -z).
        uz_disp, uz_force: The plate's z placement in both runs [m] ``(steps,)``.
        fz: NAME_fz of the force run [N]; pair_fz: its pair's force on the block [N].
        residual: The largest certificate residual of the force run.
    """

    requested: np.ndarray
    uz_disp: np.ndarray
    uz_force: np.ndarray
    fz: np.ndarray
    pair_fz: np.ndarray
    residual: float

    @property
    def touch(self) -> np.ndarray:
        return self.uz_disp < -_SPEED * (1.0 + 1e-12)  # beyond the initial gap

    @property
    def approach_error(self) -> float:
        t = self.touch
        return float(np.abs(self.uz_force[t] / self.uz_disp[t] - 1.0).max())

    @property
    def force_error(self) -> float:
        scale = max(float(np.abs(self.requested).max()), 1e-300)
        return float(max(np.abs(self.fz + self.requested).max(),
                         np.abs(self.fz + self.pair_fz).max()) / scale)


@dataclass(frozen=True)
class RigidStudy:
    equivalence: tuple[Equivalence, ...]
    force: ForceControl


def rigid_study(quick: bool = True) -> RigidStudy:
    """Run the plate cases (the same in both modes: they are small)."""
    moving = f"motion = {{ velocity = {{ z = {-_SPEED} }} }}"
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        eq, disp = [], None
        for model in ("linear-elastic", "neo-hookean"):
            hm = _run(plate_scenario(moving, model=model), work, f"moving_{model}")
            hd = _run(plate_scenario(bottom=f"z = {_SPEED}", model=model), work,
                      f"driven_{model}")
            eq.append(Equivalence(model, _forces(hm), _forces(hd),
                                  hm[f"{_PAIR}_contact_nodes"]))
            disp = hm
        requested = -disp["plate_fz"]  # the load on the plate: the contact's, opposed
        table = [[0.0, 0.0]] + [[float(t), float(f)] for t, f in
                                zip(disp["time"], requested, strict=True)]
        hf = _run(plate_scenario("motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                                 f"load = {{ force = {{ z = {table} }} }}",
                                 model="neo-hookean"), work, "force")
    force = ForceControl(requested, disp["plate_uz"], hf["plate_uz"], hf["plate_fz"],
                         hf[f"{_PAIR}_force_z"], float(hf["residual_ratio"].max()))
    return RigidStudy(tuple(eq), force)


def rigid_checks(study: RigidStudy):
    """The ``Check`` list of ``study`` (module text)."""
    from tetcontact.validation.checks import Check

    out = []
    for e in study.equivalence:
        ok = bool(e.error <= EQUIVALENCE_TOL and e.contact_nodes[-1] > 0)
        out.append(Check(f"rigid motion equivalence ({e.model})", ok,
                         f"plate moving vs block driven: forces within {e.error:.1e} "
                         f"(limit {EQUIVALENCE_TOL:g}), {int(e.contact_nodes[-1])} contact "
                         "nodes"))
    f = study.force
    ok = bool(f.touch.sum() >= 2 and f.approach_error <= APPROACH_TOL
              and f.force_error <= FORCE_TOL and not np.any(f.uz_force[~f.touch]))
    out.append(Check("rigid force control (neo-hookean)", ok,
                     f"approach within {f.approach_error:.1e} of the displacement run "
                     f"(limit {APPROACH_TOL:g}), NAME_fz within {f.force_error:.1e} of the "
                     f"load and the pair force (limit {FORCE_TOL:g})"))
    return out


def rigid_lines(study: RigidStudy) -> list[str]:
    """The report's section of the moving rigid body cases."""
    L = ["## Moving rigid bodies: motion equivalence, force control "
         "(`stepping/rigid_body.py`)\n",
         "A rigid plate wider than a block (40 x 40 x 20 mm, E = 10 MPa, nu = 0.3, held at "
         "its bottom face, frictionless), 0.25 mm above it (docs/validation_rigid.md).\n",
         "**Motion equivalence**: the plate moving down 0.25 mm per step vs the block driven "
         "up 0.25 mm per step against the held plate.\n",
         "| material | contact nodes | F_z moving [N] | F_z driven [N] | max difference / max F |",
         "| --- | --- | --- | --- | --- |"]
    for e in study.equivalence:
        L.append(f"| {e.model} | {int(e.contact_nodes[-1])} | {e.moving[-1, 2]:.6f} | "
                 f"{e.driven[-1, 2]:.6f} | {e.error:.1e} |")
    f = study.force
    L += ["", "**Force control** (Neo-Hookean): the load table through the displacement "
          "run's forces.\n",
          "| step | load F_z [N] | u_z displacement run [mm] | u_z force run [mm] | "
          "plate_fz [N] |", "| --- | --- | --- | --- | --- |"]
    for k in range(len(f.requested)):
        L.append(f"| {k + 1} | {f.requested[k]:.6f} | {f.uz_disp[k] * 1e3:.6f} | "
                 f"{f.uz_force[k] * 1e3:.6f} | {f.fz[k]:.6f} |")
    L.append(f"\nApproach within {f.approach_error:.1e}, force within {f.force_error:.1e}; "
             f"largest certificate residual {f.residual:.1e}.\n")
    return L
