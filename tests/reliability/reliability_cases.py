"""Scenarios, mesh files and checks shared by the reliability tests (no fixtures here)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np

from tetcontact.cli import main

# Coarse two balls (R = 0.05 m, element size 0.02 m): a run of a few steps takes ~1 s.
CASE = """\
[run]
formulation = "paper"
dt = 1.0
steps = 4
snapshots = [2.0]
solver = "superlu"
max_contact_iterations = 5

[target]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }

[source]
mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.02 }
material = { E = 5.0e7, nu = 0.3 }
element = "tet4"

[[source.boundary]]
select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
velocity = { x = -0.002, y = 0.0, z = 0.0 }
"""

TARGET_SHAPE = 'mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }'
SOURCE_SHAPE = ('mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, '
                'size = 0.02 }')

# Two tets sharing a face (Gmsh 2.2 ASCII), a physical triangle "top".
TWO_TETS = """$MeshFormat
2.2 0 8
$EndMeshFormat
$PhysicalNames
1
2 1 "top"
$EndPhysicalNames
$Nodes
5
1 0 0 0
2 1 0 0
3 0 1 0
4 0 0 1
5 1 1 1
$EndNodes
$Elements
3
1 2 2 1 1 2 3 4
2 4 2 7 1 1 2 3 4
3 4 2 7 1 2 3 4 5
$EndElements
"""


def write_case(folder: Path, text: str = CASE, name: str = "case.toml") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path


def run_main(argv: list[str], capsys) -> tuple[int, str]:
    """``main(argv)`` in-process; returns (exit code, stderr) after checking stderr is
    exactly one ``tetcontact: error:`` line without a traceback (when the code is not 0)."""
    code = main(argv)
    err = capsys.readouterr().err
    if code != 0:
        assert_one_error_line(err)
    return code, err.strip()


def assert_one_error_line(err: str) -> None:
    # warnings of the run (e.g. the small-strain one) may precede the one error line
    lines = [ln for ln in err.splitlines()
             if ln.strip() and not ln.startswith("tetcontact: warning: ")]
    assert len(lines) == 1, err
    assert lines[0].startswith("tetcontact: error: "), err
    assert "Traceback" not in err, err


def run_cli(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tetcontact.cli", *args], capture_output=True,
                          text=True, **kw)


def history_rows(out: Path) -> list[list[str]]:
    with open(out / "history.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    assert header[0] == "step" and header[-1] == "solve_seconds"
    for r in data:
        assert len(r) == len(header), r
        [float(v) for v in r]
    return data


def pvd_files(out: Path) -> list[str]:
    """The source series listed in results.pvd (part 0; the target is part 1 at every time)."""
    root = ET.parse(out / "results.pvd").getroot()
    sets = list(root.iter("DataSet"))
    source = [d for d in sets if d.get("part") == "0"]
    assert [d.get("file") for d in sets if d.get("part") != "0"] == ["target.vtu"] * len(source)
    return [d.get("file") for d in source]


def check_consistent(out: Path, steps_done: int, status: str) -> dict:
    """Every file in OUT parses and they agree on ``steps_done`` completed steps."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status, summary
    assert summary["last_good_step"] == steps_done, summary
    rows = history_rows(out)
    assert [int(r[0]) for r in rows] == list(range(1, steps_done + 1))
    files = pvd_files(out)
    assert files == [f"source_{k:04d}.vtu" for k in range(steps_done + 1)], files
    on_disk = sorted(p.name for p in out.glob("source_*.vtu"))
    assert on_disk == files
    for name in [*files, "target.vtu"]:
        m = meshio.read(out / name)
        assert len(m.points) > 0
    return summary


def vtu_arrays(path: Path) -> dict[str, np.ndarray]:
    m = meshio.read(path)
    arrays = {"points": m.points, "cells": m.cells[0].data}
    arrays.update({f"point:{k}": v for k, v in m.point_data.items()})
    arrays.update({f"cell:{k}": v[0] for k, v in m.cell_data.items()})
    return arrays


def history_without_timing(out: Path) -> list[list[str]]:
    return [r[:-1] for r in history_rows(out)]
