"""The contact core of every active set (stepping/active_set.py): the release/add
decision, the ping-pong guard and the loose/tight solve schedule, on arrays."""

from __future__ import annotations

import numpy as np

from tetcontact.stepping.active_set import (
    LOOSE_RTOL,
    MAX_FLIPS,
    SolveSchedule,
    decide_set,
    guard_flips,
    release_tolerance,
    unfreeze_pulling,
)


def test_the_decision_releases_pulling_and_adds_penetrating_entries():
    active = np.array([True, True, True, False, False, False])
    lam = np.array([5.0, -1e-3, -1e-12, 0.0, 0.0, 0.0])  # [N]
    gap = np.array([0.0, 0.0, 0.0, -2e-6, -5e-7, np.nan])  # [m]
    d = decide_set(active, lam, gap, pen_tol=1e-6)
    # -1e-12 N is round-off of zero against 5 N (below 1e-10 of it): kept; NaN never added
    assert d.release.tolist() == [False, True, False, False, False, False]
    assert d.add.tolist() == [False, False, False, True, False, False]
    assert d.release_tol == release_tolerance(lam) == 5e-10
    # a frozen entry is never released; the threshold may be that of another array
    frozen = np.array([False, True, False, False, False, False])
    assert not decide_set(active, lam, gap, 1e-6, frozen).release.any()
    assert decide_set(active, lam, gap, 1e-6, release_tol=1e-13).release.sum() == 2


def test_the_guard_freezes_a_node_that_flips_too_often():
    flips = np.zeros(4, dtype=np.int64)
    frozen = np.zeros(4, dtype=bool)
    none = np.zeros(0, np.int64)
    kept = []
    for k in range(MAX_FLIPS):  # node 2 released and added in turn
        release, add = (np.array([2]), none) if k % 2 == 0 else (none, np.array([2]))
        kept.append(guard_flips(release, add, flips, frozen).tolist())
    # released at every even change until its MAX_FLIPS-th change freezes it: kept active
    assert kept[0] == [2] and kept[-1] == [] and frozen.tolist() == [False, False, True, False]
    assert flips[2] == MAX_FLIPS
    assert guard_flips(np.array([2, 3]), none, flips, frozen).tolist() == [3]
    # after the inner loop of a friction fixed point a frozen node that pulls is let go
    active = np.array([True, False, True, True])
    lam = np.array([1.0, 0.0, -0.5, 2.0])
    assert unfreeze_pulling(active, lam, flips, frozen) == 1
    assert not frozen.any() and flips[2] == 0


def test_the_schedule_is_loose_until_tightened_then_tight():
    s = SolveSchedule()
    assert s.rtol == LOOSE_RTOL == 1e-6
    assert not s.tighten(False) and s.rtol == LOOSE_RTOL
    assert s.tighten(True) and s.rtol is None  # this call made it tight
    assert not s.tighten(True) and not s.tighten(False) and s.tight  # once tight, tight
    assert SolveSchedule(tight=True).rtol is None  # a direct backend
    assert SolveSchedule(None).tight  # no loose tolerance: every solve tight
