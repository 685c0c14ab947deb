"""examples/indenter_force.toml and examples/seal.toml at a coarse size, through the
scenario loader: the indenter carries the requested force in and out of the rubber block
(friction); the O-ring section's plate and floor are placed by their velocity tables, its
three pairs stay in the cone, its supports hold the in-plane rigid modes at the axis line and
the midplane only, and its squeeze force is within 1.5 times Lindley's (0.5 mm, slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _coarse(tmp_path: Path, name: str, sizes: dict[str, str], steps: str) -> Path:
    text = (EXAMPLES / name).read_text()
    for fine, coarse in sizes.items():
        assert fine in text
        text = text.replace(fine, coarse)
    text = text.replace(steps.split("->")[0], steps.split("->")[1])
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_force_controlled_indenter_example_carries_its_force(tmp_path):
    """The sphere pushed into the Neo-Hookean block with friction and unloaded (2 mm
    elements, every 2 s): it carries the requested force at each step (to 1e-8), goes in
    and comes back out, the balance and the cone in the certificate."""
    path = _coarse(tmp_path, "indenter_force.toml",
                   {"radius = 0.006, size = 0.0008": "radius = 0.006, size = 0.002",
                    "radius = 0.007, size = 0.0008": "radius = 0.007, size = 0.002"},
                   "dt = 1.0\nsteps = 6->dt = 2.0\nsteps = 3")
    sc = load_scenario(path)
    out = tmp_path / "out"
    run_scenario(sc, out, quiet=True)
    h = read_results(out).history
    # the table: 30 N at 3 s, 1 N at 6 s, along -z
    requested = np.interp(h["time"], [0.0, 3.0, 6.0], [0.0, 30.0, 1.0])
    np.testing.assert_allclose(requested, [20.0, 61.0 / 3.0, 1.0], rtol=1e-12)
    assert np.all(h["block-indenter_contact_nodes"] > 0)
    np.testing.assert_allclose(h["indenter_fz"], requested, rtol=1e-8)
    np.testing.assert_allclose(h["indenter_fz"], -h["block-indenter_force_z"], rtol=1e-8)
    uz = h["indenter_uz"]
    assert uz[1] < uz[0] < -2e-4 and uz[2] > uz[1]  # in, then out (unloaded to 1 N)
    assert h["residual_ratio"].max() < 1e-8
    assert h["block-indenter_cone_violation"].max() <= 1e-6
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["friction"]["mu"] == 0.5


def _lindley(c: float, E: float, D: float, L: float) -> float:
    """Lindley's squeeze force of an incompressible O-ring cord [N]: F / L = E D (1.25 c^1.5
    + 50 c^6) at the squeeze c (fraction of the cord diameter D [m]; E [Pa], L [m])."""
    return E * D * L * (1.25 * c ** 1.5 + 50.0 * c ** 6)


_PAIRS = ("ring-floor", "ring-flank", "ring-plate")
_SQUEEZE = np.array([0.05, 0.1, 0.15, 0.2])  # at the end of steps 1 to 4


def _seal_run(tmp_path: Path, size: str, steps: int):
    """examples/seal.toml at ``size`` [m] for its first ``steps`` steps; the results."""
    path = _coarse(tmp_path, "seal.toml", {"radius = 0.0025, size = 0.0005 }":
                                           f"radius = 0.0025, size = {size} }}"},
                   f"steps = 7->steps = {steps}")
    path.write_text(path.read_text().replace("snapshots = [4.0, 7.0]",
                                             f"snapshots = [{float(steps)}]"))
    out = tmp_path / "out"
    run_scenario(load_scenario(path), out, quiet=True)
    return read_results(out), json.loads((out / "summary.json").read_text())


def _held(res) -> tuple[np.ndarray, np.ndarray]:
    """The cord's reference coordinates [m] of the nodes held in x and z ``shape=(a, 3)``
    and of those held in z only ``shape=(b, 3)`` (displacement exactly 0 at the last
    VTU: no free node of the squeezed cord keeps a component at 0.0)."""
    body = res.body("ring")
    a = body.arrays(len(body) - 1)
    u, x = a["displacement"], a["points"]
    xz = (u[:, 0] == 0.0) & (u[:, 2] == 0.0)
    return x[xz], x[(u[:, 2] == 0.0) & ~xz]


def test_the_seal_example_squeezes_and_shears_with_friction(tmp_path):
    """The O-ring section at 1 mm elements, the squeeze (4 steps to 20 %) and the first
    shear step: the placements from the tables, every pair in the cone at every step,
    the plate's force the plate pair's, the squeeze force growing and of the order of
    Lindley's, the supports only the nodes near the axis (x, z) and on the midplane at
    x = -R (z), the plate dragging the cord against the flank."""
    res, s = _seal_run(tmp_path, "0.001", 5)
    h = res.history
    assert s["status"] == "done" and s["friction"]["mu"] == 0.2
    np.testing.assert_allclose(h["plate_uz"], -1.25e-4 * np.array([1, 2, 3, 4, 4]), rtol=1e-12)
    np.testing.assert_allclose(h["floor_uz"], 1.25e-4 * np.array([1, 2, 3, 4, 4]), rtol=1e-12)
    np.testing.assert_allclose(h["plate_ux"], [0.0, 0.0, 0.0, 0.0, 2e-4], atol=1e-15)
    pairs = _PAIRS
    for p in pairs:
        assert np.all(h[f"{p}_contact_nodes"] > 0), p
        assert np.all(h[f"{p}_tangential_force"]
                      <= 0.2 * h[f"{p}_normal_force"] * (1.0 + 1e-6)), p
    np.testing.assert_allclose(h["plate_fz"], -h["ring-plate_force_z"], rtol=1e-8)
    fz = h["plate_fz"]
    assert np.all(np.diff(fz[:4]) > 0.0)
    ratio = fz[:4] / _lindley(_SQUEEZE, 5.0e6, 0.005, 0.003)
    assert np.all((ratio > 1.2) & (ratio < 1.8)), ratio  # 1.48 to 1.58 (1 mm elements)
    # the supports: two nodes within 0.2 mm of the axis in x and z, the two seam nodes at
    # z = 0, x = -R in z (before, the 1.2 mm core: 6 nodes up to 0.53 mm from the axis)
    xz, z_only = _held(res)
    assert len(xz) == 2 and np.all(np.abs(xz[:, [0, 2]]) <= 2e-4)
    assert len(z_only) == 2 and np.all(np.abs(z_only[:, 2]) <= 1e-9)
    np.testing.assert_allclose(z_only[:, 0], -0.0025, rtol=1e-9)
    # they carry a small part of the squeeze along z (the 1 mm mesh is not symmetric)
    assert np.all(np.abs(sum(h[f"{p}_force_z"] for p in pairs)) < 0.2 * fz)
    # the shear: the plate drags the cord along +x against the flank
    assert h["ring-plate_force_x"][4] > 0.0 and h["ring-flank_force_x"][4] < 0.0
    assert abs(h["ring-flank_force_x"][4]) > abs(h["ring-flank_force_x"][3])
    assert h["ring-plate_tangential_force"][4] > 2.0 * h["ring-plate_tangential_force"][3]
    assert h["residual_ratio"].max() < 1e-8
    assert s["certificate"]["cone"]["worst"] <= 1e-6


@pytest.mark.slow
def test_the_seal_example_squeeze_force_at_full_size(tmp_path):
    """The O-ring section at its own 0.5 mm elements, the squeeze (4 steps to 20 %): the
    clamping force 1.4 to 1.5 times Lindley's from 10 % (1.66 at 5 %; the held 1.2 mm
    core it replaced gave 1.73 to 1.93), the supports carrying under 3 % of it along z
    (the squeeze is symmetric) and along x part of the flank's push (the groove is
    one-sided), the rest carried by the floor's and the plate's friction."""
    res, s = _seal_run(tmp_path, "0.0005", 4)
    h = res.history
    assert s["status"] == "done"
    fz = h["plate_fz"]
    ratio = fz / _lindley(_SQUEEZE, 5.0e6, 0.005, 0.003)
    assert np.all((ratio[1:] > 1.3) & (ratio[1:] < 1.55)) and ratio[0] < 1.8, ratio
    support_x = -sum(h[f"{p}_force_x"] for p in _PAIRS)
    support_z = -sum(h[f"{p}_force_z"] for p in _PAIRS)
    assert np.all(np.abs(support_z) < 0.03 * fz), support_z / fz
    flank = -h["ring-flank_force_x"]
    assert np.all((support_x > 0.0) & (support_x < flank)), (support_x, flank)
    xz, z_only = _held(res)
    assert len(xz) == 5 and np.all(np.abs(xz[:, [0, 2]]) <= 2e-4)
    assert len(z_only) == 3 and np.all(np.abs(z_only[:, 2]) <= 1e-9)
