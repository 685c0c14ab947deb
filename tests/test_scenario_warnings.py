"""tet4 near incompressibility: a run above nu = 0.45 warns once (stderr and summary.json)
with the locking factor measured in docs/scenario.md; tet10 never warns or is refused."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.scenario import (
    TET4_LOCKING,
    TET4_MAX_NU,
    TET4_WARN_NU,
    locking_warnings,
    parse_scenario,
)

ROOT = Path(__file__).resolve().parents[1]

CASE = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 1
solver = "superlu"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.01 }}

[source]
material = {{ E = 1.0e7, nu = {nu} }}
element = "{element}"

[source.mesh]
shape = "hemisphere"
center = [0.0, 0.0, 0.0202]
radius = 0.02
axis = [0.0, 0.0, -1.0]
size = 0.008

[[source.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = -4e-4 }}
"""


def _doc(nu: float, element: str = "tet4") -> dict:
    ball = {"shape": "sphere", "center": [0.2, 0.0, 0.0], "radius": 0.05, "size": 0.01}
    return {"run": {"formulation": "frictionless", "dt": 1.0, "steps": 1},
            "target": {"mesh": {**ball, "center": [0.0, 0.0, 0.0]}},
            "source": {"mesh": ball, "material": {"E": 5e7, "nu": nu}, "element": element,
                       "boundary": [{"select": {"surface": True},
                                     "velocity": {"x": -1e-3}}]}}


def _factors(message: str) -> tuple[float, float]:
    m = re.search(r"too large, ([0-9.]+) to ([0-9.]+) times tet10's", message)
    assert m, message
    return float(m.group(1)), float(m.group(2))


@pytest.mark.parametrize("nu", [0.3, 0.45])
def test_no_warning_up_to_nu_0_45(nu):
    assert locking_warnings(parse_scenario(_doc(nu))) == []


@pytest.mark.parametrize("nu", [0.45, 0.49, 0.495, 0.4999])
def test_tet10_never_warns_nor_is_refused(nu):
    sc = parse_scenario(_doc(nu, "tet10"))
    assert sc.source.element == "tet10" and locking_warnings(sc) == []


@pytest.mark.parametrize(("nu", "fine", "coarse"), [
    (0.49, TET4_LOCKING[3][1], TET4_LOCKING[3][2]),  # a measured point: its factors
    (0.495, TET4_LOCKING[4][1], TET4_LOCKING[4][2]),
    (0.46, (TET4_LOCKING[1][1] + TET4_LOCKING[2][1]) / 2,
     (TET4_LOCKING[1][2] + TET4_LOCKING[2][2]) / 2),  # half-way: the mean
])
def test_tet4_above_0_45_warns_with_the_measured_factor(nu, fine, coarse):
    (w,) = locking_warnings(parse_scenario(_doc(nu), "case.toml"))
    assert w.startswith(f"warning: tet4 elements lock in volume at nu = {nu:g} "
                        "(source.material.nu)")
    assert _factors(w) == tuple(sorted((round(fine, 2), round(coarse, 2))))
    assert 'set element = "tet10" (source.element)' in w


def test_the_factors_are_the_ones_the_docs_measured():
    text = (ROOT / "docs" / "scenario.md").read_text()
    section = text.split("### Volumetric locking of tet4")[1].split("\n## ")[0]
    rows = re.findall(r"^\| ([0-9.]+) \|(.*)\|$", section, re.M)
    table = {}
    for nu, rest in rows:
        cells = [c.strip() for c in rest.split("|")]
        t4f, t10f, t4c, t10c = (float(c) for c in cells[:4])
        table[float(nu)] = (round(t4f / t10f, 3), round(t4c / t10c, 3))
    assert table == {nu: (f, c) for nu, f, c in TET4_LOCKING}
    assert TET4_LOCKING[1][0] == TET4_WARN_NU and TET4_LOCKING[-1][0] == TET4_MAX_NU


def test_tet4_above_the_limit_is_still_refused():
    with pytest.raises(InputError, match="too close to 0.5 for tet4"):
        parse_scenario(_doc(0.496))


def test_named_bodies_are_warned_by_their_key():
    def body(name, x):
        return {"name": name, "kind": "deformable",
                "mesh": {"shape": "sphere", "center": [x, 0.0, 0.0], "radius": 0.05,
                         "size": 0.01},
                "material": {"E": 5e7, "nu": 0.49},
                "boundary": [{"select": {"surface": True},
                              "velocity": {"x": 0.0, "y": 0.0, "z": 0.0}}]}

    doc = {"run": {"dt": 1.0, "steps": 1}, "bodies": [body("a", 0.0), body("b", 0.2)],
           "contact": [{"pair": ["a", "b"], "formulation": "mortar"}]}
    doc["bodies"][0]["element"] = "tet10"
    (w,) = locking_warnings(parse_scenario(doc, "case.toml"))
    assert "(bodies[1].material.nu)" in w and "(bodies[1].element)" in w


@pytest.mark.parametrize(("element", "warned"), [("tet4", True), ("tet10", False)])
def test_a_run_prints_the_warning_once_and_keeps_it_in_the_summary(tmp_path, capsys,
                                                                   element, warned):
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(nu=0.49, element=element))
    out = tmp_path / "out"
    # was: exit 0 and not a word (tet4 at nu = 0.49 is ~1.2-1.3 times too stiff)
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "lock in volume" in line]
    summary = json.loads((out / "summary.json").read_text())
    locking = [w for w in summary["warnings"] if "lock in volume" in w]
    assert len(lines) == (1 if warned else 0) and len(locking) == len(lines)
    if warned:
        assert lines[0] == f"tetcontact: {locking[0]}"
        assert locking[0] == locking_warnings(parse_scenario(_doc(0.49)))[0]


MORTAR = """\
[run]
dt = 1.0
steps = 1

[[bodies]]
name = "low"
kind = "deformable"
material = { E = 1.0e7, nu = 0.49 }
element = "tet10"

[bodies.mesh]
shape = "hemisphere"
center = [0.0, 0.0, 0.0]
radius = 0.02
axis = [0.0, 0.0, 1.0]
size = 0.008

[[bodies.boundary]]
select = { group = "flat" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }

[[bodies]]
name = "up"
kind = "deformable"
material = { E = 1.0e7, nu = 0.49 }

[bodies.mesh]
shape = "hemisphere"
center = [0.0, 0.0, 0.0402]
radius = 0.02
axis = [0.0, 0.0, -1.0]
size = 0.008

[[bodies.boundary]]
select = { group = "flat" }
velocity = { x = 0.0, y = 0.0, z = -5e-4 }

[[contact]]
pair = ["low", "up"]
formulation = "mortar"
"""


def test_a_two_body_mortar_run_warns_once_for_its_tet4_body(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(MORTAR)
    out = tmp_path / "out"
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "lock in volume" in line]
    summary = json.loads((out / "summary.json").read_text())
    locking = [w for w in summary["warnings"] if "lock in volume" in w]
    # the tet4 body "up" (bodies[1]) warns, the tet10 body "low" does not
    assert len(lines) == 1 and locking == [lines[0].removeprefix("tetcontact: ")]
    assert "(bodies[1].material.nu)" in locking[0] and "(bodies[1].element)" in locking[0]


@pytest.mark.slow
def test_the_locking_benchmark_runs_in_smoke_mode(tmp_path):
    out = tmp_path / "locking.json"
    env = {**os.environ, "TETCONTACT_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "tet4_locking.py"),
                           "--smoke", "--out", str(out)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert [r["nu"] for r in data["rows"]] == [0.3, 0.49]
    for r in data["rows"]:  # the ratios are those of the forces as printed
        assert r["ratio_fine"] == round(r["tet4_fine"] / r["tet10_fine"], 3)
        assert f"| {r['nu']:g} | {r['tet4_fine']:.3f} |" in proc.stdout
