"""benchmarks/mem_model.py's fit: the per-rank memory model a + b m + c m / P recovered
from runs that follow it exactly, and the slope alone from runs on one rank count."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import mem_model  # noqa: E402


def _run(case, tets, ranks, peak):
    return {"case": case, "exit": 0, "tets": tets, "ranks": ranks,
            "per_rank": [{"rss_mb": peak}] * ranks}


def test_fit_recovers_the_model():
    a, b, c = 250.0, 0.4 / 1024, 3.1 / 1024  # MB, MB per tet
    runs = [_run("paper", m, P, a + b * m + c * m / P)
            for m, P in [(1e5, 1), (1e5, 2), (1e6, 2)]]
    f = mem_model.fit(runs)["paper"]
    assert f["a_mb"] == pytest.approx(250.0, abs=1e-3)
    assert f["b_kb_per_tet"] == pytest.approx(0.4, abs=1e-3)
    assert f["c_kb_per_tet"] == pytest.approx(3.1, abs=1e-3)


def test_fit_on_one_rank_count_gives_the_slope():
    runs = [_run("neo", m, 2, 300.0 + m * 2.5 / 1024) for m in (1.5e5, 3.5e5)]
    f = mem_model.fit(runs)["neo"]
    assert f["slope_kb_per_tet_at_P2"] == pytest.approx(2.5, abs=1e-3)
    assert f["a_mb"] == pytest.approx(300.0, abs=1e-3)


def test_failed_runs_are_left_out():
    runs = [_run("coulomb", 1e5, 2, 500.0), _run("coulomb", 2e5, 2, 800.0),
            dict(_run("coulomb", 3e5, 2, 9e9), exit=3)]
    assert mem_model.fit(runs)["coulomb"]["points"] == [[100000, 2, 500], [200000, 2, 800]]
