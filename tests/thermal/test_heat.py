"""Heat conduction, contact conductance and thermal strain against closed forms."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.heat import (
    boundary_flux,
    capacity_matrix,
    conduction_matrix,
    convection,
    thermal_strain_forces,
)
from tetcontact.materials import LinearElastic
from tetcontact.mesh.generate import generate_cached
from tetcontact.validation.thermal import (
    pressure_dependent_conductance,
    two_bars_in_contact,
    two_blocks_in_series,
)


@pytest.fixture(scope="module", params=[1, 2], ids=["tet4", "tet10"])
def block(request):
    return generate_cached("box", lower=(0, 0, 0), upper=(0.01, 0.02, 0.03), size=0.006,
                           order=request.param)


def test_conduction_of_a_linear_field_is_exact(block):
    """K T of a linear T: zero at interior nodes (a patch test) and, summed over a face,
    the flux k |grad T| A; constants are in K's null space."""
    k = 12.0
    K = conduction_matrix(block.points, block.cells, k)
    assert np.abs(K @ np.ones(block.n_points)).max() < 1e-12 * abs(K).max()
    T = 300.0 + 1000.0 * block.points[:, 2]
    r = K @ T
    bottom = np.unique(block.face_groups["zmin"])
    top = np.unique(block.face_groups["zmax"])
    inner = np.setdiff1d(np.arange(block.n_points), np.concatenate([bottom, top]))
    assert np.abs(r[inner]).max() < 1e-10 * np.abs(r).max()
    q = k * 1000.0 * 0.01 * 0.02  # [W] leaving through the top (entering at the bottom)
    assert r[top].sum() == pytest.approx(q, rel=1e-10)
    assert r[bottom].sum() == pytest.approx(-q, rel=1e-10)


def test_capacity_flux_and_convection_integrate_exactly(block):
    C = capacity_matrix(block.points, block.cells, 4.0e6)
    vol = 0.01 * 0.02 * 0.03
    assert C.sum() == pytest.approx(4.0e6 * vol, rel=1e-12)
    faces = block.face_groups["zmax"]
    assert boundary_flux(block.points, faces, 5.0e3).sum() == pytest.approx(5.0e3 * 2e-4,
                                                                            rel=1e-12)
    H, f = convection(block.points, faces, 25.0, 350.0)
    assert H.sum() == pytest.approx(25.0 * 2e-4, rel=1e-12)
    assert f.sum() == pytest.approx(25.0 * 350.0 * 2e-4, rel=1e-12)


def test_a_uniform_temperature_rise_expands_a_free_block_without_stress(block):
    """u = alpha dT (x - x0) and no stress, from K u = f_th with a statically
    determinate support."""
    mat = LinearElastic(7e10, 0.33)
    alpha, dT = 2.3e-5, 80.0
    K = StiffnessAssembler(block.cells, block.n_points).assemble(block.points, mat)
    f = thermal_strain_forces(block.points, block.cells, mat.lame(), alpha,
                              np.full(block.n_points, dT))
    x = block.points
    a = int(np.argmin(np.linalg.norm(x, axis=1)))
    b = int(np.argmin(np.linalg.norm(x - (0.01, 0, 0), axis=1)))
    c = int(np.argmin(np.linalg.norm(x - (0, 0.02, 0), axis=1)))
    fixed = np.array([3 * a, 3 * a + 1, 3 * a + 2, 3 * b + 1, 3 * b + 2, 3 * c + 2])
    free = np.setdiff1d(np.arange(3 * block.n_points), fixed)
    u = np.zeros(3 * block.n_points)
    u[free] = spla.spsolve(K[free][:, free].tocsc(), f[free])
    expected = alpha * dT * (x - x[a])
    assert np.abs(u.reshape(-1, 3) - expected).max() < 1e-9 * np.abs(expected).max()


@pytest.mark.parametrize("order", [1, 2], ids=["tet4", "tet10"])
def test_two_blocks_in_series_on_non_matching_meshes(order):
    """Q = A (T1 - T2) / (H1/k1 + 1/h + H2/k2) and the jump q/h, to 1e-8."""
    r = two_blocks_in_series(order=order)
    assert r.heat_flow == pytest.approx(r.reference, rel=1e-8)
    assert r.reaction == pytest.approx(r.reference, rel=1e-8)
    assert r.jump == pytest.approx(r.jump_reference, rel=1e-8)
    assert r.jump_spread < 1e-8 * r.jump_reference


def test_the_interface_temperature_of_two_bars_converges_to_the_effusivity_mean():
    """Semi-infinite solids in perfect contact: T_i = (e1 T1 + e2 T2)/(e1 + e2); the error
    falls with the mesh and the step (h halved, dt quartered)."""
    coarse = two_bars_in_contact(size=0.003, dt=0.2, steps=10, compare_from=3)
    fine = two_bars_in_contact(size=0.0015, dt=0.05, steps=40, compare_from=12)
    assert fine.max_error < 1e-3
    assert coarse.max_error > 3.0 * fine.max_error


def test_heat_follows_the_pressure_dependent_conductance_and_not_an_open_gap():
    r = pressure_dependent_conductance()
    assert r.pressure[0] == 0.0 and r.heat_flow[0] == 0.0  # open: no heat crosses
    assert (np.diff(r.pressure[1:]) > 0).all()
    assert r.max_error < 1e-8


def test_a_steady_body_whose_temperature_nothing_fixes_is_refused():
    from tetcontact.errors import RunFailure
    from tetcontact.model.thermal import ThermalBoundary, ThermalProperties
    from tetcontact.stepping.thermal import ThermalBody, ThermalField

    a = generate_cached("box", lower=(0, 0, 0), upper=(0.01, 0.01, 0.01), size=0.005)
    b = generate_cached("box", lower=(0, 0, 0.011), upper=(0.01, 0.01, 0.02), size=0.005)
    field = ThermalField([
        ThermalBody("a", a, ThermalProperties(10.0),
                    (ThermalBoundary(a.face_groups["zmin"], "temperature", 350.0),)),
        ThermalBody("b", b, ThermalProperties(10.0),
                    (ThermalBoundary(b.face_groups["zmax"], "flux", 1e3),))], "steady", 1.0)
    with pytest.raises(RunFailure, match="'b': nothing fixes its temperature"):
        field.solve(1.0, [])


def test_a_block_on_an_isothermal_rigid_mould_by_node_to_surface():
    """Q = A (T_r - T_top) / (1/h + H/k) through the node-to-surface conductance; tet4
    and tet10 faces."""
    from tetcontact.model.thermal import Conductance, ThermalBoundary, ThermalProperties
    from tetcontact.stepping.thermal import SurfaceContact, ThermalBody, ThermalField

    for order in (1, 2):
        m = generate_cached("box", lower=(0, 0, 0), upper=(0.01, 0.01, 0.02), size=0.005,
                            order=order)
        field = ThermalField([ThermalBody("part", m, ThermalProperties(15.0), (
            ThermalBoundary(m.face_groups["zmax"], "temperature", 300.0),))], "steady", 1.0)
        faces = m.face_groups["zmin"]
        active = np.zeros(m.n_points, dtype=bool)
        active[np.unique(faces)] = True
        res = field.solve(1.0, [SurfaceContact("part-mould", "part", faces, active,
                                               np.zeros(m.n_points), 450.0,
                                               Conductance(5e3), body_first=False)])
        q = 1e-4 * (450.0 - 300.0) / (1 / 5e3 + 0.02 / 15.0)
        assert res.heat_flow["part-mould"] == pytest.approx(q, rel=1e-10)
        bottom = res.temperature["part"][np.unique(faces)]
        assert np.ptp(bottom) < 1e-9 and bottom[0] == pytest.approx(450.0 - q / 1e-4 / 5e3)
        flux = res.heat_flux["part"]
        assert np.abs(flux[:, 2] - q / 1e-4).max() < 1e-8 * q / 1e-4  # upward, uniform
