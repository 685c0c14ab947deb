"""Coulomb friction in dual mortar pairs (stepping/mortar_friction.py): a block sliding on
a deformable block and on a rigid one (|F_t| = mu F_n, the pair's forces summing to
zero), a block that sticks, mu = 0 bitwise the frictionless stepper, the state round
trip, the refusals."""

from __future__ import annotations

import numpy as np
import pytest
from mortar_cases import assert_friction_round_trip, block_mesh

from tetcontact.errors import InputError
from tetcontact.materials.linear import LinearElastic
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Driven, Problem
from tetcontact.stepping.mortar import MortarOptions, MortarStepper

MU = 0.3


def _face(mesh, z, vel):
    """Every DOF of the face z = ``z`` driven at ``vel`` [m/s]."""
    on = np.flatnonzero(np.abs(mesh.points[:, 2] - z) < 1e-12)
    return Driven((3 * on[:, None] + np.arange(3)).ravel().astype(np.int64),
                  np.tile(np.asarray(vel, float), on.size))


def _blocks(vx, vz=1e-3, rigid=False, nu=0.0, order=1):
    """A 1 m block (3^3 cubes, slave "up", top driven at (vx, 0, -vz)) on a 2 m x 2 m x
    0.5 m block (5 cubes a side, bottom held; or rigid), meshed independently."""
    low = block_mesh(5, (-0.5, -0.5, 0.0), (1.5, 1.5, 0.5), 1, 1)
    up = block_mesh(3, (0.0, 0.0, 0.5), (1.0, 1.0, 1.0), order, 2)
    bl = (Body("low", RIGID, low, low.element) if rigid else
          Body("low", DEFORMABLE, low, low.element, LinearElastic(1e7, nu),
               _face(low, 0.0, (0.0, 0.0, 0.0))))
    bu = Body("up", DEFORMABLE, up, up.element, LinearElastic(1e7, nu),
              _face(up, 1.0, (vx, 0.0, -vz)))
    return Problem.from_bodies([bl, bu], [ContactPair("up", "low", "mortar")])


def _stepper(prob, mu=MU, method="eliminate"):
    return MortarStepper(prob, "up", "low", 1.0, "superlu",
                         MortarOptions(method=method, friction=(mu,)))


@pytest.mark.parametrize("rigid,method", [(False, "eliminate"), (False, "saddle"),
                                          (True, "eliminate")])
def test_sliding_block_carries_mu_times_the_normal_force(rigid, method):
    """Pressed by 1 mm and moved 100 mm per step: every active node slips, |F_t| / F_n =
    mu to 1e-6, the cone holds at every node, the forces on the two bodies sum to zero."""
    st = _stepper(_blocks(0.1, rigid=rigid), method=method)
    for _ in range(2):
        res = st.advance()
        f = res.pairs[0].friction
        assert f.stick_nodes == 0 and f.slip_nodes == res.contact_nodes == 16
        assert abs(f.tangential_force / f.normal_force / MU - 1.0) < 1e-6
        assert res.certificate.cone < 1e-8 and res.certificate.residual < 1e-10
        total = res.bodies["up"].contact_force.sum(axis=0)
        # against the slide (x, z components: the deformed normals tilt by ~1e-4)
        assert abs(total[0] + MU * total[2]) < 1e-3 * MU * total[2]
        if not rigid:
            both = total + res.bodies["low"].contact_force.sum(axis=0)
            assert np.abs(both).max() < 1e-12 * np.abs(total).max()
    summary = st.friction_summary()
    assert summary["slip_nodes"] == 16 and summary["dissipation"] > 0.0


def test_small_shift_sticks():
    """A tangential motion below the slip limit: every active node sticks, the relative
    slip is zero to round-off, |F_t| < mu F_n."""
    st = _stepper(_blocks(1e-4))
    res = st.advance()
    f = res.pairs[0].friction
    assert f.slip_nodes == 0 and f.stick_nodes == res.contact_nodes == 16
    assert f.stick_slip < 1e-12 and res.certificate.stick_slip < st.pen_tol
    assert 0.0 < f.tangential_force < MU * f.normal_force
    # the slave's motion at the interface is the master's there (nodal slip ~ 0)
    assert res.certificate.cone == 0.0


def test_zero_friction_is_the_frictionless_stepper_bitwise():
    prob = _blocks(0.01)
    a = MortarStepper(prob, "up", "low", 1.0, "superlu")
    b = _stepper(prob, mu=0.0)
    assert b.friction is None
    for _ in range(2):
        ra, rb = a.advance(), b.advance()
    assert np.array_equal(a.u, b.u) and np.array_equal(a.lam, b.lam)
    assert np.array_equal(ra.force, rb.force)


def test_state_round_trip_is_bitwise():
    prob = _blocks(0.1)
    assert_friction_round_trip(lambda: _stepper(prob))


def test_refusals():
    with pytest.raises(InputError, match="tet4 slave"):
        _stepper(_blocks(0.1, order=2))
    with pytest.raises(InputError, match="friction coefficients"):
        MortarStepper(_blocks(0.1), "up", "low", 1.0, "superlu",
                      MortarOptions(friction=(0.3, 0.3)))


def _scenario(tmp_path, text):
    from tetcontact.scenario import load_scenario

    path = tmp_path / "case.toml"
    path.write_text(text)
    return load_scenario(path)


def test_example_writes_the_friction_columns(tmp_path, monkeypatch):
    """examples/two_blocks_friction.toml: the pair's friction columns, |F_t| = mu F_n."""
    from pathlib import Path

    from tetcontact.stepping.run import run_scenario

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    src = Path(__file__).parents[2] / "examples" / "two_blocks_friction.toml"
    scenario = _scenario(tmp_path, src.read_text().replace("steps = 4", "steps = 1"))
    run_scenario(scenario, tmp_path / "out", quiet=True)
    lines = (tmp_path / "out" / "history.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = dict(zip(header, lines[1].split(","), strict=True))
    assert header.index("low-up_stick_nodes") < header.index("residual_ratio")
    assert int(row["low-up_stick_nodes"]) == 0 and int(row["low-up_slip_nodes"]) > 0
    ratio = float(row["low-up_tangential_force"]) / float(row["low-up_normal_force"])
    assert abs(ratio / 0.3 - 1.0) < 1e-3


def test_tet10_slave_with_friction_is_refused_in_one_line(tmp_path, monkeypatch):
    from pathlib import Path

    from tetcontact.stepping.run import run_scenario

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    src = Path(__file__).parents[2] / "examples" / "two_blocks_friction.toml"
    text = src.read_text().replace('material = { E = 5.0e7, nu = 0.3 }',
                                   'material = { E = 5.0e7, nu = 0.3 }\nelement = "tet10"')
    with pytest.raises(InputError, match=r"^contact\[0\]\.friction: .*tet4 slave") as e:
        run_scenario(_scenario(tmp_path, text), tmp_path / "out", quiet=True)
    assert "\n" not in str(e.value)


def test_friction_with_a_neo_hookean_body_runs(tmp_path, monkeypatch):
    """examples/two_blocks_friction.toml with its upper block Neo-Hookean (refused in one
    line before): the pair's friction columns, |F_t| = mu F_n of the full slide."""
    from pathlib import Path

    from tetcontact.stepping.run import run_scenario

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    src = Path(__file__).parents[2] / "examples" / "two_blocks_friction.toml"
    text = src.read_text().replace('material = { E = 5.0e7, nu = 0.3 }',
                                   'material = { model = "neo-hookean", E = 5.0e7, nu = 0.3 }',
                                   1).replace("steps = 4", "steps = 1")
    assert "neo-hookean" in text
    run_scenario(_scenario(tmp_path, text), tmp_path / "out", quiet=True)
    lines = (tmp_path / "out" / "history.csv").read_text().splitlines()
    row = dict(zip(lines[0].split(","), lines[1].split(","), strict=True))
    assert int(row["low-up_stick_nodes"]) == 0 and int(row["low-up_slip_nodes"]) > 0
    ratio = float(row["low-up_tangential_force"]) / float(row["low-up_normal_force"])
    assert abs(ratio / 0.3 - 1.0) < 1e-3


@pytest.mark.parametrize("method", ["eliminate", "saddle"])
def test_partial_slip_settles_with_a_stick_zone_and_a_slipping_rim(method):
    """nu = 0.3 blocks pressed by 1 mm and moved 0.1 mm sideways: the interface's
    Poisson expansion slips at the rim while its middle sticks. Every step settles (the
    linearized slip block; a plain direction fixed point flipped the rim nodes until exit
    3), the four interior nodes stick, every slip node is on the rim, on the cone
    (|f_t| = mu f_n to 1e-6) and its force opposes its slip; stick nodes do not slip."""
    st = _stepper(_blocks(1e-4, nu=0.3), method=method)
    for _ in range(2):
        res = st.advance()
        f = res.pairs[0].friction
        assert f.stick_nodes >= 4 and f.slip_nodes >= 3
        assert f.stick_nodes + f.slip_nodes == res.contact_nodes == 16
        p, a = st.pairs[0], st.friction.k[0]
        d = np.zeros(p.n)
        d[p.last_coupling.nodes] = p.last_coupling.d
        fn = p.lam * d
        X = p.sb.mesh.points
        rim = (np.abs(X[:, 0]) < 1e-9) | (np.abs(X[:, 0] - 1.0) < 1e-9) | \
            (np.abs(X[:, 1]) < 1e-9) | (np.abs(X[:, 1] - 1.0) < 1e-9)
        stick, slip = a["stick"] & p.active, p.active & ~a["stick"]
        assert np.all(stick[p.active & ~rim]) and np.all(rim[slip])
        ft, s = a["ft"][slip], a["slip"][slip]
        fmag, smag = np.linalg.norm(ft, axis=1), np.linalg.norm(s, axis=1)
        assert np.abs(fmag / (MU * fn[slip]) - 1.0).max() < 1e-6
        assert np.all(np.einsum("ij,ij->i", ft, s) / (fmag * smag) < -1.0 + 1e-6)
        assert np.all(np.linalg.norm(a["ft"][stick], axis=1) < MU * fn[stick])
        assert f.stick_slip < 1e-12  # ~0 beside slips of 1e-5 m
        # the residual: the slip block's force k (I - d d^T) s of the last solve, left by
        # directions settled to DIRECTION_TOL = 1e-8 (4e-10 measured)
        assert res.certificate.cone < 1e-8 and res.certificate.residual < 1e-8
        assert res.iterations <= 25
    assert all(int(k) <= 12 for k in st.friction.state.outer)


def test_failure_states_the_solve_limit_with_friction(monkeypatch):
    """A step that runs out of solves says how many it had: max_active_set_iterations
    plus the friction's outer iterations (it said "after 50 iterations" before)."""
    from tetcontact.errors import RunFailure
    from tetcontact.stepping import mortar_friction

    monkeypatch.setattr(mortar_friction, "MAX_OUTER_ITERATIONS", 2)
    st = MortarStepper(_blocks(1e-4, nu=0.3), "up", "low", 1.0, "superlu",
                       MortarOptions(friction=(MU,), max_active_set_iterations=4))
    with pytest.raises(RunFailure, match=r"after 6 solves \(run\.max_active_set_iterations "
                       r"= 4 plus 2 for the friction's outer iterations\)") as e:
        st.advance()
    assert "\n" not in str(e.value)


def test_friction_beside_a_neo_hookean_body_elsewhere_runs(tmp_path):
    # the stack of examples/stack.toml: the top block Neo-Hookean, friction on the pair
    # of the two linear blocks low and mid (refused at contact[1].friction before): the
    # system's Newton solves carry the friction
    import json
    import tomllib
    from pathlib import Path

    from tetcontact.scenario import parse_scenario
    from tetcontact.stepping.run import run_scenario

    root = Path(__file__).resolve().parents[2]
    d = tomllib.loads((root / "examples" / "stack.toml").read_text())
    d["run"].update(steps=1)
    d["run"].pop("snapshots", None)
    for b in d["bodies"]:
        if b["kind"] == "deformable":
            b["mesh"]["size"] = 0.003
        if b["name"] == "top":
            b["material"]["model"] = "neo-hookean"
    d["contact"][1]["friction"] = 0.3
    run_scenario(parse_scenario(d, tmp_path / "stack.toml"), tmp_path / "out", quiet=True)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "done"
    for name, c in summary["certificate"].items():
        assert not c["checked"] or c["worst"] <= c["tolerance"], (name, c)
