"""Pass/fail of each validation case, by the acceptance criteria validation.md states.

- Contact patch test: every stress, force and pressure error <= 1e-8 (relative to
  E delta/H) and no penetration.
- Hertz at d = 1 mm: |F_FE / F_ref - 1| <= 3 % for tet10, <= 5 % for tet4 (nu < 0.45;
  tet4 at nu = 0.49 is the locking comparison and not judged); contact radius within
  one element size h_c of sqrt(R d); penetration <= 1e-6 h; no active node pulls.
- Two balls: both formulations complete every step with contact, and the paper's
  scheme (sticking) gives at least the frictionless force.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.elements import element_of_order

__all__ = ["Check", "ValidationReport", "patch_check", "hertz_check", "two_balls_check"]

PATCH_TOL = 1e-8
HERTZ_TOL = {1: 0.05, 2: 0.03}  # |F_FE / F_ref - 1| at d = 1 mm, by element order


class Check(NamedTuple):
    """One validation case: ``name``, ``passed`` and a one-line ``detail`` (the numbers)."""

    name: str
    passed: bool
    detail: str


class ValidationReport(NamedTuple):
    """What ``report.run_validation`` returns: the report file and every check in order."""

    path: object  # pathlib.Path of validation.md
    checks: list[Check]


def patch_check(order: int, r: dict) -> Check:
    """The contact patch test of ``tetcontact.validation.hertz.patch_test(order)``."""
    keys = ("szz", "sxx_syy", "shear", "force", "pressure")
    worst = max(float(r[k]) for k in keys)
    ok = worst <= PATCH_TOL and float(r["penetration"]) == 0.0
    return Check(f"patch test {element_of_order(order).name}", ok,
                 f"largest relative error {worst:.1e} (limit {PATCH_TOL:g}), penetration "
                 f"{float(r['penetration']):.1e} m")


def hertz_check(r) -> Check | None:
    """A ``HertzResult`` at d = 1 mm; None for a case that is not judged (tet4, nu > 0.45)
    or that has no d = 1 mm."""
    c = r.case
    hits = np.flatnonzero(np.isclose(r.d, 1e-3))
    if (c.order == 1 and c.nu > 0.45) or hits.size == 0:
        return None
    k = int(hits[0])
    err = float(r.force[k] / r.f_ref(k) - 1)
    a_err = float(abs(r.radius[k] - np.sqrt(c.R * r.d[k])) / c.fine)
    tol = HERTZ_TOL[c.order]
    pen_ok = r.penetration <= 1e-6 * min(r.h, c.fine) if r.h else r.penetration == 0.0
    ok = bool(abs(err) <= tol and a_err <= 1.0 and pen_ok and r.max_pull >= 0.0)
    return Check(f"Hertz {c.label}", ok,
                 f"force {err:+.2%} vs reference (limit {tol:.0%}), contact radius off by "
                 f"{a_err:.2f} h_c (limit 1), penetration {r.penetration:.1e} m, "
                 f"min active pressure {r.max_pull:.3g} Pa")


def two_balls_check(tb) -> Check:
    """A ``cases.TwoBallsComparison``: both runs ``done`` with contact at the end, and
    |F_x(paper)| >= |F_x(frictionless)| at the last step."""
    hp, hf = tb.paper.history, tb.frictionless.history
    sp, sf = tb.paper.summary, tb.frictionless.summary
    fp, ff = abs(float(hp["force_x"][-1])), abs(float(hf["force_x"][-1]))
    done = (sp["status"] == "done" and sf["status"] == "done"
            and len(hp) == len(hf) == tb.steps)
    contact = hp["contact_nodes"][-1] > 0 and hf["contact_nodes"][-1] > 0
    ok = bool(done and contact and fp >= ff > 0)
    return Check("two balls, paper vs frictionless", ok,
                 f"final |F_x| paper {fp:.1f} N, frictionless {ff:.1f} N (paper >= "
                 f"frictionless expected), status {sp['status']}/{sf['status']}")
