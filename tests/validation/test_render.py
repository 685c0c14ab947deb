"""The validation report as records plus a renderer: table rows from hand-made records,
the packaged two-balls example, edits on the parsed document, and no dependence on the
current folder or on the source tree."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.validation import render
from tetcontact.validation.cases import (
    ComplianceRow,
    ComplianceStudy,
    ConvergenceStudy,
    HertzOutcome,
    HertzRow,
    PatchResult,
    PoissonRow,
    TwoBallsComparison,
    TwoBallsRun,
    ValidationData,
    richardson,
    two_balls_comparison,
)
from tetcontact.validation.checks import two_balls_check
from tetcontact.validation.example import edit_document, example_document, two_balls_scenario
from tetcontact.validation.hertz import HertzCase, HertzResult

REPO = Path(__file__).resolve().parents[2]


def _cells(line: str) -> int:
    """Number of cells of a markdown table row."""
    return line.strip().count("|") - 1


# --------------------------------------------------------------------------- records


def _hertz_outcome() -> HertzOutcome:
    case = HertzCase("plane", 2, 0.3, fine=0.002, coarse=0.015, zone=0.014)
    d = np.array([1e-3, 2e-3])
    r = HertzResult(case, d, force=np.array([562.2, 1600.0]), radius=np.array([6.67e-3, 9.9e-3]),
                    rmax=np.array([7e-3, 1e-2]),
                    pressure_r=[(np.array([0.0, 3e-3, 6e-3]), np.array([2e6, 1.8e6, 1e6]))] * 2,
                    compliance=np.array([6.3e-8, 6.3e-8]), penetration=0.0, max_pull=0.0,
                    h=0.004, nodes=8390, seconds=12.3, iterations=7, frozen=0, relaxed=0,
                    a_fit=np.array([7.18e-3, 1e-2]), p0_fit=np.array([2.0e6, 2.9e6]))
    rows = (HertzRow(1e-3, 562.2, 518.0, 545.9, 561.0, 6.67e-3, 7.07e-3, 7.18e-3, 540.0,
                     2.0e6, 1.99e6),
            HertzRow(2e-3, 1600.0, 1465.0, 1550.0, 1590.0, 9.9e-3, 1e-2, 1e-2, 1500.0,
                     2.9e6, 2.8e6))
    return HertzOutcome(r, rows)


def _history(force_x, contact):
    n = len(force_x)
    h = np.zeros(n, dtype=[("step", float), ("time", float), ("contact_nodes", float),
                           ("force_x", float)])
    h["step"] = h["time"] = np.arange(1, n + 1)
    h["force_x"], h["contact_nodes"] = force_x, contact
    return h


def _two_balls() -> TwoBallsComparison:
    pts = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    tets = np.array([[0, 1, 2, 3]])

    def run(form, scale):
        return TwoBallsRun(form, _history(-scale * np.arange(10.0), np.arange(10) * 3),
                           {"status": "done"}, pts, tets, np.array([1e6 * scale]))

    return TwoBallsComparison(0.015, 10, run("paper", 2.0), run("frictionless", 1.5),
                              pts + [2.0, 0.0, 0.0], tets)


def _convergence(path_force) -> ConvergenceStudy:
    hs = np.array([0.006, 0.0042, 0.003, 0.002, 0.00133])
    F = np.array([580.0, 570.0, 564.0, 562.2, 561.5])
    AF = np.array([7.5e-3, 7.3e-3, 7.2e-3, 7.18e-3, 7.17e-3])
    return ConvergenceStudy(hs, np.array([900, 2000, 4000, 8390, 20000]), F, AF - 5e-4, AF,
                            518.0, 545.9, 561.0, richardson(F[-3:], hs[-3:]),
                            richardson(AF[-3:], hs[-3:]), path_force)


# --------------------------------------------------------------------------- tables


def test_patch_row():
    lines = render.patch_lines((PatchResult(1, "tet4", 812, 1.8e-14, 2e-15, 3e-15, 0.0, 4e-14,
                                            0.0),))
    assert "| tet4 | 812 | 1.8e-14 | 2.0e-15 | 3.0e-15 | 0.0e+00 | 4.0e-14 | 0.0e+00 |" in lines
    header = next(x for x in lines if x.startswith("| element"))
    assert _cells(header) == 8


def test_hertz_rows_first_carries_the_case_columns():
    lines = render.hertz_table_lines((_hertz_outcome(),))
    assert lines[2] == ("| plane, tet10, nu=0.3, h=2 mm | 8390 | 1 | 562.2 | 518.0 | +8.5% | "
                        "545.9 | +3.0% | 561.0 | **+0.2%** | 6.67 | 7.07 | -0.20 | 7.18 | "
                        "+4.1% | +0.5% | 0.0e+00 | 0 | 7 | 0 | 0 | 12 |")
    assert lines[3].startswith("| plane, tet10, nu=0.3, h=2 mm | 8390 | 2 | 1600.0 | 1465.0 | "
                               "+9.2% | 1550.0 | +3.2% | 1590.0 | **+0.6%** | 9.90 | 10.00 |")
    assert lines[3].endswith("| | | | | | |")
    assert {_cells(x) for x in lines} == {22}


def test_compliance_row_bolds_the_reference_mesh():
    study = ComplianceStudy((0.003, 0.002, 0.0015),
                            (ComplianceRow(0.3, 0.05, (6.1e-8, 6.3e-8, 6.35e-8), 545.0, 546.0,
                                           8.5e-8),))
    lines = render.compliance_lines(study)
    assert ("| 0.3 | 50 | 6.100e-08 | 6.300e-08 | **6.350e-08** | +0.18% | 8.50e-08 |"
            in lines)
    header = next(x for x in lines if x.startswith("| nu"))
    assert "c, tet10 h_c=1.5 mm [m/N]" in header and _cells(header) == 7


def test_poisson_rows_and_summary():
    rows = tuple(PoissonRow(t, nu, 562.2 + i, 518.0, 545.9, 0.026, 561.0)
                 for i, (t, nu) in enumerate((t, nu) for t in ("plane", "sphere")
                                             for nu in (0.0, 0.15, 0.3, 0.4, 0.49)))
    lines = render.poisson_lines(rows)
    assert "| plane | 0.3 | 564.2 | 518.0 | 545.9 | +3.35% | +2.60% | 561.0 | +0.57% |" in lines
    # nu = 0.3: rows 2 (plane) and 7 (sphere): 564.2 and 569.2 N
    assert "from +3.4% and +4.3% against Hertz + body to +0.57% and +1.46%" in lines[-1]


def test_two_balls_rows_every_fifth_of_the_run():
    lines = render.two_balls_table_lines(_two_balls())
    rows = [x for x in lines if x.startswith("| ") and x[2].isdigit()]
    assert [x.split(" | ")[0] for x in rows] == ["| 2", "| 4", "| 6", "| 8", "| 10"]
    assert rows[-1] == "| 10 | -18.0 | -13.5 | 27 | 27 |"
    assert "Gmsh size 15 mm, 10 steps" in lines[0]


@pytest.mark.parametrize("path_force", [None, 562.25])
def test_convergence_rows(path_force):
    lines = render.convergence_lines(_convergence(path_force))
    assert "| 2 | 8390 | 562.20 | +0.21% | 6.680 | 7.180 |" in lines
    if path_force is None:
        assert lines[-1].startswith("\nObserved order")
    else:
        assert "through 0.25 and 0.5 mm (the results table, 562.250 N)" in lines[-1]


def test_richardson_recovers_order_and_limit():
    h = np.array([0.0045, 0.003, 0.002])
    q, lim = richardson(100.0 + 3e4 * h ** 2, h)
    assert q == pytest.approx(2.0, rel=1e-9) and lim == pytest.approx(100.0, rel=1e-12)
    assert all(np.isnan(richardson(np.array([1.0, 2.0, 1.5]), h)))


def test_render_report_from_another_folder(tmp_path, monkeypatch):
    """The whole report from records only, written where it is told, not in the cwd."""
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    data = ValidationData(
        quick=False, patch=(PatchResult(2, "tet10", 3000, 4e-14, 1e-15, 1e-15, 0.0, 1e-14, 0.0),),
        hertz=(_hertz_outcome(),), compliance=ComplianceStudy((0.0015,), (
            ComplianceRow(0.3, 0.05, (6.3e-8,), float("nan"), 546.0, 8.5e-8),)),
        two_balls=_two_balls(),
        poisson=tuple(PoissonRow(t, nu, 562.0, 518.0, 545.9, 0.026, 561.0)
                      for t in ("plane", "sphere") for nu in (0.0, 0.15, 0.3, 0.4, 0.49)),
        convergence=_convergence(562.25), seconds=3.0)
    out = tmp_path / "report"
    path = render.render_report(data, out)
    assert path == out / "validation.md"
    text = path.read_text()
    for heading in ("## Contact patch test", "## Hertz contact", "## Poisson's ratio sweep",
                    "## Convergence", "## The paper's scheme vs frictionless: two balls"):
        assert heading in text
    assert "Generated by `tetcontact validate` (full mode)" in text
    for name in ("hertz_force_radius.png", "hertz_pressure.png", "convergence.png",
                 "two_balls.png", "two_balls_section_paper.png",
                 "two_balls_section_frictionless.png"):
        assert (out / "validation" / name).stat().st_size > 0
        assert f"(validation/{name})" in text
    assert list(cwd.iterdir()) == []


# --------------------------------------------------------------------------- the example


def test_packaged_example_is_examples_two_balls():
    packaged = resources.files("tetcontact").joinpath("examples").joinpath("two_balls.toml")
    assert packaged.read_bytes() == (REPO / "examples" / "two_balls.toml").read_bytes()


def test_pyproject_ships_the_example_as_package_data():
    import tomllib

    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert "examples/*.toml" in cfg["tool"]["setuptools"]["package-data"]["tetcontact"]


def test_edits_apply_whatever_the_example_says():
    """The old text edit replaced the literals 'size = 0.00328' and 'steps = 25': an example
    with other numbers ran unedited (full-size meshes, 25 steps) without a word."""
    doc = example_document()
    doc["source"]["mesh"]["size"] = 0.004
    doc["target"]["mesh"]["size"] = 0.0041
    doc["run"]["steps"] = 30
    s = two_balls_scenario(0.015, 8, "frictionless", doc)
    assert s.source.mesh.params["size"] == s.target.mesh.params["size"] == 0.015
    assert (s.run.steps, s.run.snapshots, s.run.formulation) == (8, (), "frictionless")
    assert doc["run"]["steps"] == 30  # the caller's document is not changed


def test_an_edit_of_a_missing_key_is_refused():
    doc = example_document()
    doc["target"]["mesh"] = {"file": "target.msh"}
    with pytest.raises(InputError, match=r"no key target\.mesh\.size to set \(two_balls"):
        two_balls_scenario(0.015, 8, "paper", doc)
    with pytest.raises(InputError, match=r"no key run\.nothing\.here"):
        edit_document(doc, {"run.nothing.here": 1}, "x.toml")


def test_a_missing_packaged_example_is_one_line():
    with pytest.raises(InputError, match=r"packaged example nothing\.toml is missing .*"
                                         r"\(tetcontact/examples/nothing\.toml\)"):
        example_document("nothing.toml")


def test_example_read_from_an_installed_copy(tmp_path):
    """The package copied alone (as a wheel installs it, without the source tree's
    examples/ beside it) still finds its example; the old lookup by parents[3] refused."""
    site = tmp_path / "site"
    shutil.copytree(REPO / "src" / "tetcontact", site / "tetcontact",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    code = ("import tetcontact; from tetcontact.validation.example import two_balls_scenario; "
            "s = two_balls_scenario(0.015, 8, 'paper'); "
            "print(tetcontact.__file__, s.source.mesh.params['size'], s.run.steps)")
    env = {**os.environ, "PYTHONPATH": str(site)}
    res = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    where, size, steps = res.stdout.split()
    assert Path(where).is_relative_to(site) and (float(size), int(steps)) == (0.015, 8)


def test_two_balls_case_runs_from_another_folder(tmp_path, monkeypatch):
    """Both formulations of the packaged example, coarse, run from an unrelated cwd; no
    file is left there."""
    monkeypatch.chdir(tmp_path)
    tb = two_balls_comparison(0.02, 6)
    assert two_balls_check(tb).passed
    assert len(tb.paper.history) == len(tb.frictionless.history) == 6
    assert list(tmp_path.iterdir()) == []
