"""The "any bodies, any pairs" cases of ``tetcontact validate``: friction between two
deformable bodies, friction at finite strain, a rotating rigid body and a finite-strain
body between two rigid plates; one record, its checks and the report's section.

Each case is its own module (the run, the record, its ``*_checks`` and ``*_lines``):

- ``mortar_mindlin``: two identical hemispheres, mortar Coulomb friction, Cattaneo-Mindlin
  (quick: 3 mm at the contact, Q/(mu P) ~ 0.5; full: 2 mm, 0.25, 0.5, 0.75);
- ``friction_pad``: a Neo-Hookean pad pressed, slid, held and lifted off a rigid floor by
  one velocity table (both modes);
- ``roller``: a rigid cylinder turned about its axis on a block with friction (both
  modes);
- ``ball_plates``: a Neo-Hookean ball between two rigid plates, one moving, by mortar,
  against stiff deformable plates (quick: 3 mm ball, E x 1e4; full: 2 mm, E x 1e3 and 1e4).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from tetcontact.validation.ball_plates import BallPlates, ball_checks, ball_lines, ball_plates
from tetcontact.validation.friction_pad import PadCycle, pad_checks, pad_lines, run_pad_cycle
from tetcontact.validation.mortar_mindlin import (
    MortarMindlinResult,
    mindlin_checks,
    mindlin_lines,
    run_mortar_mindlin,
)
from tetcontact.validation.roller import RollerRun, roller_checks, roller_lines, run_roller

__all__ = ["MINDLIN", "BALL", "PairsStudy", "pairs_checks", "pairs_lines", "pairs_study"]

#: (contact element size [m], Q/(mu P) targets) of the hemispheres, by mode (quick, full)
MINDLIN = {True: (0.003, (0.5,)), False: (0.002, (0.25, 0.5, 0.75))}
#: (ball element size [m], plate stiffness ratios) by mode
BALL = {True: (0.003, (1e4,)), False: (0.002, (1e3, 1e4, 1e6))}


@dataclass(frozen=True)
class PairsStudy:
    quick: bool
    mindlin: MortarMindlinResult
    pad: PadCycle
    roller: RollerRun
    ball: BallPlates
    seconds: float = 0.0


def pairs_study(quick: bool) -> PairsStudy:
    """Run the four cases (module text)."""
    t0 = time.perf_counter()
    fine, ratios = MINDLIN[quick]
    mindlin = run_mortar_mindlin(fine=fine, ratios=ratios)
    pad = run_pad_cycle()
    roller = run_roller()
    size, stiff = BALL[quick]
    ball = ball_plates(size, stiff)
    return PairsStudy(quick, mindlin, pad, roller, ball, time.perf_counter() - t0)


def pairs_checks(study: PairsStudy):
    """The ``Check`` list of ``study``: each case's, in the order of the module text."""
    return (mindlin_checks(study.mindlin) + pad_checks(study.pad)
            + roller_checks(study.roller) + ball_checks(study.ball))


def pairs_lines(study: PairsStudy) -> list[str]:
    """The report's section of the four cases."""
    L = ["## Any bodies, any pairs: friction between deformable bodies and at finite "
         "strain, a rotating rigid body, a body between two plates\n",
         "More on each case: docs/validation_mortar.md (the hemispheres, the ball), "
         "docs/validation_friction.md (the pad), docs/validation_rigid.md (the roller).\n"]
    for lines in (mindlin_lines(study.mindlin), pad_lines(study.pad),
                  roller_lines(study.roller), ball_lines(study.ball)):
        L += lines
    L.append(f"These cases: {study.seconds:.0f} s.\n")
    return L
