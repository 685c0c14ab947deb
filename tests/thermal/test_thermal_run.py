"""Thermomechanical contact through ``tetcontact run`` (run.thermal): two blocks in series
by mortar (the heat flow's closed form), a block on a rigid mould at a fixed temperature,
thermal expansion (a block under a pressure heated uniformly; a block confined between a
rigid floor and a held top: the uniaxial thermal stress), the example at a coarse size,
a resume bit for bit, and the refusals of bad thermal input (one line naming the key)."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import meshio
import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario, parse_scenario
from tetcontact.stepping.mortar_problem import history_header
from tetcontact.stepping.run import Interrupted, run_scenario
from tetcontact.validation.thermal import confined_block_thermal_stress

ROOT = Path(__file__).resolve().parents[2]

K1, K2, H_C = 50.0, 20.0, 1000.0  # [W/(m K)], [W/(m^2 K)]
T1, T2 = 400.0, 300.0  # [K]
SERIES = f"""
[run]
dt = 1.0
steps = 1
thermal = "steady"

[[bodies]]
name = "lower"
kind = "deformable"
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [1.0, 1.0, 1.0], size = 0.5 }}
material = {{ E = 1.0e9, nu = 0.3, conductivity = {K1} }}

[[bodies.boundary]]
select = {{ group = "zmin" }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

[[bodies.thermal]]
select = {{ group = "zmin" }}
temperature = {T1}

[[bodies]]
name = "upper"
kind = "deformable"
mesh = {{ shape = "box", lower = [0.0, 0.0, 1.0], upper = [1.0, 1.0, 2.0], size = 0.4 }}
material = {{ E = 1.0e9, nu = 0.3, conductivity = {K2} }}

[[bodies.boundary]]
select = {{ group = "zmax" }}
velocity = {{ x = 0.0, y = 0.0, z = -1.0e-4 }}

[[bodies.thermal]]
select = {{ group = "zmax" }}
temperature = {T2}

[[contact]]
pair = ["lower", "upper"]
formulation = "mortar"
conductance = {H_C}
"""

E, NU, L, H = 5.0e7, 0.3, 0.03, 0.02
K, H_M, T_R, T_TOP = 15.0, 2000.0, 450.0, 300.0
PIN = "{ box = { lower = [-1e-9, -1e-9, 0.019999], upper = [1e-9, 1e-9, 0.020001] } }"
PIN_B = "{ box = { lower = [0.029999, -1e-9, 0.019999], upper = [0.030001, 1e-9, 0.020001] } }"
MOULD = f"""
[run]
formulation = "frictionless"
dt = 1.0
steps = 1
thermal = "steady"
conductance = {H_M}

[target]
mesh = {{ shape = "box", lower = [-0.01, -0.01, -0.02], upper = [0.04, 0.04, 0.0], size = 0.01 }}
temperature = {T_R}

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [{L}, {L}, {H}], size = 0.01 }}
material = {{ E = {E}, nu = {NU}, conductivity = {K} }}

[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ z = -1.0e-5 }}

[[source.boundary]]
select = {PIN}
velocity = {{ x = 0.0, y = 0.0 }}

[[source.boundary]]
select = {PIN_B}
velocity = {{ y = 0.0 }}

[[source.thermal]]
select = {{ group = "zmax" }}
temperature = {T_TOP}
"""
ALPHA, T0 = 1.2e-5, 293.15


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _history(out: Path) -> tuple[list[str], list[list[float]]]:
    lines = (out / "history.csv").read_text().splitlines()
    return lines[0].split(","), [[float(v) for v in r.split(",")] for r in lines[1:]]


def test_two_blocks_in_series_heat_flow_closed_form(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, SERIES)), "-o", str(out), "--quiet"]) == 0
    header, rows = _history(out)
    assert header[-1] == "lower-upper_heat_flow"  # the pair as written, first to second
    assert header[:-1] == list(history_header("lower-upper"))  # the mechanics' unchanged
    q = rows[0][header.index("lower-upper_heat_flow")]
    exact = 1.0 * (T1 - T2) / (1.0 / K1 + 1.0 / H_C + 1.0 / K2)
    assert abs(q - exact) <= 1e-8 * exact
    res = read_results(out)
    assert res.history["lower-upper_heat_flow"][0] == q
    # the interface temperatures: the jump q / h, each side linear
    lo = res.body("lower").arrays(1)
    up = res.body("upper").arrays(1)
    on_lo = np.abs(lo["points"][:, 2] - 1.0) < 1e-12
    on_up = np.abs(up["points"][:, 2] - 1.0) < 1e-12
    t_lo, t_up = T1 - exact / K1, T2 + exact / K2
    assert np.abs(lo["temperature"][on_lo] - t_lo).max() <= 1e-8 * (T1 - T2)
    assert np.abs(up["temperature"][on_up] - t_up).max() <= 1e-8 * (T1 - T2)
    assert abs((t_lo - t_up) - exact / H_C) <= 1e-10
    # the flux in each body is the series flux, along +z (from lower to upper)
    assert np.abs(lo["heat_flux"][:, 2] - exact).max() <= 1e-8 * exact
    assert np.abs(up["heat_flux"][:, :2]).max() <= 1e-8 * exact
    s = json.loads((out / "summary.json").read_text())
    assert s["thermal"]["coupling"] == "one pass (no thermal expansion)"
    assert s["thermal"]["passes"] == 1
    rest = meshio.read(out / "lower_0000.vtu")
    assert np.all(rest.point_data["temperature"] == T0)


def test_block_on_a_rigid_mould_heat_flow(tmp_path):
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, MOULD)), out, quiet=True)
    header, rows = _history(out)
    assert header[-1] == "heat_flow"  # the [source]/[target] form: source to target
    exact = L * L * (T_R - T_TOP) / (1.0 / H_M + H / K)
    assert abs(rows[0][-1] + exact) <= 1e-8 * exact
    a = read_results(out).arrays(1)
    bottom = np.abs(a["points"][:, 2]) < 1e-12
    assert np.abs(a["temperature"][bottom] - (T_R - exact / (L * L * H_M))).max() \
        <= 1e-8 * (T_R - T_TOP)


def _heated(text: str, top_velocity: str) -> str:
    return (text.replace("velocity = { z = -1.0e-5 }", top_velocity)
            .replace(f"conductivity = {K} }}", f"conductivity = {K}, expansion = {ALPHA} }}")
            .replace(f"temperature = {T_TOP}", f"temperature = {T_R}"))


def test_free_block_heated_uniformly_expands(tmp_path):
    """A block on a roller (bottom held in z, three pins), its top held at T_R, nothing
    else fixing its temperature (steady: T = T_R everywhere), free to expand:
    u = alpha dT (x, y, z), the top rises by alpha dT H; the coupling takes two passes
    (the second at the new temperature)."""
    text = _heated(MOULD, "velocity = { x = 0.0, y = 0.0 }")
    text = text.replace('select = { group = "zmax" }\nvelocity = { x = 0.0, y = 0.0 }',
                        'select = { group = "zmin" }\nvelocity = { z = 0.0 }')
    text = text.replace("upper = [0.04, 0.04, 0.0]", "upper = [0.04, 0.04, -0.005]")
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, text)), out, quiet=True)
    a = read_results(out).arrays(1)
    X, u = a["points"], a["displacement"]
    dT = T_R - T0
    assert np.abs(u - ALPHA * dT * X).max() <= 1e-8 * ALPHA * dT * H
    top = np.abs(X[:, 2] - H) < 1e-12
    assert np.abs(u[top, 2] - ALPHA * dT * H).max() <= 1e-8 * ALPHA * dT * H
    assert np.abs(a["temperature"] - T_R).max() <= 1e-9 * T_R
    s = json.loads((out / "summary.json").read_text())
    assert s["thermal"]["coupling"] == "staggered" and s["thermal"]["passes"] == 2


def test_confined_block_thermal_stress():
    """A block between the rigid floor and a held top (lateral faces free), heated by
    dT: sigma_zz = -E alpha dT, the floor's force E alpha dT A (the case of
    ``tetcontact validate``, validation.thermal.confined_block_thermal_stress)."""
    r = confined_block_thermal_stress()
    assert r.reference == pytest.approx(E * ALPHA * (T_R - T0) * L * L, rel=1e-14)  # MOULD's
    assert abs(r.force - r.reference) <= 1e-8 * r.reference
    assert np.abs(r.von_mises - E * ALPHA * (T_R - T0)).max() <= 1e-8 * E * ALPHA * (T_R - T0)
    assert r.contact_nodes > 0 and r.max_error <= 1e-8


def _example(steps: int) -> str:
    text = (ROOT / "examples" / "thermal_blocks.toml").read_text()
    assert "steps = 8" in text
    return text.replace("steps = 8", f"steps = {steps}").replace("size = 0.004", "size = 0.005")


def test_example_thermal_blocks_runs(tmp_path):
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, _example(2))), out, quiet=True)
    res = read_results(out)
    q = res.history["hot-cold_heat_flow"]
    assert q.size == 2 and np.all(q > 0)  # from the hot block into the cold one
    for name in ("hot", "cold"):
        T = res.body(name).arrays(2)["temperature"]
        assert T.min() >= 293.15 - 1e-6 and T.max() <= 573.15 + 1e-6
    hot, cold = res.body("hot").arrays(2), res.body("cold").arrays(2)
    # the hot block cooled and the cold one warmed where they touch
    assert hot["temperature"].min() < 573.15 - 1.0
    assert cold["temperature"].max() > 293.15 + 1.0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["thermal"]["passes"] >= 4  # staggered: >1 per step


def test_thermal_run_interrupted_then_resumed_bitwise(tmp_path, stop_before_step):

    case = _write(tmp_path, _example(3))
    full, cut = tmp_path / "full", tmp_path / "cut"
    run_scenario(load_scenario(case), full, quiet=True)
    restore = stop_before_step(
        3, only=lambda stepper: stepper.__class__.__name__ != "MortarStepper")
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(case), cut, quiet=True)
    restore()
    run_scenario(load_scenario(case), cut, quiet=True, resume=True)

    def history(out):
        return [line.split(",")[:-2] + line.split(",")[-1:]  # without solve_seconds
                for line in (out / "history.csv").read_text().splitlines()]

    assert history(cut) == history(full)
    for k in range(4):
        for b in ("hot", "cold"):
            m, n = meshio.read(cut / f"{b}_{k:04d}.vtu"), meshio.read(full / f"{b}_{k:04d}.vtu")
            for name in ("temperature", "displacement"):
                assert np.array_equal(m.point_data[name], n.point_data[name])
            assert np.array_equal(m.cell_data["heat_flux"][0], n.cell_data["heat_flux"][0])


# --------------------------------------------------------------------------- bad input

def _refusal(data: dict) -> str:
    with pytest.raises(InputError) as exc:
        parse_scenario(data, "/tmp/s.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def _series(edit) -> dict:
    d = copy.deepcopy(tomllib.loads(SERIES))
    edit(d)
    return d


def _drop_thermal(d: dict) -> None:
    d["run"].pop("thermal")
    d["contact"][0].pop("conductance")
    for b in d["bodies"]:
        b["material"].pop("conductivity")
        b.pop("thermal")


@pytest.mark.parametrize(("edit", "key", "words"), [
    (lambda d: d["run"].pop("thermal"), "bodies[0].material.conductivity", "thermal key"),
    (lambda d: (_drop_thermal(d), d["bodies"][1].update(temperature0=300.0)),
     "bodies[1].temperature0", "thermal key"),
    (lambda d: (_drop_thermal(d), d["contact"][0].update(conductance=1.0)),
     "contact[0].conductance", "thermal key"),
    (lambda d: (_drop_thermal(d), d["bodies"][0].update(
        thermal=[{"select": {"group": "zmin"}, "flux": 1.0}])),
     "bodies[0].thermal", "thermal key"),
    (lambda d: d["bodies"][1]["material"].pop("conductivity"),
     "bodies[1].material.conductivity", "needs the heat conduction"),
    (lambda d: d["run"].update(thermal="transient"), "bodies[0].material.density",
     "transient"),
    (lambda d: (d["run"].update(thermal="transient"),
                [b["material"].update(density=1.0) for b in d["bodies"]]),
     "bodies[0].material.heat_capacity", "transient"),
    (lambda d: d["run"].update(thermal="hot"), "run.thermal", "steady, transient"),
    (lambda d: d["contact"][0].pop("conductance"), "contact[0].conductance",
     "gap conductance"),
    (lambda d: d["contact"][0].update(conductance=-1.0), "contact[0].conductance", ">= 0"),
    (lambda d: d["contact"][0].update(conductance={"h1": 1.0}), "contact[0].conductance.h0",
     ""),
    (lambda d: d["bodies"][0]["thermal"][0].update(flux=1.0), "bodies[0].thermal[0].flux",
     "give one of"),
    (lambda d: d["bodies"][0]["thermal"][0].pop("temperature"), "bodies[0].thermal[0]",
     "needs one of"),
    (lambda d: d["bodies"][0]["thermal"][0].update(temperature=[[1.0, 300.0]]),
     "bodies[0].thermal[0].temperature[0]", "start at time 0"),
    (lambda d: d["bodies"][0]["material"].update(expansion=-1.0),
     "bodies[0].material.expansion", ">= 0"),
    (lambda d: (_drop_thermal(d), d["contact"][0].update(heat_partition=0.5)),
     "contact[0].heat_partition", "thermal key"),
    (lambda d: d["contact"][0].update(friction=0.3, heat_partition=1.5),
     "contact[0].heat_partition", "between 0 and 1"),
])
def test_bad_thermal_input_is_one_line_naming_the_key(edit, key, words):
    msg = _refusal(_series(edit))
    assert f", {key})" in msg and words in msg, msg


@pytest.mark.parametrize(("edit", "key", "words"), [
    (lambda t: t.replace(f"temperature = {T_R}\n", ""), "target.temperature",
     "needs its temperature"),
    (lambda t: t.replace('"frictionless"', '"coulomb"\nfriction = 0.3\nheat_partition = 1.5'),
     "run.heat_partition", "between 0 and 1"),
    (lambda t: t.replace('"frictionless"', '"paper"'), "run.formulation", "couples to"),
])
def test_bad_thermal_input_against_a_rigid_body(edit, key, words):
    msg = _refusal(tomllib.loads(edit(MOULD)))
    assert f", {key})" in msg and words in msg, msg


def test_a_run_without_run_thermal_has_no_thermal_column(tmp_path):
    text = MOULD.replace('thermal = "steady"\n', "").replace(f"conductance = {H_M}\n", "")
    text = text.replace(f"temperature = {T_R}\n", "").replace(
        f", conductivity = {K}", "")
    text = text[:text.index("[[source.thermal]]")]
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, text)), out, quiet=True)
    header, _ = _history(out)
    assert "heat_flow" not in header[-1]
    assert "temperature" not in meshio.read(out / "source_0001.vtu").point_data
    assert "thermal" not in json.loads((out / "summary.json").read_text())


def test_neo_hookean_expansion_in_a_mortar_pair_is_refused_at_the_expansion():
    """Against a rigid body a Neo-Hookean body expands (F = F_e F_th); in a mortar pair it
    is refused in one line (the scenario checks before it: mortar's own material check
    refuses a finite-strain material first, so the thermal check is called directly)."""
    from types import SimpleNamespace as NS

    from tetcontact.scenario.messages import KeyedError
    from tetcontact.scenario.thermal_checks import check_thermal

    # the node-to-surface form parses with the expansion
    parse_scenario(tomllib.loads(MOULD.replace(
        f"conductivity = {K} }}", f"conductivity = {K}, expansion = 1e-5, "
        'model = "neo-hookean" }')), "/tmp/s.toml")
    mat = NS(model="neo-hookean", conductivity=1.0, expansion=1e-5, density=None,
             heat_capacity=None)
    bodies = [(("bodies", i), NS(kind="deformable", name=n, material=mat))
              for i, n in enumerate(("a", "b"))]
    pair = NS(formulation="mortar", friction=0.0, conductance=(1.0, 0.0), pair=("a", "b"))
    p = NS(run=NS(thermal="steady"), bodies=bodies, contacts=[(("contact", 0), pair)])
    with pytest.raises(KeyedError) as exc:
        check_thermal(p)
    assert exc.value.key == ("bodies", 0, "material", "expansion")
    assert "mortar pair" in str(exc.value) and "\n" not in str(exc.value)
