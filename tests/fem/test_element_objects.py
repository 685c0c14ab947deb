"""The element objects: shape functions, quadrature, topology and the registry."""

from itertools import product
from math import factorial

import numpy as np
import pytest

from tetcontact.elements import (
    ELEMENTS,
    TET4,
    TET10,
    TRI3,
    TRI6,
    element_for_cells,
    element_for_faces,
    element_of_order,
)
from tetcontact.errors import InputError

ALL = list(ELEMENTS.values())
CELLS = [TET4, TET10]


def _random_reference_points(dim: int, k: int = 20) -> np.ndarray:
    x = np.random.default_rng(3).random((k, dim))
    return x / np.maximum(1.0, x.sum(axis=1))[:, None] * 0.999


@pytest.mark.parametrize("element", ALL, ids=lambda e: e.name)
def test_partition_of_unity_and_gradient_sums(element):
    xi = _random_reference_points(element.dim)
    N = element.shape(xi)
    dN = element.shape_gradients(xi)
    assert N.shape == (len(xi), element.n_nodes)
    assert dN.shape == (len(xi), element.n_nodes, element.dim)
    np.testing.assert_allclose(N.sum(axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(dN.sum(axis=1), 0.0, atol=1e-13)


@pytest.mark.parametrize("element", ALL, ids=lambda e: e.name)
def test_shapes_are_nodal_and_gradients_match_differences(element):
    np.testing.assert_allclose(element.shape(element.reference_nodes), np.eye(element.n_nodes),
                               atol=1e-14)
    xi = _random_reference_points(element.dim, 5)
    h = 1e-6
    for r in range(element.dim):
        step = np.zeros(element.dim)
        step[r] = h
        fd = (element.shape(xi + step) - element.shape(xi - step)) / (2 * h)
        np.testing.assert_allclose(element.shape_gradients(xi)[:, :, r], fd, atol=1e-8)


def _exact_monomial(powers: tuple[int, ...]) -> float:
    # integral of prod x_r^a_r over the reference simplex: prod a_r! / (sum a_r + dim)!
    return np.prod([factorial(a) for a in powers]) / factorial(sum(powers) + len(powers))


@pytest.mark.parametrize("element", ALL, ids=lambda e: e.name)
def test_quadrature_rules_are_exact_to_their_degree(element):
    for rule in element.rules:
        assert rule.points.shape == (len(rule.weights), element.dim)
        assert (rule.weights > 0).all()
        for powers in product(range(rule.degree + 1), repeat=element.dim):
            if sum(powers) > rule.degree:
                continue
            value = (rule.weights * np.prod(rule.points ** np.array(powers), axis=1)).sum()
            assert value == pytest.approx(_exact_monomial(powers), rel=1e-12, abs=1e-15), powers


@pytest.mark.parametrize("element", ALL, ids=lambda e: e.name)
def test_rule_picks_the_lowest_sufficient_degree(element):
    assert element.rule(1).degree == 1
    assert element.rule(2).degree >= 2
    with pytest.raises(ValueError):
        element.rule(99)


@pytest.mark.parametrize("element", CELLS, ids=lambda e: e.name)
def test_face_edges_are_cell_edges_with_the_same_mid_nodes(element):
    facet = element.facet
    assert element.faces.shape == (4, facet.n_nodes)
    cell_edges = {frozenset(e): k for k, e in enumerate(element.edges.tolist())}
    for face in element.faces:
        for k, (a, b) in enumerate(facet.edges):
            edge = frozenset((int(face[a]), int(face[b])))
            assert edge in cell_edges
            if element.order == 2:
                assert face[facet.edge_nodes[k]] == element.edge_nodes[cell_edges[edge]]
    # every edge lies on exactly two faces, every corner on three
    counts = dict.fromkeys(cell_edges.values(), 0)
    for face in element.faces:
        for a, b in facet.edges:
            counts[cell_edges[frozenset((int(face[a]), int(face[b])))]] += 1
    assert set(counts.values()) == {2}
    assert np.bincount(element.faces[:, :3].ravel()).tolist() == [3, 3, 3, 3]


@pytest.mark.parametrize("element", CELLS, ids=lambda e: e.name)
def test_faces_point_outward_on_the_reference_tet(element):
    x = element.reference_nodes
    centroid = x[:4].mean(axis=0)
    for face in element.faces:
        a, b, c = x[face[:3]]
        normal = np.cross(b - a, c - a)
        assert normal @ (a - centroid) > 0


@pytest.mark.parametrize("element", ALL, ids=lambda e: e.name)
def test_reflection_maps_mid_edge_nodes_with_their_corners(element):
    x = element.reference_nodes
    perm = element.reflection
    assert sorted(perm.tolist()) == list(range(element.n_nodes))
    assert perm[:element.n_corners].tolist()[:3] == [0, 2, 1]
    y = x[perm]
    for k, (a, b) in enumerate(element.edges):
        if element.order == 2:
            np.testing.assert_allclose(y[element.edge_nodes[k]], 0.5 * (y[a] + y[b]))


def test_facet_elements_and_file_types():
    assert TET4.facet is TRI3 and TET10.facet is TRI6
    assert [e.meshio_type for e in ALL] == ["tetra", "tetra10", "triangle", "triangle6"]
    assert [e.gmsh_type for e in ALL] == [4, 11, 2, 9]
    # VTK quadratic tetra: mid-edge nodes on 01, 12, 02, 03, 13, 23
    vtk_edges = TET10.edges[TET10.gmsh_to_vtk[4:] - 4]
    assert [sorted(e) for e in vtk_edges.tolist()] == [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3],
                                                      [2, 3]]
    np.testing.assert_array_equal(TET10.gmsh_to_vtk[TET10.vtk_to_gmsh], np.arange(10))


def test_registry_by_name_node_count_and_order():
    assert ELEMENTS["tet10"] is TET10 and ELEMENTS["tri3"] is TRI3
    assert element_for_cells(np.zeros((2, 4), int)) is TET4
    assert element_for_cells(np.zeros((0, 10), int)) is TET10
    assert element_for_faces(np.zeros((1, 6), int)) is TRI6
    assert element_of_order(2) is TET10


@pytest.mark.parametrize("shape", [(5, 7), (5, 6), (12,)])
def test_registry_refuses_an_unknown_node_count_in_one_line(shape):
    with pytest.raises(InputError) as info:
        element_for_cells(np.zeros(shape, int), "source mesh")
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("source mesh: ")
    assert "tet4 (4 nodes)" in text and "tet10 (10 nodes)" in text
    if len(shape) == 2:
        assert f"{shape[1]} nodes per element" in text


@pytest.mark.parametrize("element, nodes", [(TRI3, [0, 1, 2]), (TRI6, [3, 4, 5]),
                                            (TET4, [0, 1, 2, 3]), (TET10, list(range(4, 10)))],
                         ids=lambda x: getattr(x, "name", ""))
def test_pressure_nodes_are_those_with_a_positive_shape_integral(element, nodes):
    assert element.pressure_nodes.tolist() == nodes
    if element.order == 1:  # the corners of a linear element share the measure equally
        return
    r = element.rules[-1]
    integrals = element.shape(r.points).T @ r.weights
    assert np.all(integrals[element.n_corners:] > 0)
    assert np.all(integrals[:element.n_corners] < 1e-15)
