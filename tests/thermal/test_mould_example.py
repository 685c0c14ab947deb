"""examples/mould.toml at a coarse size and two steps: a hot isothermal rigid mould (moving
by a velocity table) pressed onto a cooler insulated blank. Physical sense: the heat flows
from the mould into the part, the part's contact face warms at every node and step and
stays between the two initial temperatures, and the heat that crossed is the energy the
part stores (backward Euler: 1^T K = 0, so to round-off)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from tetcontact.fem.heat import capacity_matrix
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "mould.toml"


def _coarse(tmp_path: Path, steps: int) -> Path:
    text = EXAMPLE.read_text()
    assert "steps = 6" in text and "size = 0.0025" in text
    text = text.replace("steps = 6", f"steps = {steps}").replace("size = 0.0025", "size = 0.005")
    text = text.replace("snapshots = [1.0, 6.0]", f"snapshots = [{float(steps)}]")
    path = tmp_path / "mould.toml"
    path.write_text(text)
    return path


def test_mould_example_heats_the_part_and_balances_the_energy(tmp_path):
    doc = tomllib.loads(EXAMPLE.read_text())
    mould = next(b for b in doc["bodies"] if b["name"] == "mould")
    part = next(b for b in doc["bodies"] if b["name"] == "part")
    t_mould, t0 = mould["temperature"], part["temperature0"]
    m = part["material"]
    out = tmp_path / "out"
    run_scenario(load_scenario(_coarse(tmp_path, 2)), out, quiet=True)
    res = read_results(out)
    q = res.history["mould-part_heat_flow"]
    assert q.size == 2 and np.all(q > 0)  # from the mould into the part
    assert np.all(res.history["mould-part_contact_nodes"] > 0)
    b = res.body("part")
    rest = b.arrays(0)
    top = np.abs(rest["points"][:, 2] - 0.01) < 1e-9  # the contact face
    Cm = capacity_matrix(rest["points"], rest["cells"], m["density"] * m["heat_capacity"])
    ones = np.asarray(Cm.sum(axis=0)).ravel()
    prev = rest["temperature"]
    assert np.all(prev == t0)
    dt = doc["run"]["dt"]
    for k in (1, 2):
        T = b.arrays(k)["temperature"]
        assert np.all(T[top] > prev[top])  # every node of the face warms, every step
        assert T.min() >= t0 - 1e-9 and T.max() <= t_mould + 1e-9
        stored = float(ones @ (T - t0))  # int rho c (T - T0) dV [J]
        crossed = float(q[:k].sum() * dt)  # [J]
        assert abs(stored - crossed) <= 1e-10 * crossed, (k, stored, crossed)
        prev = T
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["thermal"]["coupling"] == "staggered"
    assert s["thermal"]["heat_flow_column"] == "mould-part_heat_flow"
