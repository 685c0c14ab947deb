"""Frictional heating through ``tetcontact run``: a block pressed onto a rigid plane and
dragged along it (formulation "coulomb"), every contact node sliding: the power generated
in the pair is mu F_n v, and, the block insulated and the plane not conducting
(conductance 0), the energy stored in the block is heat_partition times the frictional
work (transient backward Euler conserves the source's energy exactly)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tetcontact.fem.heat import capacity_matrix
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

MU, V, DZ = 0.3, 1.0e-4, 1.0e-5  # [-], slip speed [m/s], the press [m] (in the first 1 s)
RHO, C = 7800.0, 500.0  # [kg/m^3], [J/(kg K)]
STEPS = 7


def _scenario(partition: str = "", formulation: str = "coulomb") -> str:
    drag = f"[[0.0, 0.0], [1.0, 0.0], [1.0, {V}]]"  # from t = 1 s on
    press = f"[[0.0, {-DZ}], [1.0, {-DZ}], [1.0, 0.0]]"  # in the first second
    return f"""
[run]
formulation = "{formulation}"
friction = {MU}
dt = 1.0
steps = {STEPS}
thermal = "transient"
conductance = 0.0
solver = "superlu"
{partition}

[target]
mesh = {{ shape = "box", lower = [-0.01, -0.01, -0.02], upper = [0.04, 0.04, 0.0], size = 0.01 }}
temperature = 293.15

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.03, 0.03, 0.02], size = 0.01 }}
material = {{ E = 5.0e7, nu = 0.3, conductivity = 15.0, density = {RHO}, heat_capacity = {C} }}
element = "tet4"

[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ x = {drag}, y = 0.0, z = {press} }}
"""


def _run(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    run_scenario(load_scenario(path), out, quiet=True)
    return out


def _stored(out: Path) -> np.ndarray:
    """int rho c (T - T0) dV [J] of the block at every output step."""
    res = read_results(out)
    b = res.body("source")
    a0 = b.arrays(0)
    Cm = capacity_matrix(a0["points"], a0["cells"], RHO * C)
    return np.array([float(np.sum(Cm @ (b.arrays(k)["temperature"] - 293.15)))
                     for k in range(STEPS + 1)])


@pytest.mark.parametrize("partition", [None, 0.3])
def test_dragged_block_frictional_power_and_stored_energy(tmp_path, partition):
    text = _scenario("" if partition is None else f"heat_partition = {partition}")
    out = _run(tmp_path, text)
    share = 0.5 if partition is None else partition
    lines = (out / "history.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = np.array([[float(v) for v in r.split(",")] for r in lines[1:]])
    assert header[-2:] == ["heat_flow", "frictional_heat"]
    power, fn = rows[:, -1], rows[:, header.index("force_z")]
    heat_flow = rows[:, header.index("heat_flow")]
    assert np.all(heat_flow == 0.0)  # h = 0: the plane takes no heat by conduction
    # step 1 pressed only (the rim slides outwards a little: Poisson); then dragged
    assert 0.0 <= power[0] <= 1e-2 * power[-1]
    # then the sliding settles to the stationary state (each node slips v dt: the power
    # mu F_n v) geometrically, by a factor ~30 a step (1.4e-5, 4.3e-7, 5.6e-9 at steps
    # 3-5), down to the solver's floor (2.2e-10 at steps 6-7)
    err = np.abs(power - MU * fn * V) / (MU * fn * V)
    assert err[2] > err[3] > err[4] and np.all(err[-2:] <= 1e-8), err
    # the energy stored: the part `share` of the frictional work, exactly (backward Euler;
    # 1e-8: the rise, ~3e-5 K on 293 K, keeps ~1e-9 of its digits in T - T0)
    stored = _stored(out)
    work = np.concatenate([[0.0], np.cumsum(power * 1.0)])
    assert np.abs(stored - share * work).max() <= 1e-8 * share * work[-1]
    # the last step's: share x mu F_n x its slip distance v dt
    gained = stored[-1] - stored[-2]
    assert abs(gained - share * MU * fn[-1] * V * 1.0) <= 1e-8 * gained
    s = json.loads((out / "summary.json").read_text())
    assert s["thermal"]["frictional_heat_column"] == "frictional_heat"
    assert s["thermal"]["heat_partition"] == share
    assert s["thermal"]["final_frictional_heat"] == power[-1]
