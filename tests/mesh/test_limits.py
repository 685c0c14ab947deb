"""Shape checks and the element-count estimate before Gmsh (tetcontact.mesh.limits)."""

from __future__ import annotations

import time

import pytest

from tetcontact.errors import InputError
from tetcontact.mesh.generate import (
    Refinement,
    generate_box,
    generate_cylinder,
    generate_hemisphere,
    generate_sphere,
)
from tetcontact.mesh.limits import DEFAULT_MAX_ELEMENTS, MeshParamError, check_shape

GENERATORS = {"sphere": generate_sphere, "box": generate_box, "cylinder": generate_cylinder,
              "hemisphere": generate_hemisphere}


@pytest.mark.parametrize("shape, params, size, refine", [
    ("sphere", {"center": (0, 0, 0), "radius": 0.05}, 0.01, None),
    ("box", {"lower": (0, 0, 0), "upper": (1, 1, 1)}, 0.1, None),
    ("cylinder", {"base": (0, 0, 0), "axis": (0, 0, 0.1), "radius": 0.03}, 0.008, None),
    ("hemisphere", {"center": (0, 0, 0.05), "radius": 0.05, "axis": (0, 0, -1)}, 0.015,
     ((0, 0, 0), 0.014, 0.002)),
    ("sphere", {"center": (0, 0, 0), "radius": 1.0}, 0.4, ((0, 0, -1), 0.3, 0.15)),
])
def test_estimate_matches_gmsh_counts(shape, params, size, refine):
    # measured over 560 to 772 000 tets: real / estimate = 0.94 to 1.11 (limits.py)
    est = check_shape(shape, params, size, refine).elements
    mesh = GENERATORS[shape](size=size, refine=Refinement(*refine) if refine else None, **params)
    assert 0.85 <= mesh.n_cells / est <= 1.2, (mesh.n_cells, est)


def test_small_size_on_a_ball_is_refused_with_the_estimate_before_meshing():
    # size 2e-4 on a 0.05 m ball grew to gigabytes with no end
    t0 = time.perf_counter()
    with pytest.raises(MeshParamError, match=r"about 314 million tetrahedra") as info:
        generate_sphere(radius=0.05, size=2e-4)
    assert time.perf_counter() - t0 < 5.0 and info.value.param == "size"
    assert "above the limit of 20 million" in str(info.value)


def test_the_limit_follows_max_elements():
    est = check_shape("sphere", {"radius": 0.05}, 0.005).elements
    with pytest.raises(MeshParamError, match="above the limit of 1e"):
        check_shape("sphere", {"radius": 0.05}, 0.005, max_elements=1000)
    assert check_shape("sphere", {"radius": 0.05}, 2e-4, max_elements=None).elements > 3e8
    assert est < DEFAULT_MAX_ELEMENTS


def test_refinement_counts_in_the_estimate():
    plain = check_shape("sphere", {"radius": 0.05}, 0.01).elements
    refined = check_shape("sphere", {"radius": 0.05}, 0.01, ((0, 0, -0.05), 0.01, 1e-4))
    assert refined.elements > 50 * plain
    with pytest.raises(MeshParamError) as info:
        check_shape("sphere", {"radius": 0.05}, 0.01, ((0, 0, -0.05), 0.01, 2e-5))
    assert info.value.param == "refine.size"


@pytest.mark.parametrize("shape, params, size, param, words", [
    # each of these gave "internal error: Exception: ..." (exit 1) or a sliver mesh
    ("sphere", {"radius": 0.05}, 0.2, "size", "exceeds the sphere's diameter 0.1 m"),
    ("box", {"lower": (0, 0, 0), "upper": (1, 1, 1e-10)}, 0.1, "upper",
     "z extent 1e-10 m is outside the range"),
    ("cylinder", {"axis": (0, 0, 1e-5), "radius": 0.05}, 0.01, "size",
     "exceeds the cylinder's height"),
    ("sphere", {"radius": 1e308}, 1e307, "radius", "radius 1e+308 m is outside the range"),
    ("sphere", {"radius": 1e-9}, 1e-10, "radius", "radius 1e-09 m is outside the range"),
    ("sphere", {"radius": 0.05}, 1e-300, "size", "more than 1e15 tetrahedra"),
    ("sphere", {"center": (1e300, 0, 0), "radius": 1.0}, 0.1, "center", "beyond"),
    ("hemisphere", {"radius": 1.0, "axis": (0, 0, 0)}, 0.1, "axis", "non-zero"),
])
def test_parameters_gmsh_cannot_mesh_are_refused_naming_the_parameter(shape, params, size,
                                                                       param, words):
    with pytest.raises(MeshParamError) as info:
        GENERATORS[shape](size=size, **params)
    assert info.value.param == param and words in str(info.value)
    assert "\n" not in str(info.value)


def test_size_equal_to_the_thickness_still_meshes():
    # the patch test's rigid box is 10 mm thick with 10 mm elements: one layer, valid
    mesh = generate_box((-0.01, -0.01, -0.01), (0.04, 0.04, 0.0), size=0.01)
    assert mesh.n_cells > 0


def test_gmsh_exception_is_an_input_error_with_the_likely_cause(monkeypatch):
    import tetcontact.mesh.generate as gen

    def fails(**kwargs):
        raise Exception("OpenCASCADE exception")  # what the gmsh module raises

    monkeypatch.setattr(gen, "_mesh_sphere", fails)
    with pytest.raises(MeshParamError, match="Gmsh could not mesh the sphere: OpenCASCADE "
                                             "exception; likely cause: a dimension"):
        gen.generate_sphere(radius=0.05, size=0.01)


def test_gmsh_crash_is_an_input_error(monkeypatch):
    import os
    import signal

    import tetcontact.mesh.generate as gen

    def crashes(**kwargs):
        os.kill(os.getpid(), signal.SIGSEGV)  # as Gmsh did on a sphere at 1.5 x its diameter

    monkeypatch.setattr(gen, "_mesh_sphere", crashes)
    with pytest.raises(InputError, match=r"Gmsh crashed \(SIGSEGV\) meshing the sphere"):
        gen.generate_sphere(radius=0.05, size=0.01)


def _mesh_in_pool_worker(size):
    return generate_sphere(radius=1.0, size=size).n_cells


def test_generators_work_inside_a_pool_worker():
    # Pool workers are daemonic and may not fork children: meshing runs in-process there
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply(_mesh_in_pool_worker, (0.5,)) > 0
