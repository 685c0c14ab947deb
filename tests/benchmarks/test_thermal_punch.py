"""The flat punch of ``benchmarks/peers/thermal_punch.py`` (the diagnostic of CalculiX's
gap conductance): tetcontact's mortar heat flow lies within the punch's bounds for
either slave, and the deck written for CalculiX carries the same nodes and conductance."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from peers import calculix, thermal_punch  # noqa: E402


def test_mortar_heat_flow_of_the_punch_is_within_its_bounds(tmp_path):
    from tetcontact.io.read_results import read_results
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    lo, hi = thermal_punch.bounds()
    assert 28.5 < lo < hi < 33.4  # A dT / (H1/k1 + 1/h + H2/k2), A dT / (H1/k1 + 1/h)
    for slave in ("punch", "block"):
        path = tmp_path / f"{slave}.toml"
        path.write_text(thermal_punch.scenario(slave))
        run_scenario(load_scenario(path), tmp_path / slave, quiet=True)
        res = read_results(tmp_path / slave)
        q = float(res.history["punch-block_heat_flow"][0])
        assert lo < q < hi, (slave, q)
        assert res.summary["contact"]["slave"] == slave


def test_punch_deck_has_the_scenario_nodes_and_the_conductance(tmp_path):
    c = thermal_punch.case()
    inp = tmp_path / "p.inp"
    calculix.write_thermal_deck(c, inp, "block", "NODE TO SURFACE")
    text = inp.read_text()
    assert f"{thermal_punch.H_GAP:.13g}, 0." in text
    assert "*CONTACT PAIR, INTERACTION=SI, TYPE=NODE TO SURFACE\nS2N, S1" in text
    n = sum(len(b.points) for b in c.bodies)
    assert f"\n{n}, " in text and f"\n{n + 1}, " not in text.split("*ELEMENT")[0]
