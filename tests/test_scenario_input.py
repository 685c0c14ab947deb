"""Scenario input that used to get the wrong message: a [[bodies]] formulation misspelt or
left out, friction without a formulation, a Neo-Hookean material with lambda < 0, and an
inline table over several lines (and the docs' example that had one)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from tetcontact.errors import InputError
from tetcontact.materials.neo_hookean import NeoHookean
from tetcontact.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]


def _ball(x: float) -> dict:
    return {"shape": "sphere", "center": [x, 0.0, 0.0], "radius": 0.05, "size": 0.01}


def _body(name: str, x: float, kind: str) -> dict:
    b = {"name": name, "kind": kind, "mesh": _ball(x)}
    if kind == "deformable":
        b["material"] = {"E": 5e7, "nu": 0.3}
        b["boundary"] = [{"select": {"surface": True},
                          "velocity": {"x": 0.0, "y": 0.0, "z": 0.0}}]
    return b


def _doc(kinds=("deformable", "deformable"), contact=None, run=None) -> dict:
    return {"run": {"dt": 1.0, "steps": 1, **(run or {})},
            "bodies": [_body("a", 0.0, kinds[0]), _body("b", 0.2, kinds[1])],
            "contact": [{"pair": ["a", "b"], **(contact or {})}]}


def _message(doc: dict) -> str:
    with pytest.raises(InputError) as e:
        parse_scenario(doc, "case.toml")
    return str(e.value)


TWO = ("deformable", "deformable")
ONE = ("deformable", "rigid")


@pytest.mark.parametrize(("kinds", "contact", "run", "key", "words"), [
    # was: "2 bodies (2 deformable and 0 rigid): this tetcontact runs ..." at bodies
    (TWO, {"formulation": "morter"}, None, "contact[0].formulation",
     "unknown value 'morter'; did you mean 'mortar'?"),
    # was: "missing required key 'formulation' (case.toml, run.formulation)"
    (ONE, None, None, "contact[0].formulation", "missing required key 'formulation'"),
    (ONE, {"formulation": "frictonless"}, None, "contact[0].formulation",
     "did you mean 'frictionless'?"),
    # was: "unknown value 'morter'; expected one of paper, frictionless, coulomb"
    (ONE, None, {"formulation": "morter"}, "run.formulation", "did you mean 'mortar'?"),
    # was: "formulation '' takes no friction coefficient" at contact[0].friction
    (ONE, {"friction": 0.3}, None, "contact[0].formulation",
     "missing required key 'formulation'"),
    # two deformable bodies run by mortar unless told otherwise, which takes friction
    (TWO, {"friction": -0.3}, None, "contact[0].friction",
     "the friction coefficient must be between 0 and"),
], ids=["morter-two", "none-one", "frictonless", "run-morter", "friction-one",
        "friction-two"])
def test_formulation_of_a_bodies_document_is_checked_at_its_key(kinds, contact, run, key,
                                                                 words):
    msg = _message(_doc(kinds, contact, run))
    assert words in msg and msg.endswith(f"(case.toml, {key})"), msg
    assert "this tetcontact runs" not in msg and "formulation ''" not in msg


def test_a_pair_of_two_deformable_bodies_runs_by_mortar_unless_told_otherwise():
    """The discretisation follows from the bodies: two deformable bodies, mortar; one
    deformable and one rigid body: no default (node-to-surface, named)."""
    sc = parse_scenario(_doc(TWO), "case.toml")
    assert [c.formulation for c in sc.contacts] == ["mortar"]
    doc = _doc(TWO, {"formulation": "frictionless"})
    assert "the node-to-surface formulations" in _message(doc)


def test_a_bodies_document_with_a_formulation_still_parses():
    sc = parse_scenario(_doc(ONE, {"formulation": "coulomb", "friction": 0.3}), "case.toml")
    assert sc.run.formulation == "coulomb" and sc.run.friction == 0.3
    sc = parse_scenario(_doc(TWO, {"formulation": "mortar"}), "case.toml")
    assert sc.contacts[0].formulation == "mortar"


# --------------------------------------------------------------------------- Neo-Hookean


def _neo_hookean_doc(material: dict) -> dict:
    return {"run": {"formulation": "frictionless", "dt": 1.0, "steps": 1},
            "target": {"mesh": _ball(0.0)},
            "source": {"mesh": _ball(0.2), "material": {"model": "neo-hookean", **material},
                       "boundary": [{"select": {"surface": True},
                                     "velocity": {"x": -1e-3}}]}}


@pytest.mark.parametrize(("material", "key"), [
    # was: exit 0 / "the system is singular: rigid-body motion possible (DOF 3, ...)"
    ({"mu": 1e6, "kappa": 1.0}, "source.material.kappa"),
    ({"mu": 3e6, "kappa": 1.9e6}, "source.material.kappa"),  # kappa < 2 mu / 3
    ({"E": 1e7, "nu": -0.3}, "source.material.nu"),
], ids=["mu-1e6-kappa-1", "kappa-below-2mu/3", "nu-negative"])
def test_neo_hookean_with_negative_lambda_is_refused_at_parse_time(material, key):
    msg = _message(_neo_hookean_doc(material))
    assert "the Neo-Hookean law needs lambda >= 0" in msg
    assert msg.endswith(f"(case.toml, {key})"), msg


def test_neo_hookean_lambda_zero_and_positive_are_accepted():
    for material in ({"E": 1e7, "nu": 0.0}, {"mu": 3e6, "kappa": 4e7}):
        sc = parse_scenario(_neo_hookean_doc(material), "case.toml")
        assert sc.source.nu >= 0.0
    # the law refuses it from Python too
    with pytest.raises(InputError, match="lambda >= 0"):
        NeoHookean.from_mu_kappa(1e6, 1.0)
    with pytest.raises(InputError, match="lambda >= 0"):
        NeoHookean(1e7, -0.1)


def test_linear_elastic_keeps_negative_poisson_ratios():
    doc = _neo_hookean_doc({"E": 1e7, "nu": -0.3})
    doc["source"]["material"]["model"] = "linear-elastic"
    assert parse_scenario(doc, "case.toml").source.nu == -0.3


# --------------------------------------------------------------------------- inline tables


SCENARIO = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 4

[target]
mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.006 }

[source]
mesh = { shape = "box", lower = [-0.01, -0.01, 0.0], upper = [0.01, 0.01, 0.01], size = 0.004 }
material = { E = 1e7, nu = 0.3 }

"""


def _velocity_blocks() -> list[str]:
    text = (ROOT / "docs" / "scenario.md").read_text()
    section = text.split("### Velocity tables")[1].split("\n## ")[0]
    return re.findall(r"```toml\n(.*?)```", section, re.S)


def test_every_toml_block_of_the_docs_is_valid_toml():
    for doc in ("scenario.md", "reliability.md", "scaling.md"):
        for block in re.findall(r"```toml\n(.*?)```", (ROOT / "docs" / doc).read_text(), re.S):
            tomllib.loads(block)  # raises on the multi-line inline table it had


def test_the_docs_velocity_table_example_runs_as_written(tmp_path):
    blocks = _velocity_blocks()
    assert len(blocks) == 2  # the one-line inline table and the table of its own
    parsed = []
    for i, block in enumerate(blocks):
        case = tmp_path / f"case{i}.toml"
        case.write_text(SCENARIO + block)
        parsed.append(load_scenario(case).source.boundary[0])
    assert parsed[0].tables == parsed[1].tables and parsed[0].velocity == parsed[1].velocity
    assert sorted(parsed[0].tables) == [0, 2] and parsed[0].velocity == {1: 0.0}


def test_an_inline_table_over_two_lines_points_to_the_note(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(SCENARIO + '[[source.boundary]]\nselect = { group = "zmax" }\n'
                    'velocity = { x = 0.0,\n             y = 0.0, z = -1e-4 }\n')
    with pytest.raises(InputError) as e:
        load_scenario(case)
    msg = str(e.value)
    assert msg.startswith("invalid TOML: Invalid initial character for a key part; an "
                          "inline table { ... } must be on one line in TOML 1.0 "
                          "(docs/scenario.md, \"Inline tables are one line\")"), msg
    assert msg.endswith("(case.toml, line 15)")
    assert "### Inline tables are one line" in (ROOT / "docs" / "scenario.md").read_text()


@pytest.mark.parametrize("text", ['v = { x = "{",\n y = 1 }\n', "dt = = 1.0\n",
                                  'a = { x = 1, }\n', 'a = "{"  # {\nb = = 2\n'])
def test_other_toml_errors_get_no_inline_table_hint(tmp_path, text):
    case = tmp_path / "case.toml"
    case.write_text(text)
    with pytest.raises(InputError) as e:
        load_scenario(case)
    hinted = "must be on one line" in str(e.value)
    assert hinted == text.startswith("v = {"), str(e.value)



def test_a_mesh_given_as_a_file_name_says_how_to_write_it():
    """``mesh = "part.msh"`` (a string where the mesh table goes) is one line saying the
    table to write; a string for another table keeps the plain message."""
    doc = _doc()
    doc["bodies"][0]["mesh"] = "part.msh"
    assert _message(doc) == ('expected a table, got a string; a mesh file is written '
                             '{ file = "part.msh" } (case.toml, bodies[0].mesh)')
    doc = _doc()
    doc["bodies"][0]["material"] = "steel"
    assert _message(doc) == "expected a table, got a string (case.toml, bodies[0].material)"
