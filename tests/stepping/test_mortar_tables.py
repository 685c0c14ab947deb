"""Velocity tables in a mortar problem (``stepping/mortar.py``: a rigid body's
translation and the driven DOFs follow ``Body.translation`` / ``Driven.displacement``),
and every rigid body's history columns (``stepping/mortar_problem.py``): a rigid master
moved up by a table into a held hemisphere gives the forces of the hemisphere driven
down by the same table against the held master (the same relative motion, the same
integrals but for a translation); after the table stops, the force stays."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

HEMI = 'shape = "hemisphere", radius = 0.02'
TABLE = "[[0.0, {v}], [2.0, {v}], [2.0, 0.0]]"  # [m/s]: 2 s at v, then held
SEARCH_TOL = 2e-5  # the forces of two accepted states (pen_tol / d, below)


def _case(rigid_moves: bool) -> str:
    up, down = TABLE.format(v=4e-4), TABLE.format(v=-4e-4)
    motion = f"motion = {{ velocity = {{ x = 0.0, y = 0.0, z = {up} }} }}" if rigid_moves \
        else ""
    drive = "0.0" if rigid_moves else down
    return f"""
[run]
dt = 1.0
steps = 3
snapshots = []
solver = "superlu"

[[bodies]]
name = "low"
kind = "rigid"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], size = 0.005 }}
{motion}

[[bodies]]
name = "up"
kind = "deformable"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0402], axis = [0.0, 0.0, -1.0], size = 0.005 }}
material = {{ E = 2.0e7, nu = 0.3 }}

[[bodies.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = {drive} }}

[[contact]]
pair = ["low", "up"]
formulation = "mortar"
slave = "up"
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for moves in (True, False):
        tmp = tmp_path_factory.mktemp("moves" if moves else "driven")
        (tmp / "case.toml").write_text(_case(moves))
        run_scenario(load_scenario(tmp / "case.toml"), tmp / "out", quiet=True)
        out[moves] = read_results(tmp / "out")
    return out


def test_a_rigid_master_follows_its_velocity_table(runs):
    h = runs[True].history
    np.testing.assert_allclose(h["low_uz"], [4e-4, 8e-4, 8e-4], rtol=0, atol=1e-18)
    assert np.all(h["low_ux"] == 0.0) and np.all(h["low_rz"] == 0.0)
    fz = h["low-up_force_z"]
    assert fz[0] > 1.0 and fz[1] > fz[0]  # pressed harder in the second second
    # held: the same force, to the search's tolerance (an accepted state's gaps are
    # within pen_tol = 1e-6 h: about pen_tol / d of the force at the approach d, 6e-6)
    assert abs(fz[2] - fz[1]) <= SEARCH_TOL * abs(fz[1])
    # the force on the rigid body is the pair's on the slave, opposed (M^T lambda n)
    np.testing.assert_allclose(h["low_fz"], -fz, rtol=1e-10)
    # its moment about its reference point (the centroid of its tets, on the axis): a
    # force along the axis has none beyond the slave's asymmetric mesh
    assert np.abs([h["low_mx"], h["low_my"], h["low_mz"]]).max() <= 0.02 * 0.02 * fz.max()
    # the moving master's series places it at each step
    low = runs[True].body("low")
    assert np.abs(low.arrays(-1)["displacement"][:, 2] - 8e-4).max() <= 1e-15


def test_the_rigid_table_gives_the_forces_of_the_driven_table(runs):
    """The hemisphere driven down by the table against the held rigid one: the same
    relative motion, the same forces (to the search's tolerance, as above)."""
    a, b = runs[True].history, runs[False].history
    fa = np.column_stack([a[f"low-up_force_{c}"] for c in "xyz"])
    fb = np.column_stack([b[f"low-up_force_{c}"] for c in "xyz"])
    assert np.abs(fa - fb).max() <= SEARCH_TOL * np.abs(fb).max()
    assert list(a["low-up_contact_nodes"]) == list(b["low-up_contact_nodes"])
    # the held rigid body's columns: no motion, the same force on it
    assert np.all(b["low_uz"] == 0.0)
    np.testing.assert_allclose(b["low_fz"], -b["low-up_force_z"], rtol=1e-10)
