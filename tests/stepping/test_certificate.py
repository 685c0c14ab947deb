"""The step certificate (stepping/certificate.py): each measure on hand-built arrays with
answers worked out by hand; every formulation's run writes it into history.csv and
summary.json within its tolerances; a run whose certificate exceeds a tolerance stops
with exit 3 naming the condition (finite strain: after cutting the step back), never
``done``; the paper formulation's unchecked conditions; docs/scenario.md states it."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import RunFailure
from tetcontact.io.history import CERTIFICATE_COLUMNS
from tetcontact.stepping import certificate as certificate_module
from tetcontact.stepping.certificate import (
    CONDITIONS,
    CONE_TOL,
    FORCE_FLOOR,
    RESIDUAL_TOL,
    TENSILE_TOL,
    CertificateTolerances,
    StepCertificate,
    certify_nodal,
    cone_violation,
    enforce,
    equilibrium_residual,
    force_floor,
    penetration,
    stick_slip,
    summary_entry,
    tensile_ratio,
)

ROOT = Path(__file__).resolve().parents[2]
NAN = math.nan

# --------------------------------------------------------------------------- measures


def test_tensile_ratio_is_the_worst_pull_over_the_largest_push_on_the_active_set():
    f = np.array([3.0, -0.5, -5.0, -2.0])
    a = np.array([True, True, False, True])  # node 2 pulls harder but is not active
    assert tensile_ratio(f, a) == pytest.approx(2.0 / 3.0, rel=1e-15)
    assert tensile_ratio(np.array([3.0, 0.0, 1.0]), np.ones(3, bool)) == 0.0  # none pulls
    assert tensile_ratio(f, np.zeros(4, bool)) == 0.0  # empty active set
    assert tensile_ratio(np.array([-1.0, -4.0]), np.ones(2, bool)) == 1.0  # none pushes


def test_cone_violation_is_the_largest_excess_over_mu_lambda_per_largest_normal_force():
    t = np.array([[3.0, 4.0, 0.0],      # |t| = 5, mu lambda = 3: excess 2
                  [0.0, 0.0, 1.0],      # |t| = 1, mu lambda = 0.6: excess 0.4
                  [100.0, 0.0, 0.0]])   # outside the cone, but not active
    lam = np.array([10.0, 2.0, 1.0])
    a = np.array([True, True, False])
    assert cone_violation(t, lam, 0.3, a) == pytest.approx(2.0 / 10.0, rel=1e-15)
    assert cone_violation(t, lam, 0.6, a) == 0.0  # 5 <= 6 and 1 <= 1.2: inside
    assert cone_violation(t, lam, 0.3, np.zeros(3, bool)) == 0.0
    # a tangential force without a normal one is measured by the tangential force
    assert cone_violation(np.array([[0.0, 2.0, 0.0]]), np.zeros(1), 0.3,
                          np.ones(1, bool)) == 1.0


def test_cone_violation_of_round_off_forces_is_measured_against_the_force_floor():
    """A contact unloaded to round-off (forces of 1e-15 N) is not outside the cone: the
    excess is measured against the force floor of the step (here 1e-6 N)."""
    t = np.array([[2e-15, 0.0, 0.0]])
    lam = np.array([1e-15])
    a = np.ones(1, bool)
    assert cone_violation(t, lam, 0.3, a) == pytest.approx(1.7, rel=1e-12)  # no floor
    assert cone_violation(t, lam, 0.3, a, floor=1e-6) == pytest.approx(1.7e-9, rel=1e-12)
    # a floor below the forces changes nothing
    assert cone_violation(t * 1e15, lam * 1e15, 0.3, a, floor=1e-6) == pytest.approx(1.7)


def test_stick_slip_is_the_longest_slip_increment_of_a_stick_node():
    s = np.array([[3e-9, 4e-9, 0.0], [1e-6, 0.0, 0.0], [0.0, 0.0, 1e-9]])
    assert stick_slip(s, np.array([True, False, True])) == pytest.approx(5e-9, rel=1e-15)
    assert stick_slip(s, np.zeros(3, bool)) == 0.0


def test_penetration_is_the_deepest_negative_gap_ignoring_nan():
    assert penetration(np.array([0.1, -2e-9, NAN, -1e-9])) == 2e-9
    assert penetration(np.array([0.1, 0.0])) == 0.0  # touching is not penetrating
    assert penetration(np.array([NAN, NAN])) == 0.0
    assert penetration(np.zeros(0)) == 0.0


def test_equilibrium_residual_leaves_out_the_fixed_dofs_and_divides_by_the_largest_force():
    internal = np.array([5.0, -7.0, 0.0, 1e-3, 2.0, 0.0])
    contact = np.array([0.0, 0.0, 0.0, 0.0, 1.99, 0.0])
    fixed = np.array([0, 1])
    # r = (5, -7, 0, 1e-3, 1e-2, 0): reactions 7, free residual 1e-2, contact 1.99
    assert equilibrium_residual(internal, contact, fixed) == pytest.approx(1e-2 / 7.0,
                                                                           rel=1e-12)
    # a floor above every force is the reference
    assert equilibrium_residual(internal, contact, fixed, floor=100.0) == pytest.approx(
        1e-4, rel=1e-12)
    # no reaction: the contact force is the reference
    assert equilibrium_residual(internal[2:], contact[2:], np.zeros(0, np.int64)) == \
        pytest.approx(1e-2 / 1.99, rel=1e-12)
    assert internal[0] == 5.0 and contact[4] == 1.99  # the inputs are not changed
    # balanced: 0 whatever the forces; out of balance with no force at all: infinite
    assert equilibrium_residual(np.ones(3), np.ones(3), np.zeros(0, np.int64)) == 0.0
    assert equilibrium_residual(np.array([0.0, 1e-3]), np.zeros(2),
                                np.zeros(0, np.int64)) == math.inf


def test_force_floor_is_a_fraction_of_the_largest_stiffness_times_the_largest_motion():
    assert force_floor(np.array([2.0, -8.0, 1.0]), np.array([1e-3, -2e-3])) == \
        pytest.approx(FORCE_FLOOR * 8.0 * 2e-3, rel=1e-15)
    assert force_floor(np.zeros(0), np.ones(3)) == 0.0


def test_certify_nodal_builds_the_contact_force_from_the_active_normal_and_tangential_forces():
    normal = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    active = np.array([True, False])
    lam = np.array([4.0, -3.0])  # node 1 pulls, but is not active
    gap = np.array([-3e-9, 1e-3])
    fixed = np.array([5])  # node 1, z: reaction 2
    # internal forces: node 0 balanced by 4 n but 1e-3 out of balance at node 1, x
    internal = np.array([0.0, 0.0, 4.0, 1e-3, 0.0, 2.0])
    c = certify_nodal(internal, fixed, lam, normal, active, gap, floor=0.0)
    assert c == StepCertificate(penetration=3e-9, tensile=0.0, cone=0.0, stick_slip=0.0,
                                residual=pytest.approx(1e-3 / 4.0, rel=1e-12))
    # friction: t = (0.3, 0.4, 0) on node 0, |t| = 0.5 > mu lambda = 0.4
    t = np.array([[0.3, 0.4, 0.0], [9.0, 9.0, 9.0]])
    slip = np.array([[0.0, 2e-9, 0.0], [1.0, 1.0, 1.0]])
    internal_f = internal + np.array([0.3, 0.4, 0.0, 0.0, 0.0, 0.0])
    c = certify_nodal(internal_f, fixed, lam, normal, active, gap, 0.0, tangential=t,
                      mu=0.1, slip_increment=slip, stick=np.array([True, True]))
    assert c.cone == pytest.approx(0.1 / 4.0, rel=1e-12)
    assert c.stick_slip == 2e-9  # node 1's slip is not that of an active node
    assert c.residual == pytest.approx(1e-3 / 4.0, rel=1e-12)  # t is part of the balance
    # both active: node 1 pulls 3 against a push of 4; its force -3 n balances z
    internal_t = np.array([0.0, 0.0, 4.0, 1e-3, 0.0, -3.0])
    c = certify_nodal(internal_t, np.zeros(0, np.int64), lam, normal, np.ones(2, bool),
                      gap, 0.0)
    assert c.tensile == 0.75 and c.residual == pytest.approx(1e-3 / 4.0, rel=1e-12)


def test_check_describe_and_worst_treat_nan_as_a_failure():
    tol = CertificateTolerances(1e-6, 1e-6)
    assert (tol.tensile, tol.cone, tol.residual) == (TENSILE_TOL, CONE_TOL, RESIDUAL_TOL)
    c = StepCertificate(penetration=2e-6, tensile=0.0, cone=NAN, stick_slip=1e-6,
                        residual=1e-7)
    assert c.check(tol) == ("penetration", "cone")  # stick_slip at its tolerance passes
    assert c.check(dataclasses.replace(tol, unchecked=("penetration",))) == ("cone",)
    assert c.describe(("penetration", "cone"), tol) == (
        "penetration 2e-06 m > tolerance 1e-06 m, Coulomb cone violation nan > tolerance 1e-06")
    other = StepCertificate(penetration=1e-6, tensile=0.5, cone=0.0, stick_slip=0.0,
                            residual=NAN)
    for w in (c.worst(other), other.worst(c)):
        assert w.values()[:2] == (2e-6, 0.5) and w.stick_slip == 1e-6
        assert math.isnan(w.cone) and math.isnan(w.residual)
    assert c.worst(None) is c
    assert tuple(f.name for f in dataclasses.fields(StepCertificate)) == tuple(CONDITIONS)
    assert len(CERTIFICATE_COLUMNS) == len(CONDITIONS)


def test_enforce_raises_one_line_naming_each_failed_condition():
    tol = CertificateTolerances(1e-6, 1e-6)
    enforce(None, tol, 1)
    enforce(StepCertificate(penetration=1e-6, residual=RESIDUAL_TOL), tol, 1)
    with pytest.raises(RunFailure) as err:
        enforce(StepCertificate(tensile=0.5, residual=1e-3), tol, 3)
    msg = str(err.value)
    assert msg.startswith("step 3 is not certified: tensile normal force ratio 0.5 > "
                          "tolerance 1e-08, equilibrium residual ratio 0.001 > tolerance "
                          "1e-06;")
    assert '"The step certificate"' in msg and "\n" not in msg
    enforce(StepCertificate(tensile=0.5), dataclasses.replace(tol, unchecked=("tensile",)), 3)


def test_summary_entry_has_the_worst_value_its_step_the_tolerance_and_whether_checked():
    tol = CertificateTolerances(1e-8, 2e-8, unchecked=("tensile",))
    values = [(1, (0.0, 0.1, 0.0, 0.0, 1e-9)), (2, (3e-9, 0.2, 0.0, 0.0, 1e-10)),
              (3, (1e-9, NAN, 0.0, 0.0, 2e-9)), (4, (0.0, 0.9, 0.0, 0.0, 0.0)),
              (5, (0.0, NAN, 0.0, 0.0, 0.0))]
    s = summary_entry(values, tol)
    assert list(s) == list(CONDITIONS)
    assert s["penetration"] == {"worst": 3e-9, "step": 2, "tolerance": 1e-8, "checked": True}
    # NaN is the worst value (null in JSON), from its first step: a later larger value
    # or a later NaN does not move it
    assert s["tensile"] == {"worst": None, "step": 3, "tolerance": TENSILE_TOL,
                            "checked": False}
    assert s["cone"] == {"worst": 0.0, "step": 0, "tolerance": CONE_TOL, "checked": True}
    assert s["stick_slip"]["tolerance"] == 2e-8
    assert s["residual"] == {"worst": 2e-9, "step": 3, "tolerance": RESIDUAL_TOL,
                             "checked": True}
    assert summary_entry([], tol)["residual"]["worst"] == 0.0


# --------------------------------------------------------------------------- the runs

def _hemisphere(center: str, axis: str, size: float) -> str:
    """A TOML inline table (one line) for a hemisphere of radius 20 mm."""
    return (f'{{ shape = "hemisphere", center = {center}, radius = 0.02, axis = {axis}, '
            f'size = {size} }}')


# a block 30 x 30 x 20 mm on a rigid plate, its top pressed 0.1 mm per step (and pushed
# 0.02 mm along x): contact at every node of its bottom from step 1
BLOCK = """\
[run]
formulation = "{formulation}"
dt = 1.0
steps = {steps}
solver = "superlu"
{extra}
[target]
mesh = {{ shape = "box", lower = [-0.01, -0.01, -0.01], upper = [0.04, 0.04, 0.0], size = 0.01 }}

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.03, 0.03, 0.02], size = 0.01 }}
material = {{ {material}E = 5.0e7, nu = 0.3 }}

[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ x = 2e-5, y = 0.0, z = -1e-4 }}
"""
# two hemispheres 0.2 mm apart, "up" pressed down 0.5 mm per step (tests/stepping/
# test_run_mortar.py, coarser)
MORTAR = textwrap.dedent("""\
    [run]
    dt = 1.0
    steps = STEPS

    [[bodies]]
    name = "low"
    kind = "deformable"
    mesh = LOW_MESH
    material = { E = 1.0e7, nu = 0.3 }

    [[bodies.boundary]]
    select = { group = "flat" }
    velocity = { x = 0.0, y = 0.0, z = 0.0 }

    [[bodies]]
    name = "up"
    kind = "deformable"
    mesh = UP_MESH
    material = { E = 2.0e7, nu = 0.45 }

    [[bodies.boundary]]
    select = { group = "flat" }
    velocity = { x = 0.0, y = 0.0, z = -5e-4 }

    [[contact]]
    pair = ["low", "up"]
    formulation = "mortar"
    """).replace("LOW_MESH", _hemisphere("[0.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]", 0.008)).replace(
    "UP_MESH", _hemisphere("[0.0, 0.0, 0.0402]", "[0.0, 0.0, -1.0]", 0.007))
PAIR = "low-up"  # as written in [[contact]].pair (the slave is the finer mesh, up)

# formulation -> (the stepper's module, scenario text for `steps` steps and `extra` [run] lines)
CASES = {
    "paper": ("paper", lambda steps, extra="": BLOCK.format(
        formulation="paper", steps=steps, extra=extra, material="")),
    # the node-to-surface formulations build their tolerances in stepping/active_set.py
    "frictionless": ("active_set", lambda steps, extra="": BLOCK.format(
        formulation="frictionless", steps=steps, extra=extra, material="")),
    "coulomb": ("active_set", lambda steps, extra="": BLOCK.format(
        formulation="coulomb", steps=steps, extra="friction = 0.3\n" + extra, material="")),
    "finite_strain": ("active_set", lambda steps, extra="": BLOCK.format(
        formulation="frictionless", steps=steps, extra=extra,
        material='model = "neo-hookean", ')),
    "mortar": ("mortar", lambda steps, extra="": MORTAR.replace("STEPS", str(steps))),
}
# history.csv's certificate columns: one body, and a mortar pair (no friction: no cone,
# no stick slip)
ONE_BODY_COLUMNS = dict(zip(CONDITIONS, CERTIFICATE_COLUMNS, strict=True))
MORTAR_COLUMNS = {"penetration": f"{PAIR}_max_penetration",
                  "tensile": f"{PAIR}_tensile_ratio", "residual": "residual_ratio"}


def _run(tmp_path: Path, text: str) -> tuple[int, dict, list[dict]]:
    case = tmp_path / "case.toml"
    case.write_text(text)
    out = tmp_path / "out"
    rc = main(["run", str(case), "-o", str(out), "--quiet"])
    with open(out / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return rc, json.loads((out / "summary.json").read_text()), rows


def _tighten(monkeypatch, module: str, **tolerance: float) -> None:
    """The stepper ``module`` builds its tolerances with ``tolerance`` replaced."""
    real = certificate_module.CertificateTolerances
    monkeypatch.setattr(f"tetcontact.stepping.{module}.CertificateTolerances",
                        lambda *a, **k: dataclasses.replace(real(*a, **k), **tolerance))


@pytest.mark.parametrize("formulation", list(CASES))
def test_every_formulation_records_its_certificate_within_the_tolerances(tmp_path,
                                                                         formulation):
    rc, s, rows = _run(tmp_path, CASES[formulation][1](2))
    assert rc == 0 and s["status"] == "done" and len(rows) == 2
    columns = MORTAR_COLUMNS if formulation == "mortar" else ONE_BODY_COLUMNS
    cert = s["certificate"]
    assert list(cert) == list(CONDITIONS)
    h = min(b["element_size"] for b in s["bodies"].values()) if formulation == "mortar" \
        else min(s["source"]["element_size"], s["target"]["element_size"])
    assert cert["penetration"]["tolerance"] == pytest.approx(1e-6 * h, rel=1e-12)
    assert cert["stick_slip"]["tolerance"] == cert["penetration"]["tolerance"]
    assert (cert["tensile"]["tolerance"], cert["cone"]["tolerance"],
            cert["residual"]["tolerance"]) == (TENSILE_TOL, CONE_TOL, RESIDUAL_TOL)
    assert cert["tensile"]["checked"] == (formulation != "paper")
    for name, column in columns.items():
        v = np.array([float(r[column]) for r in rows])
        assert np.isfinite(v).all(), (name, v)
        if cert[name]["checked"]:
            assert (v <= cert[name]["tolerance"]).all(), (name, v)
        k = int(np.argmax(v))
        worst = cert[name]
        assert worst["worst"] == v[k] and worst["step"] == (k + 1 if v[k] > 0 else 0)
    assert any(float(r[columns["residual"]]) > 0.0 for r in rows)  # a measured value
    if formulation == "coulomb":  # the friction conditions are measured
        assert max(float(r["cone_violation"]) for r in rows) > 0.0
    assert all(int(r[f"{PAIR}_contact_nodes" if formulation == "mortar"
                      else "contact_nodes"]) > 0 for r in rows)


# (formulation, condition, tolerance): the tolerance is below the run's value at step 1
# (where that value is exactly zero, a penetration or a stick node's slip that the active
# set removes exactly, a tolerance below zero; tensile: the next test)
FORCED = [
    ("paper", "penetration", -1.0), ("paper", "residual", 1e-20),
    ("frictionless", "penetration", -1.0),
    ("frictionless", "residual", 1e-20),
    ("coulomb", "penetration", -1.0),
    ("coulomb", "cone", 1e-14), ("coulomb", "stick_slip", -1.0),
    ("coulomb", "residual", 1e-20),
    ("finite_strain", "penetration", -1.0),
    ("finite_strain", "residual", 1e-20),
    ("mortar", "penetration", 1e-12),
    ("mortar", "residual", 1e-20),
]
LABEL = {"penetration": "penetration", "tensile": "tensile normal force ratio",
         "cone": "Coulomb cone violation", "stick_slip": "stick-node slip",
         "residual": "equilibrium residual ratio"}


@pytest.mark.parametrize(("formulation", "condition", "tolerance"), FORCED)
def test_a_step_beyond_a_tolerance_stops_the_run_with_exit_3_naming_it(
        tmp_path, monkeypatch, capsys, formulation, condition, tolerance):
    module, text = CASES[formulation]
    extra = "max_cutbacks = 1\n" if formulation == "finite_strain" else ""
    _tighten(monkeypatch, module, **{condition: tolerance})
    rc, s, rows = _run(tmp_path, text(2, extra))
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 3 and len(err) == 1, err
    m = re.search(re.escape(LABEL[condition]) + r" ([^\s;,]+)( m)? > tolerance ([^\s;,]+)", err[0])
    assert m, err[0]
    assert float(m.group(1)) > tolerance and float(m.group(3)) == pytest.approx(tolerance)
    if formulation == "finite_strain":  # cut back first, then the run stops
        assert "could not be completed" in err[0] and "1 halvings" in err[0]
        assert "its step certificate failed" in err[0]
    else:
        assert "step 1 is not certified" in err[0] and "The step certificate" in err[0]
    assert s["status"] == "failed" and LABEL[condition] in s["message"]
    assert s["steps_completed"] == 0 and rows == []  # the failed step is not recorded


# a hemisphere pressed 0.3 mm per step onto a coarse faceted sphere: at step 3 an active
# node's closest point moves onto the next facet after the last solve
BALL_ON_BALL = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 3
solver = "superlu"

[target]
mesh = { shape = "sphere", center = [0.0, 0.0, -0.02], radius = 0.02, size = 0.004 }

[source]
mesh = SOURCE_MESH
material = { E = 1.0e7, nu = 0.3 }

[[source.boundary]]
select = { group = "flat" }
velocity = { x = 0.0, y = 0.0, z = -3e-4 }
""".replace("SOURCE_MESH", _hemisphere("[0.0, 0.0, 0.0202]", "[0.0, 0.0, -1.0]", 0.004))


def test_frictionless_equilibrium_is_measured_with_the_normals_its_solve_enforced(tmp_path):
    """The certificate of a curved faceted target: with the normals of the re-projection
    after the last solve the residual ratio was 0.098 at step 3 (exit 3)."""
    rc, s, rows = _run(tmp_path, BALL_ON_BALL)
    assert rc == 0 and s["status"] == "done" and int(rows[-1]["contact_nodes"]) >= 2
    assert max(float(r["residual_ratio"]) for r in rows) <= RESIDUAL_TOL


def _one_node_pulls(real):
    """``tensile_ratio`` with the weakest pushing active node's force reversed."""
    def measure(force_n, active):
        f, a = np.array(force_n, dtype=np.float64), np.asarray(active, dtype=bool)
        pushing = np.flatnonzero(a & (f > 0.0))
        if pushing.size:
            f[pushing[np.argmin(f[pushing])]] *= -1.0
        return real(f, active)
    return measure


# where each formulation measures its normal forces (certify_nodal: the module's own)
TENSILE_AT = {"paper": "paper", "frictionless": "certificate", "coulomb": "certificate",
              "finite_strain": "certificate", "mortar": "certificate"}


@pytest.mark.parametrize("formulation", [f for f in CASES if f != "paper"])
def test_a_pulling_active_node_stops_the_run_with_exit_3(tmp_path, monkeypatch, capsys,
                                                         formulation):
    """One active node of the formulation's own normal forces made to pull, at the
    default tolerance: the measure sees the real forces (a zero array would pass)."""
    where = f"tetcontact.stepping.{TENSILE_AT[formulation]}.tensile_ratio"
    monkeypatch.setattr(where, _one_node_pulls(tensile_ratio))
    extra = "max_cutbacks = 1\n" if formulation == "finite_strain" else ""
    rc, s, rows = _run(tmp_path, CASES[formulation][1](2, extra))
    err = capsys.readouterr().err
    m = re.search(r"tensile normal force ratio ([^\s;,]+) > tolerance 1e-08", err)
    assert rc == 3 and m and float(m.group(1)) > TENSILE_TOL, err
    assert s["status"] == "failed" and "tensile normal force ratio" in s["message"]
    assert s["steps_completed"] == 0 and rows == []


def test_a_finite_strain_sub_step_whose_certificate_fails_is_cut_back_and_retried(
        tmp_path, monkeypatch):
    import tetcontact.stepping.finite_strain as fs

    real, calls = fs.certify_nodal, []

    def failing_once(*a, **k):
        calls.append(1)
        c = real(*a, **k)
        return dataclasses.replace(c, residual=1.0) if len(calls) == 1 else c

    monkeypatch.setattr(fs, "certify_nodal", failing_once)
    rc, s, rows = _run(tmp_path, CASES["finite_strain"][1](1))
    assert rc == 0 and s["status"] == "done"
    assert s["step_control"]["cutbacks"] == [1] and len(calls) == 3  # two half steps
    assert 0.0 < float(rows[0]["residual_ratio"]) <= RESIDUAL_TOL  # not the failed one


def test_paper_records_tensile_forces_without_stopping(tmp_path, monkeypatch):
    monkeypatch.setattr("tetcontact.stepping.paper.tensile_ratio",
                        _one_node_pulls(tensile_ratio))
    rc, s, rows = _run(tmp_path, CASES["paper"][1](1))
    assert rc == 0 and s["status"] == "done" and len(rows) == 1
    assert float(rows[0]["tensile_ratio"]) > TENSILE_TOL  # recorded
    assert s["certificate"]["tensile"] == {"worst": float(rows[0]["tensile_ratio"]),
                                           "step": 1, "tolerance": TENSILE_TOL,
                                           "checked": False}


def test_paper_single_pass_does_not_check_penetration(tmp_path, monkeypatch):
    _tighten(monkeypatch, "paper", penetration=-1.0)
    rc, s, rows = _run(tmp_path, CASES["paper"][1](1, "max_contact_iterations = 1\n"))
    assert rc == 0 and s["status"] == "done" and len(rows) == 1
    assert s["certificate"]["penetration"]["checked"] is False
    assert s["certificate"]["residual"]["checked"] is True


# --------------------------------------------------------------------------- the docs


def test_docs_state_the_certificate_columns_and_tolerances():
    text = (ROOT / "docs" / "scenario.md").read_text()
    m = re.search(r"\n## The step certificate\n(.*?)(\n## |\Z)", text, re.S)
    assert m, "docs/scenario.md lost its section 'The step certificate'"
    section = m.group(1)
    for name in (*CERTIFICATE_COLUMNS, *MORTAR_COLUMNS.values(), "pen_tol", "certificate",
                 *CONDITIONS):
        assert f"`{name.replace(PAIR, 'PAIR')}`" in section, name
    for const, value in (("TENSILE_TOL", TENSILE_TOL), ("CONE_TOL", CONE_TOL),
                         ("RESIDUAL_TOL", RESIDUAL_TOL), ("FORCE_FLOOR", FORCE_FLOOR)):
        stated = re.findall(rf"`{const}` \(?=? ?([0-9.e+-]+)", section)
        assert stated and all(float(v) == value for v in stated), (const, stated)
