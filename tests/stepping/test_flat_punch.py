"""Tunnelling checks through the run path (``tetcontact run``).

A cylinder block (R = 10 mm, 10 mm tall), its bottom face driven up 0.1 mm per step
against a held rigid flat punch 20 mm tall whose face touches the block's top and whose
rim lies on the block's top rim nodes (1 um outside them, radially): the rim nodes slide
off the face past the rim and rise, their paths cut the rim's corner. Before the step's
check told such a path from one through the punch, the run stopped at step 1 (exit 3,
"passed through the target within one step and out again"). A block carried through a
thin plate in one step with the step-size rule switched off must still stop (exit 3).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.mesh.generate import generate_cached

RB, RP, SIZE = 0.01, 0.010001, 0.0025  # block and punch radii, element size [m]
BLOCK = dict(base=(0.0, 0.0, -0.01), axis=(0.0, 0.0, 0.01), radius=RB, size=SIZE)
PUNCH = dict(base=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 0.02), radius=RP, size=SIZE)


def _mesh_toml(params: dict) -> str:
    return (f'{{ shape = "cylinder", base = {list(params["base"])}, '
            f'axis = {list(params["axis"])}, radius = {params["radius"]}, '
            f'size = {params["size"]} }}')


def _punch_case(steps: int, rise: float) -> str:
    """The flat-punch scenario: ``steps`` steps of ``rise`` [m] (dt = 1 s)."""
    return f"""\
[run]
formulation = "frictionless"
dt = 1.0
steps = {steps}
solver = "superlu"

[target]
mesh = {_mesh_toml(PUNCH)}

[source]
mesh = {_mesh_toml(BLOCK)}
material = {{ E = 1.0e7, nu = 0.3 }}
element = "tet4"

[[source.boundary]]
select = {{ group = "bottom" }}
velocity = {{ x = 0.0, y = 0.0, z = {rise} }}
"""


def _run(tmp_path: Path, name: str, text: str) -> tuple[int, dict]:
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    out = tmp_path / name
    code = main(["run", str(case), "-o", str(out), "--quiet"])
    return code, json.loads((out / "summary.json").read_text())


def test_the_punch_rim_lies_on_the_block_nodes():
    # the case below is the one meant: each rim node of the block's top is 1 um inside
    # a rim vertex of the punch's face (both circles divided alike from their seam)
    X = generate_cached("cylinder", **BLOCK).points
    P = generate_cached("cylinder", **PUNCH).points
    rim_b = X[(np.abs(X[:, 2]) < 1e-12) & (np.abs(np.hypot(X[:, 0], X[:, 1]) - RB) < 1e-9)]
    rim_p = P[(np.abs(P[:, 2]) < 1e-12) & (np.abs(np.hypot(P[:, 0], P[:, 1]) - RP) < 1e-9)]
    assert len(rim_b) == len(rim_p) >= 20
    gap = np.linalg.norm(rim_b[:, None, :] - rim_p[None, :, :], axis=2).min(axis=1)
    assert gap == pytest.approx(np.full(len(rim_b), RP - RB), abs=1e-12)


def test_flat_punch_rim_nodes_sliding_off_do_not_stop_the_run(tmp_path, capsys):
    code, s = _run(tmp_path, "coarse", _punch_case(3, 1e-4))
    assert code == 0, capsys.readouterr().err
    assert s["status"] == "done" and s["steps_completed"] == 3
    assert s["final_contact_nodes"] > 0
    # the same final displacement (0.3 mm) in steps of 0.025 mm: the frictionless
    # solution at a time depends on the displacement then and its active set only, and
    # with the same active set (the rim nodes released, the rest of the face in contact)
    # the problem is linear: the forces agree to round-off (measured: equal to the bit)
    code, fine = _run(tmp_path, "fine", _punch_case(12, 2.5e-5))
    assert code == 0, capsys.readouterr().err
    fz, fz_fine = s["final_force"][2], fine["final_force"][2]
    # the punch pushes the block down, a little harder than a uniaxial bar (E A d / L,
    # 94.2 N; the clamped bottom face stiffens it)
    bar = 1.0e7 * np.pi * RB ** 2 * 3e-4 / 0.01
    assert bar < -fz < 1.05 * bar
    assert fz == pytest.approx(fz_fine, rel=1e-9)


def test_a_block_carried_through_a_thin_plate_stops_the_run(tmp_path, capsys, monkeypatch):
    # a 4 mm block 1 mm above a 2 mm plate carried 8 mm down in one step ends wholly below
    # it: no node is inside the plate at the end, only the paths show it. The step-size
    # rule (switched off here) splits such a step; the check after the step is its net
    plate = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 1
solver = "superlu"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.002], upper = [0.03, 0.03, 0.0], size = 0.006 }}

[source]
mesh = {block}
material = {{ E = 5.0e7, nu = 0.3 }}
element = "tet4"

[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ x = 0.0, y = 0.0, z = {vz} }}
"""
    block = ('{ shape = "box", lower = [-0.002, -0.002, 0.001], '
             'upper = [0.002, 0.002, 0.005], size = 0.002 }')
    from tetcontact.stepping import frictionless

    # 1.1 mm in one step, more than half the plate: split, the block stops on the plate
    code, s = _run(tmp_path, "split", plate.format(block=block, vz=-0.0011))
    assert code == 0, capsys.readouterr().err
    assert s["status"] == "done" and s["final_contact_nodes"] > 0
    monkeypatch.setattr(frictionless, "count_substeps", lambda *a: 1)
    capsys.readouterr()
    code, s = _run(tmp_path, "tunnelled", plate.format(block=block, vz=-0.008))
    err = capsys.readouterr().err
    assert code == 3, err
    assert "passed through the target within one step and out again" in err
    assert s["status"] == "failed" and s["steps_completed"] == 0
