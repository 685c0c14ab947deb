"""A Neo-Hookean body in dual mortar contact on 2 ranks against the serial run
(``stepping/mortar_bodies.py``, "A distributed run"): each rank assembles the internal
force and tangent of its own cells, the corrections go through PETSc's ``factor_sum``,
and the norms that decide Newton are the ranks' largest. The same history.csv forces
(1e-6 relative to the run's largest force), the same contact node sets at every step,
the same final positions (1e-9 m) and the same Newton iteration counts, solve by solve,
on both ranks and serially (recorded by a wrapper around ``MortarBodies.advance``).
Before, the run was refused ("finite-strain bodies run by mortar on one process only",
exit 2).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run, wrapper

import tetcontact

pytestmark = requires_mpi

HEMI = 'shape = "hemisphere", radius = 0.02'


def _case(low_kind: str, sideways: float = 0.0, friction: float = 0.0) -> str:
    """A Neo-Hookean hemisphere (the slave) pressed 0.8 mm a step onto a linear one
    (``deformable``) or a rigid one; ``sideways`` [m/s] slides it, ``friction`` the
    pair's Coulomb coefficient."""
    low_solid = ("" if low_kind == "rigid" else """
material = { E = 1.0e7, nu = 0.3 }
element = "tet4"

[[bodies.boundary]]
select = { group = "flat" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }
""")
    return f"""
[run]
dt = 1.0
steps = 3

[[bodies]]
name = "low"
kind = "{low_kind}"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], size = 0.006 }}
{low_solid}
[[bodies]]
name = "up"
kind = "deformable"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0402], axis = [0.0, 0.0, -1.0], size = 0.005 }}
material = {{ model = "neo-hookean", E = 2.0e6, nu = 0.45 }}
element = "tet4"

[[bodies.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = {sideways}, y = 0.0, z = -8e-4 }}

[[contact]]
pair = ["low", "up"]
formulation = "mortar"
slave = "up"
friction = {friction}
"""


# every rank appends each step's Newton counts (solve by solve) and cut-backs to its file
RECORD = """
import json
from tetcontact.stepping import mortar_bodies
_advance = mortar_bodies.MortarBodies.advance
def _recorded(self, *args, **kwargs):
    out = _advance(self, *args, **kwargs)
    with open(os.environ["NEWTON_LOG"] + f".{RANK}", "a") as f:
        f.write(json.dumps([list(self.last_newton), self.last_cutbacks]) + "\\n")
    return out
mortar_bodies.MortarBodies.advance = _recorded
"""


def _newton(log: Path, rank: int) -> list:
    return [json.loads(line) for line in Path(f"{log}.{rank}").read_text().splitlines()]


def _agree(tmp_path: Path, text: str, monkeypatch):
    scenario = tmp_path / "case.toml"
    scenario.write_text(text)
    script = wrapper(tmp_path, None, RECORD)
    res, logs = {}, {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        logs[label] = tmp_path / f"newton_{label}"
        monkeypatch.setenv("NEWTON_LOG", str(logs[label]))
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks,
                script=script)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    assert par.summary["contact"]["solver"] == "petsc"
    assert par.summary["distribution"]["parts"] == 2
    pair = ref.summary["contact"]["pair"]
    cols = [f"{pair}_force_{c}" for c in "xyz"]
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 1.0, "the case must make contact (newtons)"
    assert np.abs(F - F_ref).max() <= 1e-6 * scale
    nodes = f"{pair}_contact_nodes"
    assert list(par.history[nodes]) == list(ref.history[nodes])
    assert ref.history[nodes][0] < ref.history[nodes][-1]  # the zone grows
    for i in range(len(ref.body("up").files)):
        a = ref.body("up").arrays(i)["contact_pressure"]
        b = par.body("up").arrays(i)["contact_pressure"]
        np.testing.assert_array_equal(np.flatnonzero(a), np.flatnonzero(b))
    for name, body in ref.bodies.items():
        if body.kind == "deformable":
            d = np.abs(par.body(name).arrays(-1)["deformed"] - body.arrays(-1)["deformed"])
            assert d.max() <= 1e-9, name
    # the same Newton decisions: counts solve by solve, cut-backs, on every rank
    serial = _newton(logs["serial"], 0)
    assert len(serial) == 3 and all(n for n, _ in serial)  # Newton ran at every step
    assert max(max(n) for n, _ in serial) >= 2
    assert _newton(logs["petsc2"], 0) == serial
    assert _newton(logs["petsc2"], 1) == serial
    return ref


@pytest.mark.parametrize("low_kind", [
    pytest.param("rigid", id="rigid-master"),
    pytest.param("deformable", id="linear-master", marks=pytest.mark.slow)])
def test_neo_hookean_mortar_two_ranks_agree_with_serial(tmp_path, monkeypatch, low_kind):
    _agree(tmp_path, _case(low_kind), monkeypatch)


@pytest.mark.slow
def test_neo_hookean_mortar_friction_two_ranks_agree_with_serial(tmp_path, monkeypatch):
    # the slip block (friction's spring) in rank 0's part of every Newton tangent only
    ref = _agree(tmp_path, _case("rigid", sideways=4e-4, friction=0.3), monkeypatch)
    assert ref.summary["friction"]["pairs"][0]["slip_nodes"] > 0  # the spring is used


# rank 1 alone finds det F <= 0 at the first trial of the first solve's second Newton
# iterate (its third internal force): both ranks must halve that step alike
INVERT_ON_RANK_1 = """
if RANK == 1:
    from tetcontact.fem import total_lagrangian
    _force = total_lagrangian.TotalLagrangian.internal_force
    _calls = [0]
    def _inverted_once(self, u):
        _calls[0] += 1
        if _calls[0] == 3:
            raise total_lagrangian.InvertedIterate(0, 1, -0.5)
        return _force(self, u)
    total_lagrangian.TotalLagrangian.internal_force = _inverted_once
"""


@pytest.mark.slow
def test_an_inversion_on_one_rank_is_every_rank_s(tmp_path, monkeypatch):
    scenario = tmp_path / "case.toml"
    scenario.write_text(_case("rigid").replace("steps = 3", "steps = 1"))
    logs = {}
    for label, ranks, patch in (("serial", None, RECORD),
                                ("petsc2", 2, RECORD + INVERT_ON_RANK_1)):
        logs[label] = tmp_path / f"newton_{label}"
        monkeypatch.setenv("NEWTON_LOG", str(logs[label]))
        script = wrapper(tmp_path, None, patch)
        r = run(["run", str(scenario), "-o", str(tmp_path / label), "--quiet"],
                ranks=ranks, script=script, timeout=120.0)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
    serial, two = _newton(logs["serial"], 0), _newton(logs["petsc2"], 0)
    assert _newton(logs["petsc2"], 1) == two
    # the halved correction (not a full step) costs the first solve an iterate
    assert two[0][0][0] > serial[0][0][0]
    assert tetcontact.read_results(tmp_path / "petsc2").summary["status"] == "done"
