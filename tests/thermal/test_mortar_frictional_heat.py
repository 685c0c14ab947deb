"""Frictional heating in a dual-mortar pair of two deformable bodies: the blocks of
examples/two_blocks_friction.toml, coarse, made thermal (transient, insulated, the pair
not conducting: conductance 0), the small block pressed by a constant pressure and
dragged at a constant speed, every contact node sliding. The power generated in the pair
is mu F_n v in gross sliding; the energy stored in the slave is heat_partition times the
frictional work and the rest is in the master (mapped through the pair's M / D), exactly
(backward Euler conserves the source's energy); mu = 0 is the run without frictional
heat, bit for bit (docs/validation_thermal.md, "Frictional heat in a mortar pair")."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tetcontact.fem.heat import capacity_matrix
from tetcontact.io.read_results import read_results
from tetcontact.scenario import parse_scenario
from tetcontact.stepping.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
MU, V, P = 0.3, 2.0e-5, 2.0e4  # [-], drag speed [m/s], the press [Pa] on the top
RHO, C = 7800.0, 500.0  # [kg/m^3], [J/(kg K)]
STEPS = 12
T0 = 293.15  # [K], the default temperature0
# the lower block (the master) nearly rigid: the drag moves its deformation along with
# the load, which slows the relative slip by ~1/E (5e-5 of v at E = 1e8 Pa, 7e-10 here)
E_LOW = 1.0e13


def _blocks(mu: float = MU, partition: float | None = None) -> dict:
    d = tomllib.loads((ROOT / "examples" / "two_blocks_friction.toml").read_text())
    d["run"].update(steps=STEPS, thermal="transient")
    for b in d["bodies"]:
        b["mesh"]["size"] = 0.01
        b["material"].update(conductivity=15.0, density=RHO, heat_capacity=C)
        if b["name"] == "low":
            b["material"]["E"] = E_LOW
        else:  # dragged along x, pressed by a constant pressure (z free)
            b["boundary"][0]["velocity"] = {"x": V, "y": 0.0}
            b["load"] = [{"select": {"group": "zmax"}, "pressure": P}]
    c = d["contact"][0]
    c.update(friction=mu, conductance=0.0)
    if partition is not None:
        c["heat_partition"] = partition
    return d


def _run(tmp_path: Path, d: dict, name: str = "out") -> Path:
    out = tmp_path / name
    run_scenario(parse_scenario(d, tmp_path / f"{name}.toml"), out, quiet=True)
    return out


def _history(out: Path) -> tuple[list[str], np.ndarray]:
    lines = (out / "history.csv").read_text().splitlines()
    return lines[0].split(","), np.array([[float(v) for v in r.split(",")]
                                          for r in lines[1:]])


def _stored(out: Path, body: str) -> tuple[np.ndarray, float]:
    """int rho c (T - T0) dV [J] of ``body`` at every output step, and its largest
    |T - T0| [K] over the run."""
    b = read_results(out).body(body)
    a0 = b.arrays(0)
    Cm = capacity_matrix(a0["points"], a0["cells"], RHO * C)
    temps = [b.arrays(k)["temperature"] - T0 for k in range(STEPS + 1)]
    return (np.array([float(np.sum(Cm @ dt)) for dt in temps]),
            max(float(np.abs(dt).max()) for dt in temps))


@pytest.mark.parametrize("partition", [None, 0.3, 0.0, 1.0])
def test_sliding_mortar_pair_power_and_stored_energy(tmp_path, partition):
    out = _run(tmp_path, _blocks(partition=partition))
    share = 0.5 if partition is None else partition  # the slave's ("up")
    header, rows = _history(out)
    assert header[-2:] == ["low-up_heat_flow", "low-up_frictional_heat"]
    power, fn = rows[:, -1], rows[:, header.index("low-up_normal_force")]
    assert np.all(rows[:, header.index("low-up_stick_nodes")] == 0)
    assert np.all(rows[:, header.index("low-up_heat_flow")] == 0.0)  # h = 0
    # the slave's shear settles geometrically (a factor ~8 a step: 8.6e-3 at step 2,
    # 1.9e-8 at step 8) to the stationary sliding, each node slipping v dt: mu F_n v
    err = np.abs(power - MU * fn * V) / (MU * fn * V)
    assert np.all(np.diff(err[:8]) < 0.0) and err[1] > 1e-3, err
    assert np.all(err[-3:] <= 1e-8), err
    # the energy stored: `share` of the frictional work in the slave, the rest in the
    # master, exactly (1e-8: the rise, ~1e-5 K on 293 K, keeps ~1e-9 of its digits); a
    # body without a share stays at T0 to the solves' round-off (1e-12 K, 18 units in the
    # last place of T0, over the run: its stored energy drifts by ~1e-8 of the work)
    work = np.concatenate([[0.0], np.cumsum(power * 1.0)])
    tol = 1e-8 * work[-1]
    for body, part in (("up", share), ("low", 1.0 - share)):
        stored, rise = _stored(out, body)
        if part > 0.0:
            assert np.abs(stored - part * work).max() <= tol, body
            assert rise > 1e-6, body  # (it heats: ~1e-5 K)
        else:
            assert rise <= 1e-13 * T0, (body, rise)
    s = json.loads((out / "summary.json").read_text())
    assert s["thermal"]["frictional_heat_column"] == "low-up_frictional_heat"
    assert s["thermal"]["heat_partition"] == share
    assert s["thermal"]["final_frictional_heat"] == power[-1]


def test_frictionless_mortar_pair_is_the_run_without_frictional_heat(tmp_path):
    """mu = 0 with heat_partition given: the run without it, bit for bit (no heat column,
    the same temperatures: both stay at T0, nothing heats them)."""
    a = _run(tmp_path, _blocks(mu=0.0, partition=0.3), "a")
    b = _run(tmp_path, _blocks(mu=0.0), "b")

    def history(out):  # without solve_seconds
        return [line.split(",")[:-2] + line.split(",")[-1:]
                for line in (out / "history.csv").read_text().splitlines()]

    assert history(a) == history(b)
    assert history(a)[0][-1] == "low-up_heat_flow"
    ra, rb = read_results(a), read_results(b)
    for body in ("low", "up"):
        for k in range(STEPS + 1):
            ta = ra.body(body).arrays(k)["temperature"]
            assert np.array_equal(ta, rb.body(body).arrays(k)["temperature"])
            assert np.abs(ta - T0).max() <= 1e-13 * T0  # (the solves' round-off)


def test_two_frictional_pairs_on_one_master(tmp_path):
    """A second block ("side", mu 0.2, heat_partition 0.8) dragged beside the first (mu
    0.3, 0.3) on the same master: one frictional heat column per pair, each mu F_n v, and
    the master stores both pairs' rest."""
    d = _blocks(partition=0.3)
    low = next(b for b in d["bodies"] if b["name"] == "low")
    low["mesh"]["upper"][1] = 0.075
    side = copy.deepcopy(next(b for b in d["bodies"] if b["name"] == "up"))
    side["name"] = "side"
    side["mesh"].update(lower=[0.0, 0.04, 0.0], upper=[0.03, 0.07, 0.02])
    d["bodies"].append(side)
    d["contact"].append({**d["contact"][0], "pair": ["low", "side"], "slave": "side",
                         "friction": 0.2, "heat_partition": 0.8})
    out = _run(tmp_path, d)
    header, rows = _history(out)
    assert header[-4:] == ["low-up_heat_flow", "low-side_heat_flow",
                           "low-up_frictional_heat", "low-side_frictional_heat"]
    pairs = (("low-up", "up", MU, 0.3), ("low-side", "side", 0.2, 0.8))
    works = {}
    for pair, _, mu, _ in pairs:
        power = rows[:, header.index(f"{pair}_frictional_heat")]
        fn = rows[:, header.index(f"{pair}_normal_force")]
        assert np.all(np.abs(power - mu * fn * V)[-2:] <= 1e-8 * mu * fn[-2:] * V), pair
        works[pair] = np.concatenate([[0.0], np.cumsum(power * 1.0)])
    # 1e-8 of the run's work: the round-off of T - T0 is the same in every body (the
    # side block's share, 0.8 of the smaller pair's work, matches to 9.1e-9 of that work,
    # 3.6e-9 of the run's)
    tol = 1e-8 * sum(w[-1] for w in works.values())
    for pair, body, _, share in pairs:
        stored, _ = _stored(out, body)
        assert np.abs(stored - share * works[pair]).max() <= tol, body
    stored, _ = _stored(out, "low")
    rest = sum((1.0 - share) * works[pair] for pair, _, _, share in pairs)
    assert np.abs(stored - rest).max() <= tol
    r = read_results(out)  # the reader takes both heat columns
    assert list(r.history.dtype.names) == header
    assert r.pairs == ("low-up", "low-side")
    s = json.loads((out / "summary.json").read_text())["thermal"]
    assert s["frictional_heat_column"] == "low-up_frictional_heat"
    assert s["final_frictional_heats"] == {
        "low-up_frictional_heat": rows[-1, -2], "low-side_frictional_heat": rows[-1, -1]}


def test_rigid_master_absorbs_its_share(tmp_path):
    """The master rigid (isothermal, at its temperature): the slave stores its share of
    the work, the rest leaves the bodies."""
    d = _blocks(partition=0.3)
    low = next(b for b in d["bodies"] if b["name"] == "low")
    for k in ("material", "boundary"):
        low.pop(k)
    low.update(kind="rigid", temperature=T0)
    out = _run(tmp_path, d)
    header, rows = _history(out)
    power, fn = rows[:, -1], rows[:, header.index("low-up_normal_force")]
    assert np.all(np.abs(power - MU * fn * V)[-2:] <= 1e-8 * MU * fn[-2:] * V)
    work = np.concatenate([[0.0], np.cumsum(power * 1.0)])
    stored, _ = _stored(out, "up")
    assert np.abs(stored - 0.3 * work).max() <= 1e-8 * work[-1]
