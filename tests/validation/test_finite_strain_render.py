"""The finite-strain section of validation.md and its check, on hand-made records."""

from __future__ import annotations

from tetcontact.validation.finite_strain import (
    CompressionRow,
    FiniteStrainStudy,
    finite_strain_check,
    finite_strain_lines,
)


def _study(p_fe: float = -46767602.84440987) -> FiniteStrainStudy:
    rows = (CompressionRow("tet4", False, 0.5, 160, 5, 21, p_fe, -46767602.84440982, 1e-15),
            CompressionRow("tet10", True, 0.5, 907, 2, 8, -68835414.26, -68835414.26, 4e-16))
    return FiniteStrainStudy(rows, 5.8e-8, 3.85e7, (4e-5, 0.588077, 0.588672, 0.025))


def test_rows_and_check():
    lines = finite_strain_lines(_study())
    table = [x for x in lines if x.startswith("| tet")]
    assert table[0].startswith("| tet4 | free | 160 | 5 | 21 | -46767602.84 |")
    assert table[1].startswith("| tet10 | confined | 907 | 2 | 8 |")
    assert any("-0.101 %" in x for x in lines)
    assert finite_strain_check(_study()).passed
    bad = finite_strain_check(_study(p_fe=-46767602.84440987 * (1 + 1e-7)))
    assert not bad.passed and "compression worst 1.0e-07" in bad.detail


def test_two_balls_rows_without_the_small_strain_runs():
    from dataclasses import replace

    from tetcontact.validation.finite_strain import TwoBallsNeoHookean

    tb = TwoBallsNeoHookean(0.01, 10, tuple(float(k) for k in range(1, 11)), (2,) * 10, 0,
                            0.4, 5.0, (1000, 900))
    lines = finite_strain_lines(replace(_study(), two_balls=tb))
    rows = [x for x in lines if x.startswith("| ") and x[2].isdigit()]
    assert rows == ["| 2 | - | - | 2.0 | 2 |", "| 4 | - | - | 4.0 | 2 |",
                    "| 6 | - | - | 6.0 | 2 |", "| 8 | - | - | 8.0 | 2 |",
                    "| 10 | - | - | 10.0 | 2 |"]
    assert any("Newton iterations per step 2.00 (max 2)" in x for x in lines)


def _convergence(finals):
    from tetcontact.validation.finite_strain import MeshConvergence, TwoBallsNeoHookean

    runs = tuple(TwoBallsNeoHookean(h, 2, (1.0, f), (3, 5), 0, 0.5, 1.0, (n, n + 1))
                 for h, f, n in zip((0.012, 0.008485, 0.006), finals, (10, 20, 40),
                                    strict=True))
    return MeshConvergence(2 ** 0.5, runs)


def test_mesh_convergence_order_and_rows():
    import math

    from tetcontact.validation.finite_strain import mesh_convergence_lines

    mc = _convergence((100.0, 90.0, 85.0))  # d1 = -10, d2 = -5: p = ln 2 / ln sqrt(2) = 2
    assert mc.shrinking and mc.monotone and math.isclose(mc.order, 2.0)
    lines = mesh_convergence_lines(mc)
    rows = [x for x in lines if x.startswith("| ") and x[2].isdigit()]
    assert rows == ["| 12 | 10 / 11 | 100.0 | - | 4.00 (5) | 0 | 1 |",
                    "| 8.485 | 20 / 21 | 90.0 | -10.0 | 4.00 (5) | 0 | 1 |",
                    "| 6 | 40 / 41 | 85.0 | -5.0 | 4.00 (5) | 0 | 1 |"]
    assert any("observed order p = ln(|d1| / |d2|) / ln(r) = 2.00" in x for x in lines)
    assert any("F_x at t = 2 s" in x for x in lines)
    assert not any("locking" in x for x in lines)


def test_mesh_convergence_gives_no_order_when_the_differences_grow():
    from dataclasses import replace

    from tetcontact.validation.finite_strain import finite_strain_lines

    mc = _convergence((100.0, 95.0, 85.0))  # |d2| = 10 > |d1| = 5, both falling
    assert not mc.shrinking and mc.order is None
    assert "not in the asymptotic range" in mc.verdict
    lines = finite_strain_lines(replace(_study(), convergence=mc))
    assert any("no observed order" in x and "locking" in x for x in lines)
    osc = _convergence((100.0, 90.0, 95.0))  # shrinks, changes sign
    assert osc.shrinking and not osc.monotone and "indicative only" in osc.verdict


def test_mesh_convergence_names_locking_only_for_a_force_falling_ever_faster():
    from tetcontact.validation.finite_strain import mesh_convergence_lines

    rising = mesh_convergence_lines(_convergence((85.0, 90.0, 100.0)))
    assert any("no observed order" in x for x in rising)
    assert not any("locking" in x for x in rising)
