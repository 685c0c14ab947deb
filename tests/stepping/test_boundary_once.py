"""Each mesh's boundary is extracted once per run, however many stages use it."""

from __future__ import annotations

import textwrap

import pytest

import tetcontact.mesh.boundary as boundary_module
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

SCENARIO = textwrap.dedent("""
    [run]
    formulation = "{formulation}"
    dt = 1.0
    steps = 1
    snapshots = []

    [target.mesh]
    shape = "box"
    lower = [-0.03, -0.03, -0.02]
    upper = [0.03, 0.03, 0.0]
    size = 0.015

    [source]
    material = {{ E = 5.0e7, nu = 0.3 }}
    element = "tet4"

    [source.mesh]
    shape = "hemisphere"
    center = [0.0, 0.0, 0.0252]
    radius = 0.025
    axis = [0.0, 0.0, -1.0]
    size = 0.01

    [[source.boundary]]
    select = {{ group = "flat" }}
    velocity = {{ x = 0.0, y = 0.0, z = -0.0005 }}
""")


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_boundary_extracted_once_per_mesh(tmp_path, monkeypatch, formulation):
    scen = tmp_path / "case.toml"
    scen.write_text(SCENARIO.format(formulation=formulation))
    scenario = load_scenario(scen)
    # warm the mesh cache first: generating a mesh is not what is counted
    run_scenario(scenario, tmp_path / "warm", quiet=True)

    calls = []
    original = boundary_module.extract_boundary

    def counting(cells):
        calls.append(cells)
        return original(cells)

    monkeypatch.setattr(boundary_module, "extract_boundary", counting)
    outcome = run_scenario(scenario, tmp_path / "out", quiet=True)
    assert outcome.status == "done"
    assert {"mesh", "pattern", "assembly", "solve"} <= set(outcome.summary["timings"])
    # one for the target, one for the source (which has face groups "flat", "curved")
    assert len(calls) == 2
    assert {len(c) for c in calls} == {outcome.summary["source"]["elements"],
                                        outcome.summary["target"]["elements"]}
