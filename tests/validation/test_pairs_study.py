"""The "any bodies, any pairs" section of ``tetcontact validate``
(validation/pairs_study.py): the suite runs it, the ball between two plates on a coarse
mesh passes and its check fails off its limits, the Cattaneo-Mindlin check judges every
row, and the report shows each case. (The pad, the roller and the hemispheres run in
tests/stepping: test_finite_friction.py, test_rigid_motion.py,
test_mortar_friction_limits.py, each through the study's own function and check.)"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from tetcontact.validation import render, report
from tetcontact.validation.ball_plates import ball_checks, ball_plates
from tetcontact.validation.friction_pad import HOLD, SLIDE, STEPS, PadCycle, pad_checks
from tetcontact.validation.mortar_mindlin import (
    MortarMindlinResult,
    MortarMindlinRow,
    mindlin_checks,
)
from tetcontact.validation.pairs_study import PairsStudy, pairs_checks, pairs_lines
from tetcontact.validation.roller import RollerRun


@pytest.fixture(scope="module")
def ball():
    """The ball on 3 mm against plates of E x 1e3, 1e4 and 1e6 (four short runs)."""
    return ball_plates(0.003, (1e3, 1e4, 1e6))


def test_the_ball_between_rigid_plates_is_the_stiff_plates_limit(ball):
    """Rigid plates against deformable ones: the forces differ by the plates' compliance,
    linear in 1 / r (measured 5.13e-4 at 1e3, 5.12e-5 at 1e4), down to the search
    tolerance's floor (2.6e-6 at 1e6: the plates 1e6 times stiffer than the ball run,
    which stopped with exit 3 before the mean translation left a linear body's
    internal force and Newton accepted an increment at the round-off of u)."""
    (c,) = ball_checks(ball)
    assert c.passed, c.detail
    d = ball.differences
    assert d[1] <= 1e-4 and 5.0 < d[0] / d[1] < 20.0
    assert d[2] <= 1e-5
    assert ball.balance <= 1e-8 and ball.contact_nodes[-1].min() >= 3
    # the rigid master's force: the upper pair presses down, the lower one up
    assert ball.rigid[-1, 0, 2] > 30.0 and ball.rigid[-1, 1, 2] < -30.0
    off = dataclasses.replace(ball, deformable=ball.deformable * (1.0 + 3e-4))
    assert not ball_checks(off)[0].passed
    flat = dataclasses.replace(ball, deformable=np.stack([ball.deformable[1]] * 3))
    assert not ball_checks(flat)[0].passed  # no fall with the stiffness


def _mindlin(dc=0.0, q=1.0, slip=3) -> MortarMindlinResult:
    row = MortarMindlinRow(ratio=0.49, ratio_ref=0.5, P=212.0, Q=31.9 * q, Q_ref=32.6,
                           c_fe=0.0042 + dc, c_ref=0.0042, shift=1.8e-4, stick_nodes=7,
                           slip_nodes=slip, outer=7, solves=13)
    return MortarMindlinResult(0.003, 0.3, 0.3, 1e-3, 5.3e-3, (560, 560), [row])


def test_the_mindlin_check_judges_stick_radius_compliance_and_partial_slip():
    assert mindlin_checks(_mindlin())[0].passed
    for bad in (_mindlin(dc=0.0031), _mindlin(q=0.95), _mindlin(slip=0)):
        assert not mindlin_checks(bad)[0].passed


def _pad(slide=-90.0, held=-90.0, excess=0.19) -> PadCycle:
    """A pad record in contact to 5.5 s and off after, |F_t|/|F_n| = 0.3 = mu but for
    ``slide`` (F_x at 4 s) and ``held`` (at 4.5 s); balanced for ``excess`` = 0.19 J."""
    force = np.zeros((STEPS, 3))
    force[:11] = [-90.0, 0.0, 300.0]
    force[SLIDE, 0], force[HOLD[0], 0] = slide, held
    return PadCycle(force, np.r_[np.full(11, 30), 0, 0], np.r_[np.zeros(8), 30, 30, 0, 0, 0],
                    np.r_[np.zeros(7), 0.1, 0.0, 0.0, 0.01, 0.0, 0.0], 0.11, 0.3, 0.0, excess,
                    0.0, np.ones(STEPS), np.full(STEPS, 4), 0, 1e-9)


def test_the_pad_checks_judge_sliding_holding_and_the_balance():
    assert all(c.passed for c in pad_checks(_pad()))
    for bad, failed in ((_pad(slide=-90.0 * (1 - 2e-4)), 0), (_pad(held=-90.0 * (1 + 2e-6)), 0),
                        (_pad(excess=0.19 + 1e-6), 1)):
        assert [c.passed for c in pad_checks(bad)] == [failed == 1, failed == 0]


def test_the_suite_runs_the_pairs_cases_and_the_report_shows_them(ball):
    src = inspect.getsource(report.run_cases)
    assert "pairs_checks(pairs)" in src and "pairs_study(quick)" in src
    assert "pairs_lines(data.pairs)" in inspect.getsource(render.render_report)
    pad = _pad()
    roller = RollerRun(np.array([0.0, 0.01]), 7, 0, 61.0, -0.36597, -0.38, -0.38, 1e-9)
    study = PairsStudy(True, _mindlin(), pad, roller, ball, 40.0)
    checks = pairs_checks(study)
    assert len(checks) == 5 and all(c.passed for c in checks), [c.detail for c in checks]
    text = "\n".join(pairs_lines(study))
    for words in ("## Any bodies, any pairs", "**Two deformable spheres with friction**",
                  "**A Neo-Hookean pad on a rigid floor**", "**A rotating rigid body**",
                  "**A Neo-Hookean ball between two rigid plates, one moving**",
                  "| 0.490 | 0.500 |", "| 7 / 0 | 61.0000 |"):
        assert words in text, words
