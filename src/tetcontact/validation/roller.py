"""A rotating rigid body: a rigid cylinder turned about its axis while pressed onto an
elastic block with Coulomb friction (docs/validation_rigid.md, "A turned roller").

The cylinder (R = 20 mm, 20 mm long, axis along y, 4 mm elements, 1.2 mm within 11 mm of
the contact line) is pressed 0.5 mm into the block (40 x 40 x 20 mm, E = 10 MPa,
nu = 0.3, tet4, 4 mm, held at its bottom face) by a velocity table (2 steps of 1 s), then
turned about its axis at 0.01 rad/s (0.2 mm of surface per step, 3 steps), mu = 0.3,
formulation ``coulomb``. In gross sliding every contact node carries |f_t| = mu lambda
along the surface's motion, so the friction forces' moment about the axis is
mu F_n R (F_n the sum of the normal nodal forces lambda; R the distance of the contact
points from the axis, the faceted cylinder's within its chord error). The normal forces
add a moment of their own on the faceted cylinder (its facets' normals miss the axis):
the history's ``roller_my`` carries both and is reported, not judged.

Acceptance (``roller_checks``): no stick node at the last step, |f_t| = mu lambda at every
contact node to ``CONE_TOL``, the friction moment = mu F_n R to ``MOMENT_TOL`` = 1e-3, and
``roller_my`` the moment of all the contact forces to 1e-9.
"""

from __future__ import annotations

import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["CONE_TOL", "MOMENT_TOL", "RollerRun", "roller_checks", "roller_lines",
           "roller_scenario", "run_roller"]

MU, RADIUS = 0.3, 0.02  # [-], [m]
CENTER = (0.0, 0.0, 0.0201)  # the axis' point in the plane y = 0 [m]
MOMENT_TOL = 1e-3
CONE_TOL = 1e-6
HISTORY_TOL = 1e-9


def roller_scenario(mu: float = MU) -> str:
    """The scenario text of the turned roller (module text)."""
    return textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = 5
        solver = "superlu"

        [[bodies]]
        name = "roller"
        kind = "rigid"
        mesh = {{ shape = "cylinder", base = [0.0, -0.01, 0.0201], axis = [0.0, 0.02, 0.0], radius = {RADIUS}, size = 0.004, refine = {{ point = [0.0, 0.0, 0.0], radius = 0.011, size = 0.0012 }} }}
        center = [0.0, 0.0, 0.0201]
        motion = {{ velocity = {{ x = 0.0, y = 0.0, z = [[0.0, -2.5e-4], [2.0, -2.5e-4], [2.0, 0.0]] }}, angular_velocity = {{ x = 0.0, y = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.01]], z = 0.0 }} }}

        [[bodies]]
        name = "block"
        kind = "deformable"
        mesh = {{ shape = "box", lower = [-0.02, -0.02, -0.02], upper = [0.02, 0.02, 0.0], size = 0.004 }}
        material = {{ E = 1.0e7, nu = 0.3 }}
        element = "tet4"

        [[bodies.boundary]]
        select = {{ surface = true, halfspace = {{ point = [0.0, 0.0, -0.02], normal = [0.0, 0.0, -1.0] }} }}
        velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

        [[contact]]
        pair = ["block", "roller"]
        formulation = "coulomb"
        friction = {mu}
    """)  # noqa: E501 - the meshes and tables on one line, as a user writes them


@dataclass(frozen=True)
class RollerRun:
    """The turned roller's last step (module text).

    Attributes:
        ry: The roller's rotation about y per step [rad] ``(steps,)``.
        contact_nodes, stick_nodes: At the last step.
        normal_force: F_n, the sum of the normal nodal forces lambda [N].
        friction_moment: -sum (r x f_t)_y, the friction forces' moment on the roller about
            its axis [N m]; total_moment: the same of every contact force.
        history_moment: ``roller_my`` of the last step [N m].
        cone: max | |f_t| / (mu lambda) - 1 | over the contact nodes.
    """

    ry: np.ndarray
    contact_nodes: int
    stick_nodes: int
    normal_force: float
    friction_moment: float
    total_moment: float
    history_moment: float
    cone: float

    @property
    def moment_error(self) -> float:
        """friction moment / (-mu F_n R) - 1 (the roller turns along +y)."""
        return float(self.friction_moment / (-MU * self.normal_force * RADIUS) - 1.0)

    @property
    def total_error(self) -> float:
        """roller_my / (-mu F_n R) - 1: the normal forces' share on the facets."""
        return float(self.history_moment / (-MU * self.normal_force * RADIUS) - 1.0)


def run_roller() -> RollerRun:
    """Run the roller (module text) and split its last step's contact forces into their
    normal and tangential parts at the roller's surface."""
    from tetcontact.contact.project import project_to_surface
    from tetcontact.contact.target import RigidTarget
    from tetcontact.io.read_results import read_results
    from tetcontact.mesh.tetmesh import TetMesh
    from tetcontact.model.rigid import Placement, rotation_matrix
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "roller.toml"
        path.write_text(roller_scenario())
        run_scenario(load_scenario(path), Path(tmp) / "roller", quiet=True)
        res = read_results(Path(tmp) / "roller")
        h = res.history
        rb = res.body("roller").arrays(0)
        a = res.body("block").arrays(-1)
        stick = int(res.summary["friction"]["stick_nodes"])
    target = RigidTarget(TetMesh(rb["points"], rb["cells"]))
    pl = Placement(rotation_matrix([h[f"roller_r{c}"][-1] for c in "xyz"]), np.array(CENTER),
                   np.array([h[f"roller_u{c}"][-1] for c in "xyz"]))
    on = a["contact"].astype(bool)
    f = a["contact_force"][on]
    proj = project_to_surface(target, pl.to_body(a["deformed"][on]))
    n, r = pl.rotate(proj.normals), pl.to_world(proj.points) - pl.point
    lam = np.einsum("ij,ij->i", f, n)
    ft = f - lam[:, None] * n
    cone = float(np.abs(np.linalg.norm(ft, axis=1) / (MU * lam) - 1.0).max())
    return RollerRun(np.asarray(h["roller_ry"]), int(on.sum()), stick, float(lam.sum()),
                     float(-np.cross(r, ft).sum(axis=0)[1]),
                     float(-np.cross(r, f).sum(axis=0)[1]), float(h["roller_my"][-1]), cone)


def roller_checks(r: RollerRun):
    """The ``Check`` list of the roller (module text)."""
    from tetcontact.validation.checks import Check

    hist = abs(r.history_moment / r.total_moment - 1.0)
    ok = (r.stick_nodes == 0 and r.contact_nodes > 0 and r.cone <= CONE_TOL
          and abs(r.moment_error) <= MOMENT_TOL and hist <= HISTORY_TOL)
    return [Check("rotating rigid body: turned roller, friction moment", bool(ok),
                  f"friction moment = mu F_n R (1 {r.moment_error:+.1e}) (limit "
                  f"{MOMENT_TOL:g}), {r.contact_nodes} contact nodes all sliding, "
                  f"|f_t| = mu lambda to {r.cone:.1e} (limit {CONE_TOL:g}), roller_my the "
                  f"contact forces' moment to {hist:.1e}")]


def roller_lines(r: RollerRun) -> list[str]:
    """The report's lines of the roller."""
    return ["**A rotating rigid body** (`validation/roller.py`): a rigid cylinder (R = 20 "
            "mm, axis along y, 1.2 mm facets at the contact line) pressed 0.5 mm into a "
            "block (E = 10 MPa, nu = 0.3, tet4, 4 mm) and turned about its axis at "
            "0.01 rad/s, mu = 0.3, formulation `coulomb`; the last step, rotation "
            f"{r.ry[-1]:g} rad.\n",
            "| contact / stick nodes | F_n [N] | friction moment [N m] | mu F_n R [N m] | "
            "friction moment / mu F_n R - 1 | roller_my [N m] | roller_my / mu F_n R - 1 |",
            "| --- | --- | --- | --- | --- | --- | --- |",
            f"| {r.contact_nodes} / {r.stick_nodes} | {r.normal_force:.4f} | "
            f"{-r.friction_moment:.6f} | {MU * r.normal_force * RADIUS:.6f} | "
            f"{r.moment_error:+.1e} | {-r.history_moment:.6f} | {r.total_error:+.2%} |",
            "\nroller_my carries the normal forces too: on the faceted cylinder their lines "
            "miss the axis (docs/validation_rigid.md).\n"]
