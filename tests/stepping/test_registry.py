"""The formulation registry, the Stepper protocol and the saved StepperState."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.errors import InputError
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_box
from tetcontact.model import Problem, RigidMotion
from tetcontact.scenario import FORMULATIONS, SHAPES, SOLVERS, RunSpec, parse_scenario
from tetcontact.stepping.base import (
    STATE_FORMAT,
    StateFormatError,
    Stepper,
    StepperContext,
    StepperState,
)
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.registry import (
    RIGID_FIXED,
    RIGID_PRESCRIBED,
    RIGID_TRANSLATING,
    formulation_names,
    get_formulation,
    make_stepper,
    rigid_pair_formulation_names,
    rigid_use,
)
from tetcontact.stepping.setup import Driven

DELTA = 1.0e-4  # top face motion per step [m]


def _context() -> StepperContext:
    """A 3 x 3 x 2 cm block whose top face moves down by DELTA per step onto a rigid box
    just below it (contact from step 1); every top DOF is driven (no rigid motion)."""
    src = generate_box((0.0, 0.0, 1e-5), (0.03, 0.03, 0.02), size=0.01)
    tgt = RigidTarget(generate_box((-0.01, -0.01, -0.01), (0.04, 0.04, 0.0), size=0.01))
    top = src.node_groups["zmax"]
    dofs = (3 * top[:, None] + np.arange(3)).ravel()
    vel = np.tile([0.0, 0.0, -DELTA], top.size)
    o = np.argsort(dofs)
    return StepperContext.rigid_pair(SourceBody(src), Material(5e7, 0.3), tgt,
                                     Driven(dofs=dofs[o], velocity=vel[o]), 1.0,
                                     translation=np.array([0.0, 0.0, -DELTA]), solver="superlu")


def _run_spec(name: str) -> RunSpec:
    return RunSpec(formulation=name, dt=1.0, steps=3)


def _field(res, name: str) -> np.ndarray:
    """A step result's field: of the one body (``StepResult``), or of every body one after
    the other (a mortar step's ``bodies``)."""
    if hasattr(res, "bodies"):
        return np.concatenate([np.ravel(getattr(b, name)) for b in res.bodies.values()])
    return getattr(res, name)


def _through_npz(state: StepperState) -> StepperState:
    """``state`` written to and read back from an .npz as the run does (no pickle)."""
    buf = io.BytesIO()
    np.savez(buf, **state.to_arrays())
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as z:
        return StepperState.from_arrays({k: z[k] for k in z.files})


def test_the_scenario_takes_its_choices_from_the_registries():
    from tetcontact.mesh.generate import SHAPES as generators
    from tetcontact.solve.base import registered_backends

    assert formulation_names() == ("paper", "frictionless", "coulomb", "mortar")
    # the [source]/[target] form's: one deformable body against one rigid body
    assert FORMULATIONS == rigid_pair_formulation_names() == ("paper", "frictionless",
                                                              "coulomb")
    assert SHAPES == tuple(generators)
    assert SOLVERS == ("auto", *registered_backends())


@pytest.mark.parametrize("name", formulation_names())
def test_every_formulation_is_a_stepper_with_every_member(name):
    st = make_stepper(name, _context(), _run_spec(name))
    assert isinstance(st, Stepper)
    for method in ("advance", "state", "load_state", "reset_solver_state"):
        assert callable(getattr(type(st), method, None)), method
    res = st.advance()
    assert res.step == st.step == 1 and res.contact_nodes > 0
    assert st.substeps_total >= 1 and st.contact_iterations_total >= 1
    assert 0.0 < st.pen_tol < 1e-6 * 0.02
    assert st.state().formulation == name


@pytest.mark.parametrize("name", formulation_names())
def test_options_come_from_the_run_keys_of_their_names(name):
    f = get_formulation(name)
    run = dataclasses.replace(_run_spec(name), max_contact_iterations=7,
                              max_active_set_iterations=9)
    opts = f.options_from(run)
    fields = [x.name for x in dataclasses.fields(opts)]
    # a field without a run key (mortar's method) keeps its default
    assert fields and all(getattr(opts, k) == getattr(run, k, x.default)
                          for x in dataclasses.fields(opts) for k in [x.name])
    assert make_stepper(name, _context(), run).max_iter == getattr(opts, fields[0])


def test_an_unknown_formulation_lists_the_registered_ones():
    with pytest.raises(InputError) as exc:
        get_formulation("penalty")
    assert "registered formulations: paper, frictionless, coulomb" in str(exc.value)
    data = {"run": {"formulation": "penalty", "dt": 1.0, "steps": 1},
            "target": {"mesh": {"file": "t.msh"}}, "source": {"mesh": {"file": "s.msh"}}}
    with pytest.raises(InputError) as exc:
        parse_scenario(data, "case.toml")
    msg = str(exc.value)
    assert "'penalty'" in msg and "paper, frictionless, coulomb" in msg \
        and "run.formulation" in msg


@pytest.mark.parametrize("name", formulation_names())
def test_a_state_round_trips_by_name_and_resumes_bitwise(name):
    a = make_stepper(name, _context(), _run_spec(name))
    a.advance()
    saved = a.state()
    entries = saved.to_arrays()
    # named entries, one scalar per counter: nothing packed by position
    assert {"format", "formulation", "step", "time"} <= set(entries)
    assert all(np.ndim(entries[f"counter.{k}"]) == 0 for k in saved.counters)
    assert "counters" not in entries and "array.counters" not in entries
    back = _through_npz(saved)
    assert (back.formulation, back.step, back.format) == (name, 1, STATE_FORMAT)
    assert back.time.hex() == saved.time.hex() and back.counters == saved.counters
    assert back.arrays.keys() == saved.arrays.keys()
    for k, v in saved.arrays.items():
        assert back.arrays[k].dtype == v.dtype and back.arrays[k].tobytes() == v.tobytes(), k
    ra = a.advance()
    b = make_stepper(name, _context(), _run_spec(name))
    b.load_state(back)
    rb = b.advance()
    for f in ("points", "contact_force", "von_mises"):
        assert _field(ra, f).tobytes() == _field(rb, f).tobytes(), f
    assert (a.step, a.substeps_total, a.contact_iterations_total) == (
        b.step, b.substeps_total, b.contact_iterations_total)


def test_a_counter_added_later_keeps_the_others_meaning():
    s = StepperState("paper", 3, 3.0, {"substeps_total": 4, "contact_iterations_total": 9},
                     {"x": np.arange(6.0).reshape(2, 3)})
    grown = dataclasses.replace(s, counters={"new_total": 1, **s.counters})
    back = _through_npz(grown)
    assert back.counters == {"new_total": 1, "substeps_total": 4, "contact_iterations_total": 9}


@pytest.mark.parametrize("entries, found", [
    # format 3 (tetcontact before the named state): counters packed by position
    ({"x": np.zeros((2, 3)), "counters": np.array([3, 4, 9]), "time": np.array([3.0])}, None),
    ({"format": np.int64(STATE_FORMAT + 1), "formulation": np.str_("paper"),
      "step": np.int64(1), "time": np.float64(1.0)}, STATE_FORMAT + 1),
])
def test_a_state_of_another_format_is_refused(entries, found):
    with pytest.raises(StateFormatError) as exc:
        StepperState.from_arrays(entries)
    assert exc.value.found == found


def test_a_state_of_another_formulation_is_refused():
    st = make_stepper("frictionless", _context(), _run_spec("frictionless"))
    paper_state = make_stepper("paper", _context(), _run_spec("paper")).state()
    with pytest.raises(ValueError, match="formulation 'paper', not 'frictionless'"):
        st.load_state(paper_state)
    incomplete = dataclasses.replace(st.state(), arrays={})
    with pytest.raises(ValueError, match="no array u"):
        st.load_state(incomplete)


def _two_deformable(ctx: StepperContext) -> StepperContext:
    """``ctx``'s problem with its rigid body made a deformable block (held at its base)."""
    from tetcontact.model import DEFORMABLE, Body, ContactPair, Problem

    src = ctx.deformable
    low = generate_box((0.0, 0.0, -0.02), (0.03, 0.03, 0.0), size=0.01)
    base = low.node_groups["zmin"]
    dofs = np.sort((3 * base[:, None] + np.arange(3)).ravel())
    other = Body("low", DEFORMABLE, low, low.element, material=src.material,
                 driven=Driven(dofs=dofs, velocity=np.zeros(dofs.size)))
    problem = Problem.from_bodies([ctx.problem.bodies[0], other],
                                  [ContactPair(src.name, "low", "")])
    return StepperContext(problem, 0, 1.0, solver="superlu")


@pytest.mark.parametrize("name", rigid_pair_formulation_names())
def test_a_formulation_refuses_bodies_it_does_not_take_in_one_line(name):
    ctx = _two_deformable(_context())
    with pytest.raises(InputError) as exc:
        make_stepper(name, ctx, _run_spec(name), key="contact[0].formulation")
    msg = str(exc.value)
    assert "\n" not in msg and msg.endswith("(contact[0].formulation)")
    assert (f"formulation '{name}' takes one contact pair of a deformable body against a "
            "rigid one, not 2 bodies (2 deformable and 0 rigid)") in msg
    # mortar takes the same problem
    st = make_stepper("mortar", ctx, _run_spec("mortar"))
    assert st.state().formulation == "mortar"


def test_the_declarations_decide_what_each_formulation_takes():
    d, r = "deformable", "rigid"
    paper, mortar = get_formulation("paper"), get_formulation("mortar")
    assert paper.refusal_of([d, r], [(d, r)]) is None
    what, why = paper.refusal_of([d, r], [(d, r), (r, d)])
    assert what == "pairs" and why.endswith("not 2 contact pairs")
    assert paper.refusal_of([d, r, r], [(d, r)])[0] == "bodies"
    assert mortar.refusal_of([d, d, r], [(d, d), (d, r)]) is None
    assert mortar.refusal_of([d, r, r], [(r, r)]) == (
        "bodies", "a contact pair needs at least one deformable body")
    assert mortar.takes() == ("any number of contact pairs of a deformable body against a "
                              "rigid one or two deformable bodies")


def test_what_a_rigid_body_may_do_is_declared_on_the_registry_line():
    decl = {n: (get_formulation(n).rigid, get_formulation(n).rigid_load)
            for n in formulation_names()}
    assert decl == {"paper": (RIGID_FIXED, False), "frictionless": (RIGID_PRESCRIBED, True),
                    "coulomb": (RIGID_PRESCRIBED, True),
                    "mortar": (RIGID_TRANSLATING, False)}
    still = {"moves": False, "rotates": False, "loaded": False}
    turns = {**still, "moves": True, "rotates": True}
    for name in formulation_names():  # a held rigid body: every formulation
        assert get_formulation(name).rigid_refusal(**still) is None
    paper, fl, mortar = (get_formulation(n) for n in ("paper", "frictionless", "mortar"))
    what, why = paper.rigid_refusal(**{**still, "moves": True})
    assert what == "motion" and why.startswith("formulation 'paper' holds its rigid target "
                                               "fixed") and "'frictionless' or 'coulomb'" in why
    assert fl.rigid_refusal(**{**turns, "loaded": True}) is None
    # load control with friction: declared by the line (both node-to-surface ones take it)
    assert fl.rigid_load_friction and get_formulation("coulomb").rigid_load_friction
    assert fl.rigid_refusal(**{**still, "moves": True, "loaded": True}, friction=0.3) is None
    assert dataclasses.replace(fl, rigid_load_friction=False).rigid_refusal(
        **{**still, "moves": True, "loaded": True}, friction=0.3)[0] == "load"
    assert mortar.rigid_refusal(**{**still, "moves": True}) is None  # a translation
    assert mortar.rigid_refusal(**turns)[0] == "motion"
    assert mortar.rigid_refusal(**{**still, "moves": True, "loaded": True})[0] == "motion"
    with pytest.raises(ValueError, match="load control with prescribed motion only"):
        dataclasses.replace(paper, rigid_load=True)


def test_make_stepper_refuses_a_rigid_motion_its_formulation_does_not_take():
    ctx = _context()
    c = ctx.problem.bodies[1]
    moving = RigidMotion((0.0, 0.0, 0.0), motion=(0.0, 0.0, -1e-4, None, None, None))
    loaded = RigidMotion((0.0, 0.0, 0.0), motion=(0.0, 0.0, None, 0.0, 0.0, 0.0),
                         load=(None, None, -10.0, None, None, None))
    assert rigid_use(loaded) == {"moves": True, "rotates": True, "loaded": True}

    def with_motion(motion):
        bodies = [b if b.name != c.name else dataclasses.replace(b, motion=motion)
                  for b in ctx.problem.bodies]
        return dataclasses.replace(ctx, problem=Problem.from_bodies(bodies, ctx.problem.pairs))

    with pytest.raises(InputError) as exc:
        make_stepper("paper", with_motion(moving), _run_spec("paper"))
    assert str(exc.value) == (f"rigid body '{c.name}': formulation 'paper' holds its rigid "
                              "target fixed; a moving or load-controlled rigid body runs with "
                              "formulation 'frictionless' or 'coulomb' (run.formulation)")
    run = dataclasses.replace(_run_spec("coulomb"), friction=0.3)
    frictional = make_stepper("coulomb", with_motion(loaded), run)
    assert frictional.rigid is not None and frictional.fric is not None
    assert make_stepper("frictionless", with_motion(moving),
                        _run_spec("frictionless")).rigid is not None
