"""Materials behind one interface: stress and tangent from F, the internal-force vector and
the tangent assembly, the registry by model name."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from tetcontact.errors import InputError, RunFailure
from tetcontact.fem import (
    Material,
    StiffnessAssembler,
    assemble_internal_force,
    element_stresses,
    element_tangents,
)
from tetcontact.materials import (
    DEFAULT_MATERIAL,
    LinearElastic,
    MaterialModel,
    get_material,
    make_material,
    material_names,
)
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.scenario import parse_scenario

#: Parameters of every registered model for these tests (a new model adds its line).
EXAMPLES = {"linear-elastic": {"E": 5.0e7, "nu": 0.3}, "neo-hookean": {"E": 5.0e7, "nu": 0.3}}


@dataclass(frozen=True)
class SaintVenantKirchhoff(MaterialModel):
    """A finite-strain law for the tests only: S = lam tr(E) I + 2 mu E, P = F S, with
    E = (F^T F - I) / 2. Its tangent is written out by hand; the tests check it against
    differences and use it to check the assembly of a nonlinear tangent."""

    name: ClassVar[str] = "test-svk"
    parameter_names: ClassVar[tuple[str, ...]] = ("lam", "mu")
    is_linear: ClassVar[bool] = False

    lam: float
    mu: float

    def _pk2(self, F):
        E = 0.5 * (np.swapaxes(F, -1, -2) @ F - np.eye(3))
        return self.lam * np.trace(E, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) \
            + 2.0 * self.mu * E

    def stress(self, F):
        return F @ self._pk2(F)

    def tangent(self, F):
        d = np.eye(3)
        S = self._pk2(F)
        FFt = F @ np.swapaxes(F, -1, -2)
        # A_iJkL = d_ik S_LJ + lam F_iJ F_kL + mu (F_iL F_kJ + (F F^T)_ik d_JL)
        return (np.einsum("ik,...LJ->...iJkL", d, S)
                + self.lam * np.einsum("...iJ,...kL->...iJkL", F, F)
                + self.mu * (np.einsum("...iL,...kJ->...iJkL", F, F)
                             + np.einsum("...ik,JL->...iJkL", FFt, d)))


def _materials():
    out = [make_material({"model": name, **EXAMPLES[name]}) for name in material_names()]
    return out + [SaintVenantKirchhoff(2.0e7, 1.0e7)]


def _deformation_gradients(scale, shape=(5, 4), seed=0):
    rng = np.random.default_rng(seed)
    return np.eye(3) + scale * rng.standard_normal(shape + (3, 3))


def _mesh(order, n=3, curved=False):
    p, c = box_tets(n, upper=(0.02, 0.03, 0.01), jitter=0.2, seed=1)
    if order == 2:
        p, c = add_midedge_nodes(p, c)
        if curved:
            p = p + 2e-5 * np.random.default_rng(5).standard_normal(p.shape)
    return p, c


def test_every_registered_material_has_an_example():
    assert set(EXAMPLES) == set(material_names())
    assert DEFAULT_MATERIAL in material_names()


@pytest.mark.parametrize("material", _materials(), ids=lambda m: m.name)
def test_tangent_is_the_central_difference_of_the_stress(material):
    F = _deformation_gradients(0.2)
    A = material.tangent(F)
    assert A.shape == F.shape + (3, 3)
    h = 1e-6
    fd = np.empty_like(A)
    for k in range(3):  # the 9 components of F, not elements
        for L in range(3):
            dF = np.zeros((3, 3))
            dF[k, L] = h
            fd[..., k, L] = (material.stress(F + dF) - material.stress(F - dF)) / (2 * h)
    assert np.abs(A - fd).max() <= 1e-6 * np.abs(A).max()


@pytest.mark.parametrize("material", _materials(), ids=lambda m: m.name)
def test_tangent_has_the_major_symmetry(material):
    A = material.tangent(_deformation_gradients(0.2, seed=1))
    assert np.abs(A - np.einsum("...iJkL->...kLiJ", A)).max() <= 1e-12 * np.abs(A).max()


def test_linear_elastic_stress_is_d_eps_and_its_tangent_is_constant():
    mat = Material(5.0e7, 0.3)
    assert Material is LinearElastic and mat.name == "linear-elastic" and mat.is_linear
    assert mat.parameters == {"E": 5.0e7, "nu": 0.3}
    F = _deformation_gradients(1e-3, shape=(7,), seed=2)
    H = F - np.eye(3)
    voigt = np.column_stack([H[:, 0, 0], H[:, 1, 1], H[:, 2, 2], H[:, 1, 2] + H[:, 2, 1],
                             H[:, 0, 2] + H[:, 2, 0], H[:, 0, 1] + H[:, 1, 0]])
    s = element_stresses(voigt, mat)  # D eps, Voigt (xx, yy, zz, yz, xz, xy)
    P = mat.stress(F)
    sig = np.column_stack([P[:, 0, 0], P[:, 1, 1], P[:, 2, 2], P[:, 1, 2], P[:, 0, 2],
                           P[:, 0, 1]])
    assert np.abs(sig - s).max() <= 1e-12 * np.abs(s).max()
    assert np.array_equal(mat.tangent(F)[3], mat.elasticity_tensor())
    # a rigid rotation is not stress free in small strain (what issue 13's laws fix)
    c, sn = np.cos(0.5), np.sin(0.5)
    R = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.abs(mat.stress(R)).max() > 0.1 * mat.E


@pytest.mark.parametrize("order, curved", [(1, False), (2, False), (2, True)])
def test_internal_force_of_linear_elasticity_is_k_u(order, curved):
    p, c = _mesh(order, curved=curved)
    mat = Material(5.0e7, 0.3)
    u = 1e-4 * np.random.default_rng(3).standard_normal(3 * len(p))
    K = StiffnessAssembler(c, len(p)).assemble(p, mat)
    f = assemble_internal_force(p, c, u, mat)
    Ku = K @ u
    assert f.shape == (3 * len(p),)
    assert np.abs(f - Ku).max() <= 1e-12 * np.abs(Ku).max()


@pytest.mark.parametrize("order", [1, 2])
def test_tangent_of_linear_elasticity_is_k(order):
    p, c = _mesh(order, curved=order == 2)
    mat = Material(5.0e7, 0.3)
    u = 1e-4 * np.random.default_rng(4).standard_normal(3 * len(p))
    asm = StiffnessAssembler(c, len(p))
    K = asm.assemble(p, mat)
    # the linear path is the steppers' assembly itself: bitwise, whatever u
    Kt = asm.assemble_tangent(p, u, mat)
    assert np.array_equal(Kt.indptr, K.indptr) and np.array_equal(Kt.indices, K.indices)
    assert np.array_equal(Kt.data, K.data)
    # the general path (element tangents from dP/dF) gives K to round-off, same pattern
    Kg = asm.assemble_elements(element_tangents(p, c, u, mat))
    assert np.array_equal(Kg.indptr, K.indptr) and np.array_equal(Kg.indices, K.indices)
    assert np.abs(Kg.data - K.data).max() <= 1e-12 * np.abs(K.data).max()


@pytest.mark.parametrize("order", [1, 2])
def test_assembled_tangent_is_the_derivative_of_the_internal_force(order):
    """A finite-strain law (the test material): K_T(u) v against the central difference
    of f_int along v, at a 10 % strain state; the assembled K_T is symmetric."""
    p, c = _mesh(order)
    mat = SaintVenantKirchhoff(2.0e7, 1.0e7)
    rng = np.random.default_rng(6)
    u = 1e-3 * rng.standard_normal(3 * len(p))
    v = rng.standard_normal(3 * len(p))
    Kt = StiffnessAssembler(c, len(p)).assemble_tangent(p, u, mat)
    h = 1e-7
    fd = (assemble_internal_force(p, c, u + h * v, mat)
          - assemble_internal_force(p, c, u - h * v, mat)) / (2 * h)
    Kv = Kt @ v
    assert np.abs(Kv - fd).max() <= 1e-6 * np.abs(Kv).max()
    assert abs(Kt - Kt.T).max() <= 1e-12 * abs(Kt).max()


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("material", _materials(), ids=lambda m: m.name)
def test_patch_test_through_the_internal_force(order, material):
    """A linear displacement field gives a constant F, so the residual vanishes at every
    interior node (straight-sided elements) and the boundary forces balance."""
    p, c = _mesh(order, n=4)
    G = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.05, 0.7]]) * 1e-2
    u = (p @ G.T + np.array([1e-3, -2e-3, 5e-4])).ravel()
    f = assemble_internal_force(p, c, u, material).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    interior = np.all((p > lo + 1e-12) & (p < hi - 1e-12), axis=1)
    assert interior.sum() > 0
    scale = np.abs(f).max()
    assert scale > 0
    assert np.abs(f[interior]).max() <= 1e-12 * scale
    assert np.abs(f.sum(axis=0)).max() <= 1e-12 * scale


def test_linear_stiffness_refuses_a_nonlinear_material():
    p, c = _mesh(1)
    with pytest.raises(InputError, match="material model 'test-svk' has no constant"):
        StiffnessAssembler(c, len(p)).assemble(p, SaintVenantKirchhoff(2.0e7, 1.0e7))


def test_internal_force_names_the_inverted_element():
    p, c = _mesh(1)
    bad = p.copy()
    e = 5
    bad[c[e, 0]] = 2 * p[c[e, 1:4]].mean(axis=0) - p[c[e, 0]]  # reflect a corner
    with pytest.raises(RunFailure, match=r"element \d+ has a non-positive Jacobian"):
        assemble_internal_force(bad, c, np.zeros(3 * len(p)), Material(5e7, 0.3))


def test_make_material_builds_the_registered_model():
    m = make_material({"model": "linear-elastic", "E": 5e7, "nu": 0.49}, "source.material")
    assert m == Material(5e7, 0.49)
    assert make_material({"E": 5e7, "nu": 0.49}) == m  # model defaults to linear-elastic
    assert get_material("linear-elastic") is LinearElastic


@pytest.mark.parametrize(
    ("spec", "key", "words"),
    [
        ({"model": "neo-hooke", "E": 5e7, "nu": 0.3}, "source.material.model",
         "registered models: linear-elastic"),
        ({"model": 3, "E": 5e7, "nu": 0.3}, "source.material.model", "unknown material model"),
        ({"E": 5e7}, "source.material.nu", "missing parameter 'nu'"),
        ({"E": 5e7, "nu": 0.3, "G": 1e7}, "source.material.G", "its parameters: E, nu"),
        ({"E": "5e7", "nu": 0.3}, "source.material.E", "expected a finite number"),
        ({"E": True, "nu": 0.3}, "source.material.E", "expected a finite number"),
        ({"E": float("nan"), "nu": 0.3}, "source.material.E", "expected a finite number"),
        ({"E": -5e7, "nu": 0.3}, "source.material", "material E must be"),
        ({"E": 5e7, "nu": 0.5}, "source.material", "material nu must satisfy"),
    ],
)
def test_make_material_errors_are_one_line_naming_the_key(spec, key, words):
    with pytest.raises(InputError) as exc:
        make_material(spec, "source.material")
    msg = str(exc.value)
    assert "\n" not in msg and f"({key})" in msg and words in msg


_SCENARIO = """
[run]
formulation = "paper"
dt = 1.0
steps = 2
[target]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.01 }
[source]
mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.01 }
material = MATERIAL
[[source.boundary]]
select = { surface = true }
velocity = { x = -0.001 }
"""


def _scenario(material: str):
    return parse_scenario(tomllib.loads(_SCENARIO.replace("MATERIAL", material)), "case.toml")


def test_scenario_material_model_is_optional_and_defaults_to_linear():
    a = _scenario('{ E = 5.0e7, nu = 0.49 }').source
    b = _scenario('{ model = "linear-elastic", E = 5.0e7, nu = 0.49 }').source
    assert a == b and a.material_model == "linear-elastic"
    assert get_material(a.material_model)(a.E, a.nu) == Material(5.0e7, 0.49)


@pytest.mark.parametrize(
    ("material", "key", "words"),
    [
        ('{ model = "mooney-rivlin", E = 5.0e7, nu = 0.49 }', "source.material.model",
         "expected one of linear-elastic, neo-hookean"),
        ('{ model = "linear", E = 5.0e7, nu = 0.49 }', "source.material.model",
         "did you mean 'linear-elastic'"),
        ('{ model = 1, E = 5.0e7, nu = 0.49 }', "source.material.model", "expected a string"),
        ('{ model = "linear-elastic", E = 5.0e7, nu = 0.49, mu = 1.0 }', "source.material.mu",
         "unknown key 'mu'"),
        ('{ model = "linear-elastic", E = 5.0e7 }', "source.material.nu",
         "missing required key 'nu'"),
    ],
)
def test_scenario_material_model_errors_name_the_key(material, key, words):
    with pytest.raises(InputError) as exc:
        _scenario(material)
    msg = str(exc.value)
    assert "\n" not in msg and f"case.toml, {key})" in msg and words in msg
