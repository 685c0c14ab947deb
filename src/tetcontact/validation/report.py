"""``run_validation``: run the cases, judge them, and render ``validation.md``.

The cases (``tetcontact.validation.cases``) return records; the checks
(``tetcontact.validation.checks``) judge them as soon as they are known; the renderer
(``tetcontact.validation.render``) writes the report once every case has run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from tetcontact.errors import InputError
from tetcontact.validation import cases
from tetcontact.validation.checks import (
    Check,
    ValidationReport,
    hertz_check,
    patch_check,
    two_balls_check,
)
from tetcontact.validation.finite_strain import finite_strain_check, finite_strain_study
from tetcontact.validation.mortar_study import mortar_checks, mortar_study
from tetcontact.validation.pairs_study import pairs_checks, pairs_study
from tetcontact.validation.punch import punch_checks, punch_study
from tetcontact.validation.render import render_report
from tetcontact.validation.rigid_study import rigid_checks, rigid_study
from tetcontact.validation.thermal_study import thermal_checks, thermal_study

__all__ = ["run_validation", "run_cases"]


def _prepare(out_dir: Path, overwrite: bool) -> None:
    """Create ``out_dir``; refuse to replace a report in it unless ``overwrite``."""
    old = [p for p in (out_dir / "validation.md", out_dir / "validation") if p.exists()]
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"output path exists and is not a directory ({out_dir})")
    if old and not overwrite:
        raise InputError(f"{old[0]} exists; pass overwrite=True to replace the report "
                         f"({out_dir})")
    try:
        (out_dir / "validation").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output directory cannot be created: "
                         f"{exc.strerror or type(exc).__name__} ({out_dir})") from None


def run_cases(quick: bool, check: Callable[[Check | None], None]) -> cases.ValidationData:
    """Run every case of the suite in order, passing each check to ``check``."""
    t0 = time.perf_counter()
    patch = []
    for order in (1, 2):
        r = cases.run_patch_test(order)
        check(patch_check(order, asdict(r)))
        patch.append(r)
    hertz = []
    for case, ds in cases.hertz_cases(quick):
        hertz.append(cases.run_hertz_outcome(case, ds))
    for o in hertz:
        check(hertz_check(o.result))
    compliance = cases.compliance_study(quick)
    poisson = None if quick else tuple(cases.poisson_sweep(hertz))
    convergence = None if quick else cases.convergence_study(hertz)
    size, steps = cases.TWO_BALLS_QUICK if quick else cases.TWO_BALLS_FULL
    tb = cases.two_balls_comparison(size, steps)
    check(two_balls_check(tb))
    fs = finite_strain_study((size, steps), convergence=not quick)
    check(finite_strain_check(fs))
    mortar = mortar_study(quick)
    for c in mortar_checks(mortar):
        check(c)
    thermal = thermal_study(quick)
    for c in thermal_checks(thermal):
        check(c)
    rigid = rigid_study(quick)
    for c in rigid_checks(rigid):
        check(c)
    punch = punch_study(quick)
    for c in punch_checks(punch):
        check(c)
    pairs = pairs_study(quick)
    for c in pairs_checks(pairs):
        check(c)
    return cases.ValidationData(quick, tuple(patch), tuple(hertz), compliance, tb, poisson,
                                convergence, time.perf_counter() - t0, fs, mortar, thermal,
                                rigid, punch, pairs)


def run_validation(out_dir: Path, quick: bool = False, *, overwrite: bool = False,
                   on_check: Callable[[Check], None] | None = None) -> ValidationReport:
    """Run the suite; write ``out_dir/validation.md`` and its figures.

    ``quick``: patch tests, one coarse Hertz case, a coarse two-ball comparison, the
    quick mortar cases (the mortar patch tests, the tet4 rigid limit, the tet10 two
    spheres on 3 mm) and the coarse sizes of the thermal, rigid-body, punch and
    any-pairs studies; otherwise all Hertz cases, the convergence study and the two-ball
    example on a mesh of 10 mm, the Neo-Hookean two balls' mesh convergence, the mortar
    sweep (``validation.mortar_study``) and the full sizes of the others (14 min 45 s on
    the 2-core machine, quiet; 37 checks). Nothing
    depends on the current folder or on the source tree: the two-balls example is read
    from the package.

    Args:
        out_dir: Folder of the report (created).
        quick: The short suite.
        overwrite: Replace an existing ``validation.md`` / ``validation/`` in ``out_dir``.
        on_check: Called with each ``Check`` (pass/fail of a case) as soon as it is known.

    Returns:
        ValidationReport(path of validation.md, checks).

    Raises:
        InputError: a report exists in ``out_dir`` and ``overwrite`` is false, or
            ``out_dir`` cannot be created; nothing has run then.
    """
    out_dir = Path(out_dir)
    _prepare(out_dir, overwrite)
    checks: list[Check] = []

    def check(c: Check | None) -> None:
        if c is not None:
            checks.append(c)
            if on_check is not None:
                on_check(c)

    data = run_cases(quick, check)
    return ValidationReport(render_report(data, out_dir), checks)
