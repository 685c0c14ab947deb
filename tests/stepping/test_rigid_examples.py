"""examples/indenter_force.toml and examples/seal.toml at a coarse size, through the
scenario loader: the indenter carries the requested force in and out of the rubber block
(friction), the seal's plate is placed by its velocity tables and its friction stays in
the cone."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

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


def test_the_seal_example_squeezes_and_shears_with_friction(tmp_path):
    path = _coarse(tmp_path, "seal.toml", {"size = 0.0015 }": "size = 0.003 }"},
                   "steps = 5->steps = 3")
    path.write_text(path.read_text().replace("snapshots = [2.0, 5.0]", "snapshots = [3.0]"))
    out = tmp_path / "out"
    run_scenario(load_scenario(path), out, quiet=True)
    h = read_results(out).history
    np.testing.assert_allclose(h["plate_uz"], [-4.5e-4, -9e-4, -9e-4], rtol=1e-12)
    np.testing.assert_allclose(h["plate_ux"], [0.0, 0.0, 4e-4], atol=1e-15)
    assert np.all(h["plate_fz"] > 0.0) and h["plate_fx"][-1] < 0.0
    assert abs(h["plate_fx"][-1]) <= 0.2 * h["plate_fz"][-1] * (1.0 + 1e-6)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["friction"]["mu"] == 0.2
    assert s["friction"]["slip_nodes"] > 0
