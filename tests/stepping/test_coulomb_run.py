"""Coulomb friction through the run path (scenario TOML, ``tetcontact run``): a tet10
hemisphere dragged into gross sliding has |F_t| / F_n = mu with no pulling contact node;
a block pressed, dragged, held, dragged back and lifted runs to the end, the hold inside
the cone."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tetcontact.cli import main

# A tet10 hemisphere (R = 20 mm, pole 0.1 mm above a rigid plate, 2 mm elements within
# 5 mm of the pole), pressed by 0.4 mm in step 1, then its flat face dragged along +x by
# 0.5 mm per step: step 2 starts the slide, step 3 is gross sliding.
HEMISPHERE = """\
[run]
formulation = "coulomb"
friction = 0.4
dt = 1.0
steps = 3
solver = "superlu"

[target]
mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.01 }

[source]
mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0201], radius = 0.02, axis = [0.0, 0.0, -1.0], size = 0.01, refine = { point = [0.0, 0.0, 0.0], radius = 0.005, size = 0.002 } }
material = { E = 5.0e7, nu = 0.3 }
element = "tet10"

[[source.boundary]]
select = { group = "flat" }
velocity = { x = [[0.0, 0.0], [1.0, 0.0], [1.0, 5e-4]], y = 0.0, z = [[0.0, -5e-4], [1.0, -5e-4], [1.0, 0.0]] }
"""

# A tet4 block on a rigid plate: pressed by 0.1 mm in steps 1-2, dragged along +x by
# 0.1 mm per step in steps 3-6 (gross sliding from step 4), held in steps 7-8, dragged
# back by 0.1 mm per step in steps 9-10, lifted by 40 um per step in steps 11-14 (off the
# plate in step 14).
BLOCK = """\
[run]
formulation = "coulomb"
friction = 0.3
dt = 1.0
steps = 14
solver = "superlu"

[target]
mesh = { shape = "box", lower = [-0.01, -0.01, -0.01], upper = [0.05, 0.04, 0.0], size = 0.01 }

[source]
mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.03, 0.03, 0.02], size = 0.01 }
material = { E = 5.0e7, nu = 0.3 }
element = "tet4"

[[source.boundary]]
select = { group = "zmax" }
velocity = { x = [[0.0, 0.0], [2.0, 0.0], [2.0, 1e-4], [6.0, 1e-4], [6.0, 0.0], [8.0, 0.0], [8.0, -1e-4], [10.0, -1e-4], [10.0, 0.0]], y = 0.0, z = [[0.0, -5e-5], [2.0, -5e-5], [2.0, 0.0], [10.0, 0.0], [10.0, 4e-5]] }
"""


def _run(tmp_path: Path, text: str, capsys) -> tuple[int, str, list[dict[str, float]], dict]:
    case = tmp_path / "case.toml"
    case.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(case), "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    with open(out / "history.csv", newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return code, err, rows, json.loads((out / "summary.json").read_text())


def _ratio(row: dict[str, float]) -> float:
    return (row["force_x"] ** 2 + row["force_y"] ** 2) ** 0.5 / row["force_z"]


@pytest.mark.slow  # about 30 s: three tet10 steps of some 20 solves each
def test_gross_sliding_hemisphere_force_ratio_is_mu(tmp_path, capsys):
    code, err, rows, summary = _run(tmp_path, HEMISPHERE, capsys)
    # before the release of pulling nodes: step 3 kept a node pulling (-0.15 N; the
    # ratio 0.40065) and the certificate stopped the run, exit 3
    assert code == 0, err
    assert [r["tensile_ratio"] for r in rows] == [0.0] * 3
    assert _ratio(rows[2]) == pytest.approx(0.4, rel=1e-4)
    assert rows[2]["force_x"] < 0.0  # dragged along +x: the plate holds it back
    assert summary["friction"]["stick_nodes"] == 0  # every contact node slides
    assert max(r["cone_violation"] for r in rows) <= 1e-6


def test_press_drag_hold_reverse_unload_runs_to_the_end(tmp_path, capsys):
    code, err, rows, summary = _run(tmp_path, BLOCK, capsys)
    # before the stick/slip hysteresis: step 7 (the first hold) stopped, exit 3, with 16
    # nodes changing between stick and slip
    assert code == 0, err
    mu = 0.3
    assert _ratio(rows[5]) == pytest.approx(mu, rel=1e-4)  # gross sliding before the hold
    for k in (6, 7):  # the hold: inside the cone, the drag's force kept
        assert _ratio(rows[k]) <= mu * (1 + 1e-6)
        assert rows[k]["force_x"] == pytest.approx(rows[5]["force_x"], rel=1e-4)
    outer = summary["friction"]["outer_iterations"]
    assert max(outer[6:8]) <= 3  # nothing moves: the sets settle at once
    assert rows[9]["force_x"] > 0.0  # dragged back: the friction force turned
    assert _ratio(rows[9]) <= mu * (1 + 1e-6)
    assert rows[12]["force_z"] < rows[9]["force_z"]  # lifting unloads
    assert rows[13]["contact_nodes"] == 0.0 and rows[13]["force_z"] == 0.0
    assert max(r["tensile_ratio"] for r in rows) == 0.0
    assert max(r["cone_violation"] for r in rows) <= 1e-6
