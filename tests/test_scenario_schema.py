"""The declared schema: a formulation refuses the options it cannot use wherever they are
given (a mortar pair's ``slave`` elsewhere too), another's are checked and kept, and the
one error formatter writes a pydantic location as the key the user wrote (indices, no
union tags, [run] options given to a pair)."""

from __future__ import annotations

import copy

import pytest

from tetcontact.errors import InputError
from tetcontact.scenario import parse_scenario
from tetcontact.scenario.schema import FORMULATION_OPTIONS, MORTAR
from tetcontact.stepping.registry import formulation_names

BALL = {"shape": "sphere", "center": [0.0, 0.0, 0.0], "radius": 0.05, "size": 0.02}
LEGACY = {"run": {"formulation": "paper", "dt": 1.0, "steps": 1},
          "target": {"mesh": BALL},
          "source": {"mesh": {**BALL, "center": [0.2, 0.0, 0.0]},
                     "material": {"E": 5e7, "nu": 0.3},
                     "boundary": [{"select": {"surface": True}, "velocity": {"x": -1e-3}}]}}


def _bodies(contact: dict, run: dict | None = None) -> dict:
    return {"run": {"dt": 1.0, "steps": 1, **(run or {})},
            "bodies": [{"name": "a", "kind": "rigid", "mesh": BALL},
                       {"name": "b", "kind": "deformable", "mesh": LEGACY["source"]["mesh"],
                        "material": {"E": 5e7, "nu": 0.3},
                        "boundary": LEGACY["source"]["boundary"]}],
            "contact": [{"pair": ["b", "a"], **contact}]}


def _message(doc: dict) -> str:
    with pytest.raises(InputError) as e:
        parse_scenario(doc, "case.toml")
    assert "\n" not in str(e.value)
    return str(e.value)


def test_every_registered_formulation_declares_its_options():
    assert set(FORMULATION_OPTIONS) == set(formulation_names()) and MORTAR in FORMULATION_OPTIONS


@pytest.mark.parametrize(("formulation", "key", "value"), [
    ("frictionless", "max_contact_iterations", 5), ("coulomb", "max_cutbacks", 2),
    ("paper", "max_active_set_iterations", 5)])
def test_another_formulations_option_is_checked_and_kept(formulation, key, value):
    # a file switched to another formulation keeps its options: read, checked, not used
    doc = copy.deepcopy(LEGACY)
    doc["run"].update(formulation=formulation, **{key: value})
    assert getattr(parse_scenario(doc, "case.toml").run, key) == value
    doc["run"][key] = -1
    assert _message(doc).endswith(f"(case.toml, run.{key})")


@pytest.mark.parametrize(("formulation", "key", "words"), [
    ("paper", "friction", "formulation 'paper' takes no friction coefficient; use "
     "'frictionless' or 'coulomb'"),
    ("mortar", "friction", "the friction coefficient must be between 0 and"),
    ("mortar", "max_contact_iterations", "not used by the mortar formulation")])
def test_a_formulation_refuses_what_it_cannot_use_wherever_it_is_given(formulation, key,
                                                                         words):
    # mortar takes friction (stepping/mortar_friction.py): its range is checked
    value = (-0.3 if formulation == MORTAR else 0.3) if key == "friction" else 5
    doc = _bodies({"formulation": formulation, key: value})
    if formulation == MORTAR:
        doc["bodies"][0].update(kind="deformable", material={"E": 5e7, "nu": 0.3},
                                boundary=LEGACY["source"]["boundary"])
    msg = _message(doc)
    assert words in msg and msg.endswith(f"(case.toml, contact[0].{key})"), msg
    doc["run"][key] = doc["contact"][0].pop(key)  # given in [run]: said at run.KEY
    msg = _message(doc)
    assert words in msg and msg.endswith(f"(case.toml, run.{key})"), msg


def test_slave_is_a_mortar_option():
    # was: "unknown key 'slave'; valid keys: pair, formulation, ..."
    assert _message(_bodies({"formulation": "paper", "slave": "b"})) == (
        "formulation 'paper' takes no 'slave'; use 'mortar' (case.toml, contact[0].slave)")


@pytest.mark.parametrize(("change", "message"), [
    # a location through a list and a union tag (the mesh's shape, the material's model)
    (lambda d: d["source"]["boundary"][0]["velocity"].update(x="fast"),
     "expected a number, got a string (case.toml, source.boundary[0].velocity.x)"),
    (lambda d: d["target"]["mesh"].update(center=[0.0, "0", 0.0]),
     "expected a number, got a string (case.toml, target.mesh.center[1])"),
    (lambda d: d["source"]["material"].update(model="neo-hookean", E=-1.0),
     "Young's modulus must be > 0 Pa, got -1 (case.toml, source.material.E)"),
    # an unknown key: the closest of the table's keys, or its keys
    (lambda d: d["source"]["material"].update(Nu=0.3),
     "unknown key 'Nu'; did you mean 'nu'? (case.toml, source.material.Nu)"),
    (lambda d: d["target"]["mesh"].update(zzz=1),
     "unknown key 'zzz'; valid keys: shape, center, radius, size, refine, translate, rotate, "
     "scale (case.toml, target.mesh.zzz)"),
])
def test_the_key_is_written_as_in_the_file(change, message):
    doc = copy.deepcopy(LEGACY)
    change(doc)
    assert _message(doc) == message


def test_a_rigid_motion_needs_a_velocity_component():
    # was: accepted as no motion
    doc = _bodies({"formulation": "paper"})
    doc["bodies"][0]["motion"] = {"velocity": {}}
    assert _message(doc) == ("no velocity component given (x, y and/or z) (case.toml, "
                             "bodies[0].motion.velocity)")


def test_a_misspelt_run_key_of_a_bodies_document_gets_its_suggestion():
    # [run] of the [[bodies]] form also takes the pairs' formulation and options
    msg = _message(_bodies({"formulation": "paper"}, {"formulaton": "paper"}))
    assert msg == ("unknown key 'formulaton'; did you mean 'formulation'? (case.toml, "
                   "run.formulaton)")
