"""A Neo-Hookean ball between two rigid plates, one moving, by dual mortar with rigid
masters, against the same problem with deformable plates E_plate = ratio x E.

The ball (R = 10 mm, tet4, E = 10 MPa, nu = 0.3, Neo-Hookean) touches a lower plate at
its south pole and an upper plate at its north pole (the Gmsh sphere has a node at each);
its interior nodes within 3 mm of the centre are held in x and y (the frictionless
contacts hold z; x, y and the rotations need a boundary). The lower plate is held, the
upper one moves down by ``SPEED`` per step (1 s). Two mortar pairs in one system, the
ball the slave of both (node-to-surface takes one pair only).

- rigid: both plates rigid (masters without DOFs), the upper one translating at a
  constant velocity;
- deformable: the same plate meshes as linear-elastic bodies of E x ratio (nu = 0.3),
  the lower held at its bottom face, the upper's top face driven at the same velocity.

The two differ by the plates' compliance alone (the same slave, the same master surfaces,
the same mortar integrals): at a stiffness ratio r the forces differ by O(1 / r) of the
force, until that falls below the search's own tolerance: the accepted states' gaps are
within pen_tol = 1e-6 h, a force of about pen_tol / d of the force at an approach d
(3e-6 on 3 mm; ``FLOOR``). Acceptance (``ball_checks``): at every ratio r run the pair
forces of every step within ``BALL_TOL`` / r + ``FLOOR`` of the largest (measured 0.42 /
r at r = 1e4), the two pairs' normal forces equal and opposite to ``BALANCE_TOL`` = 1e-8
in the rigid run, and the difference falling by at least ``SHRINK`` = 5 per factor 10
of stiffness between the first two ratios (a compliance, linear in 1 / r, gives 10).

E x 1e6 runs since a linear body's internal force is taken without its mean translation
and Newton accepts an increment at the round-off of u (``stepping/mortar_bodies.py``;
before, E x 1e5 and 1e6 stopped with exit 3, the residual stalled at 2.9e-9 / 3.3e-9 N
against the tolerance 2.6e-9 N: docs/validation_mortar.md). The quick mode runs the
ball on 3 mm at r = 1e4, the full mode on 2 mm at r = 1e3, 1e4 and 1e6.
"""

from __future__ import annotations

import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BALANCE_TOL", "BALL_TOL", "FLOOR", "SHRINK", "BallPlates", "ball_checks", "ball_lines",
           "ball_plates", "ball_scenario"]

R, E, NU = 0.01, 1.0e7, 0.3  # ball radius [m], its E [Pa] and nu
SPEED, STEPS = 5.0e-4, 3  # the upper plate's travel per 1 s step [m]
BALL_TOL = 1.0  # times 1 / r
BALANCE_TOL = 1e-8
SHRINK = 5.0  # per factor 10 of stiffness
FLOOR = 1e-5  # the search tolerance's force (module text)
PAIRS = ("ball-low", "ball-up")  # history columns' prefixes ([[contact]].pair joined)


def _plate(name: str, lower_z: float, upper_z: float, ratio: float | None, motion: str) -> str:
    """One plate's [[bodies]] table: rigid (``ratio`` None) or deformable of E x ratio."""
    mesh = (f'{{ shape = "box", lower = [-0.015, -0.015, {lower_z}], '
            f'upper = [0.015, 0.015, {upper_z}], size = 0.004 }}')
    if ratio is None:
        move = f"motion = {{ velocity = {{ x = 0.0, y = 0.0, z = {motion} }} }}" if motion else ""
        return f'[[bodies]]\nname = "{name}"\nkind = "rigid"\nmesh = {mesh}\n{move}\n'
    face = "zmax" if motion else "zmin"
    return (f'[[bodies]]\nname = "{name}"\nkind = "deformable"\nmesh = {mesh}\n'
            f'material = {{ E = {E * ratio:.6e}, nu = {NU} }}\nelement = "tet4"\n\n'
            f'[[bodies.boundary]]\nselect = {{ group = "{face}" }}\n'
            f'velocity = {{ x = 0.0, y = 0.0, z = {motion or "0.0"} }}\n')


def ball_scenario(size: float = 0.002, ratio: float | None = None) -> str:
    """The scenario text (module text): ball element size ``size`` [m]; plates rigid
    (``ratio`` None) or deformable of E x ``ratio``."""
    head = textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = {STEPS}
        solver = "superlu"

        [[bodies]]
        name = "ball"
        kind = "deformable"
        mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = {R}, size = {size} }}
        material = {{ E = {E}, nu = {NU}, model = "neo-hookean" }}
        element = "tet4"

        [[bodies.boundary]]
        select = {{ box = {{ lower = [-0.003, -0.003, -0.003], upper = [0.003, 0.003, 0.003] }} }}
        velocity = {{ x = 0.0, y = 0.0 }}
    """)
    pairs = "".join(f'\n[[contact]]\npair = ["ball", "{p}"]\nformulation = "mortar"\n'
                    'slave = "ball"\n' for p in ("low", "up"))
    return (head + "\n" + _plate("low", -R - 0.006, -R, ratio, "") + "\n"
            + _plate("up", R, R + 0.006, ratio, f"{-SPEED}") + pairs)


def _forces(text: str, work: Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(each step's force of each pair on the ball [N] ``(steps, 2, 3)``, contact nodes
    ``(steps, 2)``) of the scenario ``text`` run in ``work/name``."""
    from tetcontact.io.read_results import read_results
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    path = work / f"{name}.toml"
    path.write_text(text)
    run_scenario(load_scenario(path), work / name, overwrite=True, quiet=True)
    h = read_results(work / name).history
    f = np.stack([np.column_stack([h[f"{p}_force_{c}"] for c in "xyz"]) for p in PAIRS], 1)
    return f, np.column_stack([h[f"{p}_contact_nodes"] for p in PAIRS])


@dataclass(frozen=True)
class BallPlates:
    """The ball between rigid plates and between deformable ones (module text).

    Attributes:
        size: The ball's element size [m].
        rigid: Each step's force of each pair on the ball [N] ``(steps, 2, 3)``.
        contact_nodes: The rigid run's contact nodes per step and pair ``(steps, 2)``.
        ratios: The plates' stiffness ratios E_plate / E ``(k,)``, increasing.
        deformable: The deformable runs' forces ``(k, steps, 2, 3)`` [N].
    """

    size: float
    rigid: np.ndarray
    contact_nodes: np.ndarray
    ratios: np.ndarray
    deformable: np.ndarray

    @property
    def differences(self) -> np.ndarray:
        """max |F_deformable - F_rigid| / max |F_rigid| per ratio ``(k,)``."""
        scale = max(float(np.abs(self.rigid).max()), 1e-300)
        return np.abs(self.deformable - self.rigid).reshape(len(self.ratios), -1).max(1) / scale

    @property
    def balance(self) -> float:
        """max |F_low,z + F_up,z| / max |F_z| of the rigid run."""
        fz = self.rigid[:, :, 2]
        return float(np.abs(fz.sum(1)).max() / max(float(np.abs(fz).max()), 1e-300))


def ball_plates(size: float = 0.002, ratios=(1e3, 1e4)) -> BallPlates:
    """Run the rigid-plate case and the deformable plates at ``ratios`` (module text)."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rigid, nodes = _forces(ball_scenario(size), work, "rigid")
        deformable = [_forces(ball_scenario(size, r), work, f"plates_{r:g}")[0]
                      for r in ratios]
    return BallPlates(size, rigid, nodes, np.asarray(ratios, float), np.array(deformable))


def ball_checks(b: BallPlates):
    """The ``Check`` list of the ball between plates (module text)."""
    from tetcontact.validation.checks import Check

    d = b.differences
    limits = BALL_TOL / b.ratios + FLOOR
    shrink = ((d[0] / d[1]) ** (1.0 / np.log10(b.ratios[1] / b.ratios[0]))
              if len(d) > 1 and d[1] > 0 else np.inf)
    ok = (bool(np.all(d <= limits)) and b.balance <= BALANCE_TOL
          and b.contact_nodes[-1].min() > 0 and shrink >= SHRINK)
    more = (f" (falling {shrink:.1f} times per factor 10 from {b.ratios[0]:g} to "
            f"{b.ratios[1]:g}, limit {SHRINK:g})" if len(d) > 1 else "")
    each = ", ".join(f"{x:.1e} at E x {r:g} (limit {m:.1e})"
                     for x, r, m in zip(d, b.ratios, limits, strict=True))
    return [Check("Neo-Hookean ball between two rigid plates (mortar, two pairs)", bool(ok),
                  f"rigid vs deformable plates: forces within {each}{more}; pair balance "
                  f"{b.balance:.1e} (limit {BALANCE_TOL:g})")]


def ball_lines(b: BallPlates) -> list[str]:
    """The report's lines of the ball between plates."""
    L = ["**A Neo-Hookean ball between two rigid plates, one moving** "
         "(`validation/ball_plates.py`): R = 10 mm, tet4 "
         f"{b.size * 1e3:g} mm, E = 10 MPa, nu = 0.3, its centre held in x, y; the upper "
         f"plate moving down {SPEED * 1e3:g} mm per step; two mortar pairs, the ball the "
         "slave of both, the plates rigid masters; against the same plates as linear "
         "bodies of E x ratio (lower held at its bottom, upper driven at its top).\n",
         "| step | contact nodes low / up | F_z low, rigid [N] | F_z up, rigid [N] | "
         + " | ".join(f"F_z up, E x {r:g} [N]" for r in b.ratios) + " |",
         "| --- | --- | --- | --- |" + " --- |" * len(b.ratios)]
    for k in range(len(b.rigid)):
        L.append(f"| {k + 1} | {int(b.contact_nodes[k, 0])} / {int(b.contact_nodes[k, 1])} | "
                 f"{b.rigid[k, 0, 2]:.6f} | {b.rigid[k, 1, 2]:.6f} | "
                 + " | ".join(f"{f[k, 1, 2]:.6f}" for f in b.deformable) + " |")
    L.append("\nmax |F_deformable - F_rigid| / max |F_rigid| (both pairs, every step): "
             + ", ".join(f"{d:.2e} at E x {r:g}" for r, d in
                         zip(b.ratios, b.differences, strict=True))
             + f"; the rigid run's two pairs balance to {b.balance:.1e}.\n")
    return L
