"""The compressible Neo-Hookean law: energy, stress and tangent against each other by
central differences, its small-strain limit, objectivity, and J <= 0."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.materials import InvertedDeformation, LinearElastic, NeoHookean, make_material

MAT = NeoHookean(5.0e7, 0.45)


def _F(scale=0.3, shape=(6, 2), seed=3):
    rng = np.random.default_rng(seed)
    return np.eye(3) + scale * rng.standard_normal(shape + (3, 3))


def test_stress_is_the_central_difference_of_the_energy():
    F = _F()
    P = MAT.stress(F)
    h = 1e-6
    fd = np.empty_like(P)
    for i in range(3):  # the 9 components of F
        for J in range(3):
            dF = np.zeros((3, 3))
            dF[i, J] = h
            fd[..., i, J] = (MAT.energy(F + dF) - MAT.energy(F - dF)) / (2 * h)
    assert np.abs(P - fd).max() <= 1e-6 * np.abs(P).max()


def test_tangent_is_the_central_difference_of_the_stress_at_large_strain():
    F = _F(0.4, seed=5)
    A = MAT.tangent(F)
    h = 1e-7
    fd = np.empty_like(A)
    for k in range(3):
        for L in range(3):
            dF = np.zeros((3, 3))
            dF[k, L] = h
            fd[..., k, L] = (MAT.stress(F + dF) - MAT.stress(F - dF)) / (2 * h)
    assert np.abs(A - fd).max() <= 1e-6 * np.abs(A).max()
    assert np.abs(A - np.einsum("...iJkL->...kLiJ", A)).max() <= 1e-12 * np.abs(A).max()


def test_small_strain_limit_is_linear_elasticity():
    lin = LinearElastic(MAT.E, MAT.nu)
    A0 = MAT.tangent(np.eye(3))
    C = lin.elasticity_tensor()
    assert np.abs(A0 - C).max() <= 1e-12 * np.abs(C).max()
    assert np.abs(MAT.stress(np.eye(3))).max() == 0.0
    G = 1e-7 * np.random.default_rng(0).standard_normal((3, 3))
    P, S = MAT.stress(np.eye(3) + G), lin.stress(np.eye(3) + G)
    assert np.abs(P - S).max() <= 1e-6 * np.abs(S).max()  # second order in |G|


def test_rigid_rotation_gives_zero_stress_and_cauchy_is_p_ft_over_j():
    c, s = np.cos(0.7), np.sin(0.7)
    Q = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.abs(MAT.stress(Q)).max() <= 1e-9  # [Pa], of a 5e7 Pa modulus
    F = _F(0.2, seed=7)
    P = MAT.stress(F)
    sig = MAT.cauchy_stress(F)
    J = np.linalg.det(F)
    ref = P @ np.swapaxes(F, -1, -2) / J[..., None, None]
    assert np.abs(sig - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.abs(sig - np.swapaxes(sig, -1, -2)).max() <= 1e-9 * np.abs(sig).max()


def test_uniaxial_confined_closed_form():
    lam, mu = MAT.lame()
    for la in (0.5, 0.8, 1.3):
        P = MAT.stress(np.diag([1.0, 1.0, la]))
        assert P[2, 2] == pytest.approx((mu * (la ** 2 - 1) + lam * np.log(la)) / la, rel=1e-13)


@pytest.mark.parametrize("J", [0.0, -0.1, np.nan])
def test_non_positive_jacobian_is_refused(J):
    F = np.tile(np.eye(3), (4, 1, 1))
    F[2] = np.diag([1.0, 1.0, J])
    for f in (MAT.stress, MAT.tangent, MAT.energy):
        with pytest.raises(InvertedDeformation) as exc:
            f(F)
        assert exc.value.count == 1 and exc.value.index == 2


def test_parameters_from_mu_kappa_and_from_the_scenario_table():
    m = NeoHookean.from_mu_kappa(1.0e6, 5.0e7)
    lam, mu = m.lame()
    assert mu == pytest.approx(1.0e6, rel=1e-13)
    assert m.kappa == pytest.approx(5.0e7, rel=1e-13)
    assert lam == pytest.approx(5.0e7 - 2.0e6 / 3.0, rel=1e-13)
    assert make_material({"model": "neo-hookean", "E": 5e7, "nu": 0.45}) == MAT
    with pytest.raises(InputError, match="mu and kappa"):
        NeoHookean.from_mu_kappa(-1.0, 1.0)
    with pytest.raises(InputError, match="nu must satisfy"):
        NeoHookean(1e7, 0.5)


def test_default_cauchy_stress_of_the_interface_is_p_ft_over_j():
    from tetcontact.materials import MaterialModel

    F = _F(0.2, seed=11)
    assert np.allclose(MaterialModel.cauchy_stress(MAT, F), MAT.cauchy_stress(F), rtol=1e-10,
                       atol=1e-6)
    lin = LinearElastic(MAT.E, MAT.nu)
    assert np.array_equal(lin.cauchy_stress(F), lin.stress(F))


def test_mu_kappa_in_a_material_table_and_in_the_scenario():
    import copy

    from tetcontact.scenario import parse_scenario

    ref = NeoHookean.from_mu_kappa(3.0e6, 4.0e7)
    m = make_material({"model": "neo-hookean", "mu": 3.0e6, "kappa": 4.0e7})
    assert m == ref
    with pytest.raises(InputError, match=r"unknown parameter 'kappa'.*\(material\.kappa\)"):
        make_material({"model": "neo-hookean", "E": 5e7, "kappa": 4.0e7})
    with pytest.raises(InputError, match=r"missing parameter 'kappa'"):
        make_material({"model": "neo-hookean", "mu": 3.0e6})
    doc = {"run": {"formulation": "frictionless", "dt": 1.0, "steps": 1},
           "target": {"mesh": {"shape": "box", "lower": [-0.03, -0.03, -0.01],
                               "upper": [0.03, 0.03, 0.0], "size": 0.01}},
           "source": {"mesh": {"shape": "hemisphere", "center": [0.0, 0.0, 0.0202],
                               "radius": 0.02, "axis": [0.0, 0.0, -1.0], "size": 0.006},
                      "material": {"model": "neo-hookean", "mu": 3.0e6, "kappa": 4.0e7},
                      "boundary": [{"select": {"group": "flat"}, "velocity": {"z": -1e-4}}]}}
    src = parse_scenario(copy.deepcopy(doc)).source
    assert (src.E, src.nu, src.material_model) == (ref.E, ref.nu, "neo-hookean")
    doc["source"]["material"] = {"model": "linear-elastic", "mu": 3.0e6, "kappa": 4.0e7}
    with pytest.raises(InputError, match="unknown key 'mu'"):
        parse_scenario(doc)


def test_compiled_tangent_is_the_numpy_form_bit_for_bit(monkeypatch):
    """The compiled tangent (one pass over the points) gives the bits of the NumPy
    einsum form, at F = I, with exact zeros in F and on many points."""
    import tetcontact.materials.neo_hookean as nh

    if not nh.HAVE_NUMBA:
        pytest.skip("numba is not installed: the NumPy form is the only one")
    law = nh.NeoHookean(5e7, 0.49)
    rng = np.random.default_rng(1)
    F = np.eye(3) + 0.1 * rng.standard_normal((500, 4, 3, 3))
    F[..., 0, 1] = 0.0
    F[0] = np.eye(3)
    compiled = [law.tangent(F), law.tangent(np.eye(3))]
    monkeypatch.setattr(nh, "HAVE_NUMBA", False)
    plain = [law.tangent(F), law.tangent(np.eye(3))]
    for a, b in zip(compiled, plain, strict=True):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
