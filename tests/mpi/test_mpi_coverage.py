"""What runs under ``mpirun`` beyond the agreement test's cases, on 2 ranks against the
serial run: a surface load (``[[source.load]]`` pressure) in the one-body path, Coulomb
friction at small strain (a hemisphere pressed and slid), and a rigid body that moves
(prescribed velocity) or is load-controlled against a deformable block, frictionless
and with Coulomb friction (the rigid body's placement is the same decision on every
rank); the forces of history.csv agree to 1e-6 of the largest, the contact sets are
identical at every step (read back through the ``.pvtu`` pieces), the final positions
to 1e-9 m."""

from __future__ import annotations

import numpy as np
import pytest
from mpi_launch import error_lines, plate_case, requires_mpi, run, scenario_text

import tetcontact

pytestmark = requires_mpi

# an inward pressure on the hemisphere's curved surface (the side that meets the
# target): a load on the contact zone and on the free surface around it
PRESSURE = """
[[source.load]]
select = { group = "curved" }
pressure = [[0.0, 0.0], [3.0, 1.5e4]]
"""


def _col(history, name: str) -> str:
    """The history column ``name``: as written by a [source]/[target] run, or the pair's
    ``PAIR_name`` of a [[bodies]] run."""
    if name in history.dtype.names:
        return name
    (col,) = [n for n in history.dtype.names if n.endswith("_" + name) and "-" in n]
    return col


def _agree(tmp_path, text: str, body=None):
    case = tmp_path / "case.toml"
    case.write_text(text)
    res = {}
    for label, ranks in (("serial", None), ("two", 2)):
        out = tmp_path / label
        r = run(["run", str(case), "-o", str(out), "--quiet"], ranks=ranks)
        assert r.returncode == 0, (label, r.stderr)
        assert error_lines(r.stderr) == []
        res[label] = tetcontact.read_results(out)
    ref, two = res["serial"], res["two"]
    cols = tuple(_col(ref.history, c) for c in ("force_x", "force_y", "force_z"))
    nodes = _col(ref.history, "contact_nodes")
    rigid = tuple(n for n in ref.history.dtype.names if n.startswith("punch_"))
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([two.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 0.1 and ref.history[nodes][-1] >= 5  # it makes contact
    assert np.abs(F - F_ref).max() <= 1e-6 * scale
    for c in rigid:  # the rigid body's placement [m, rad] and force [N], moment [N m]
        tol = 1e-9 if c[-2] in "ur" else 1e-6 * scale * (1.0 if c[-2] == "f" else 0.04)
        assert np.abs(two.history[c] - ref.history[c]).max() <= tol, c
    assert list(two.history[nodes]) == list(ref.history[nodes])
    a, b = (ref, two) if body is None else (ref.body(body), two.body(body))
    assert b.files[0].suffix == ".pvtu"
    for i in range(len(a.files)):
        np.testing.assert_array_equal(np.flatnonzero(b.arrays(i)["contact"]),
                                      np.flatnonzero(a.arrays(i)["contact"]))
    assert np.abs(b.arrays(-1)["deformed"] - a.arrays(-1)["deformed"]).max() <= 1e-9
    return ref


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_surface_pressure_two_ranks_agree_with_serial(tmp_path, formulation):
    text = scenario_text(formulation, "tet4", steps=3) + PRESSURE
    ref = _agree(tmp_path, text)
    if formulation != "paper":
        return
    # the load acts: without it the contact force differs
    plain = tmp_path / "plain"
    (tmp_path / "plain.toml").write_text(scenario_text(formulation, "tet4", steps=3))
    r = run(["run", str(tmp_path / "plain.toml"), "-o", str(plain), "--quiet"])
    assert r.returncode == 0, r.stderr
    fz = tetcontact.read_results(plain).history["force_z"][-1]
    assert abs(ref.history["force_z"][-1] - fz) > 1e-3 * abs(fz)


BLOCK = ('{ shape = "box", lower = [-0.02, -0.02, -0.02], upper = [0.02, 0.02, 0.0], '
         'size = 0.004 }')
BOTTOM = "{ point = [0.0, 0.0, -0.02], normal = [0.0, 0.0, -1.0] }"


def _rigid_case(rigid: str, friction: float = 0.0, steps: int = 3) -> str:
    """A rigid sphere 0.5 mm above an elastic block held at its bottom."""
    return f"""
[run]
dt = 1.0
steps = {steps}

[[bodies]]
name = "punch"
kind = "rigid"
mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0205], radius = 0.02, size = 0.004 }}
{rigid}

[[bodies]]
name = "block"
kind = "deformable"
mesh = {BLOCK}
material = {{ E = 1.0e7, nu = 0.3 }}
element = "tet4"

[[bodies.boundary]]
select = {{ surface = true, halfspace = {BOTTOM} }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

[[contact]]
pair = ["block", "punch"]
formulation = "frictionless"
friction = {friction}
"""


@pytest.mark.parametrize("rigid", [
    pytest.param("motion = { velocity = { z = -5e-4 } }", id="moving",
                 marks=pytest.mark.slow),
    pytest.param("load = { force = { z = [[0.0, 0.0], [3.0, -60.0]] } }", id="loaded",
                 marks=pytest.mark.slow)])
def test_rigid_body_two_ranks_agree_with_serial(tmp_path, rigid):
    ref = _agree(tmp_path, _rigid_case(rigid), body="block")
    assert ref.history[_col(ref.history, "contact_nodes")][-1] >= 5
    # the rigid body's series (a moving body) is written whole by rank 0
    assert all(f.suffix == ".vtu" for f in tetcontact.read_results(tmp_path / "two")
               .body("punch").files)


@pytest.mark.slow
def test_coulomb_two_ranks_agree_with_serial(tmp_path):
    """Small-strain Coulomb friction (the linear stepper's stick/slip and slip bound on
    2 ranks): the hemisphere pressed 0.6 mm a step and slid 0.2 mm a step along x."""
    text = scenario_text("coulomb", "tet4", steps=3).replace(
        "steps = 3\n", "steps = 3\nfriction = 0.3\n", 1).replace(
        "velocity = { x = 0.0,", "velocity = { x = 2e-4,")
    ref = _agree(tmp_path, text)
    F = np.column_stack([ref.history[f"force_{c}"] for c in "xyz"])
    assert np.abs(F[-1, 0]) > 0.05 * np.abs(F[-1, 2])  # it slides: a tangential force


@pytest.mark.slow
def test_loaded_rigid_body_with_friction_two_ranks_agree_with_serial(tmp_path):
    """A load-controlled rigid plate (a z force) slid along x on a linear-elastic block
    with Coulomb friction: the load control's condensation with the tangential law on 2
    ranks (the Neo-Hookean block's twin: tests/mpi/test_mpi_finite_strain.py)."""
    ref = _agree(tmp_path, plate_case(), body="block")
    fx, fz = (ref.history[_col(ref.history, f"force_{c}")][-1] for c in "xz")
    assert abs(fx) > 0.05 * abs(fz)  # the friction force carries the slide
