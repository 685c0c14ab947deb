"""A thermal run of several mortar pairs: the stack of examples/stack.toml (three blocks
of different conductivities, independently meshed, between a rigid plate and a rigid
punch) in series, steady, each pair with its own conductance; the closed form of the
heat flow and of each interface's jump (docs/validation_thermal.md, "Several pairs")."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tetcontact.io.read_results import read_results
from tetcontact.scenario import parse_scenario
from tetcontact.stepping.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
A = 1e-4  # the blocks' cross-section [m^2]
K = {"low": 50.0, "mid": 15.0, "top": 30.0}  # [W/(m K)]
HEIGHT = {"low": 0.006, "mid": 0.005, "top": 0.004}  # [m]
BOTTOM = {"low": 0.0, "mid": 0.006, "top": 0.011}  # [m]
SIZE = {"low": 0.0025, "mid": 0.002, "top": 0.003}  # non-matching meshes [m]
H = {"plate-low": 4000.0, "low-mid": 1000.0, "mid-top": 2500.0, "top-punch": 3000.0}
T1, T2 = 400.0, 300.0  # [K]


def _stack(rigid_conducts: bool) -> dict:
    """The stack, one steady step. ``rigid_conducts``: the plate at T1 and the punch at T2
    conduct through their pairs; else their pairs' conductance is 0 and the low block's
    bottom and the top block's top are held at T1 and T2."""
    d = tomllib.loads((ROOT / "examples" / "stack.toml").read_text())
    d["run"].update(thermal="steady", steps=1)
    d["run"].pop("snapshots")
    for b in d["bodies"]:
        if b["kind"] == "deformable":
            b["material"]["conductivity"] = K[b["name"]]
            b["mesh"]["size"] = SIZE[b["name"]]
        else:
            b["temperature"] = T1 if b["name"] == "plate" else T2
    for c in d["contact"]:
        name = "-".join(c["pair"])
        c["conductance"] = H[name] if rigid_conducts or name in ("low-mid", "mid-top") \
            else 0.0
    if not rigid_conducts:
        for b in d["bodies"]:
            if b["name"] in ("low", "top"):
                b["thermal"] = [{"select": {"group": "zmin" if b["name"] == "low"
                                            else "zmax"},
                                 "temperature": T1 if b["name"] == "low" else T2}]
    return d


@pytest.mark.parametrize("rigid_conducts", [True, False])
def test_three_blocks_in_series_heat_flow_and_jumps(tmp_path, rigid_conducts):
    out = tmp_path / "out"
    run_scenario(parse_scenario(_stack(rigid_conducts), tmp_path / "stack.toml"), out,
                 quiet=True)
    res = read_results(out)
    conducting = list(H) if rigid_conducts else ["low-mid", "mid-top"]
    Q = A * (T1 - T2) / (sum(HEIGHT[n] / K[n] for n in K)
                         + sum(1.0 / H[p] for p in conducting))
    for p in H:  # every pair's column, from its first body into its second
        q = res.history[f"{p}_heat_flow"][-1]
        if p in conducting:
            assert abs(q - Q) <= 1e-8 * Q, (p, q, Q)
        else:
            assert q == 0.0
    # the temperature of each block's bottom and top faces: linear in each block, the
    # jump Q / (A h) at each conducting interface
    T_in = T1 - (Q / (A * H["plate-low"]) if rigid_conducts else 0.0)
    faces = {}
    for n in ("low", "mid", "top"):
        a = res.body(n).arrays(1)
        z = a["points"][:, 2]
        bottom, top = np.abs(z - BOTTOM[n]) < 1e-9, np.abs(z - BOTTOM[n] - HEIGHT[n]) < 1e-9
        faces[n] = (a["temperature"][bottom], a["temperature"][top])
        T_out = T_in - Q * HEIGHT[n] / (K[n] * A)
        assert np.abs(faces[n][0] - T_in).max() <= 1e-8 * (T1 - T2), n
        assert np.abs(faces[n][1] - T_out).max() <= 1e-8 * (T1 - T2), n
        pair = {"low": "low-mid", "mid": "mid-top"}.get(n)
        T_in = T_out - (Q / (A * H[pair]) if pair else 0.0)
    for lower, upper, p in (("low", "mid", "low-mid"), ("mid", "top", "mid-top")):
        jump = faces[lower][1].mean() - faces[upper][0].mean()
        assert abs(jump - Q / (A * H[p])) <= 1e-8 * Q / (A * H[p]), p
    s = json.loads((out / "summary.json").read_text())["thermal"]
    assert s["heat_flow_column"] == "plate-low_heat_flow"
    assert list(s["final_heat_flows"]) == [f"{p}_heat_flow" for p in H]


def test_a_rigid_body_of_a_mortar_pair_needs_its_temperature(tmp_path):
    from tetcontact.errors import InputError

    d = _stack(True)
    d["bodies"][0].pop("temperature")
    with pytest.raises(InputError, match=r"needs its temperature.*bodies\[0\]\.temperature"):
        parse_scenario(d, tmp_path / "stack.toml")


def test_each_pair_needs_its_conductance(tmp_path):
    from tetcontact.errors import InputError

    d = _stack(True)
    d["contact"][2].pop("conductance")
    with pytest.raises(InputError, match=r"gap conductance.*contact\[2\]\.conductance"):
        parse_scenario(d, tmp_path / "stack.toml")


@pytest.mark.parametrize(("key", "value"), [("max_active_set_iterations", 7),
                                            ("max_newton_iterations", 3),
                                            ("max_cutbacks", 2)])
def test_a_system_limit_differing_between_pairs_is_refused(tmp_path, key, value):
    # the pairs are one system with one limit (the first pair's): another pair's value
    # would be ignored
    from tetcontact.errors import InputError

    d = _stack(True)
    d["contact"][2][key] = value
    with pytest.raises(InputError, match=rf"differs from the first pair's.*contact\[2\]\.{key}"):
        parse_scenario(d, tmp_path / "stack.toml")
    for c in d["contact"]:  # the same in every pair: the run's
        c[key] = value
    assert getattr(parse_scenario(d, tmp_path / "stack.toml").run, key) == value
