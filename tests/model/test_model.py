"""The model layer: bodies, the problem and the DOF map of several bodies."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.fem.assembly import assemble_stiffness
from tetcontact.fem.material import Material
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import (
    DEFORMABLE,
    RIGID,
    Body,
    BodyLoad,
    ContactPair,
    DofMap,
    Driven,
    Problem,
    RigidMotion,
    SurfaceLoad,
)


def _cube(offset: float, n: int = 2) -> TetMesh:
    """A unit cube of n^3 hexes, each cut into 6 positively oriented tets."""
    g = np.arange(n + 1, dtype=float)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    points = np.c_[x.ravel(), y.ravel(), z.ravel()] / n + offset

    def node(i, j, k):
        return (i * (n + 1) + j) * (n + 1) + k

    i, j, k = (a.ravel() for a in np.meshgrid(*(np.arange(n),) * 3, indexing="ij"))
    c = np.stack([node(i + a, j + b, k + d) for a, b, d in
                  [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                   (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]], axis=1)
    tets = [(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)]
    cells = np.concatenate([c[:, t] for t in tets])
    p = points[cells]
    vol = np.einsum("ij,ij->i", p[:, 1] - p[:, 0],
                    np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))
    cells[vol < 0] = cells[vol < 0][:, [0, 2, 1, 3]]
    return TetMesh(points, cells.astype(np.int64))


def _problem() -> tuple[Problem, TetMesh, TetMesh, TetMesh]:
    a, b, wall = _cube(0.0, 2), _cube(3.0, 1), _cube(-2.0, 1)
    driven = Driven(np.array([0, 1, 2], dtype=np.int64), np.zeros(3))
    bodies = [
        Body("a", DEFORMABLE, a, a.element, material=Material(1e7, 0.3), driven=driven),
        Body("wall", RIGID, wall, wall.element),
        Body("b", DEFORMABLE, b, b.element, material=Material(2e9, 0.25)),
    ]
    pairs = [ContactPair("a", "wall", "paper"), ContactPair("b", "wall", "paper")]
    return Problem.from_bodies(bodies, pairs), a, b, wall


def test_offsets_and_ranges_follow_the_body_order():
    problem, a, b, _ = _problem()
    m = problem.dofmap
    assert m.names == ("a", "wall", "b")
    assert m.offsets.tolist() == [0, 3 * a.n_points, 3 * a.n_points, 3 * (a.n_points + b.n_points)]
    assert problem.body("a").dofs == range(0, 3 * a.n_points)
    assert problem.body("wall").dofs == range(3 * a.n_points, 3 * a.n_points)  # no unknowns
    assert problem.body("b").dofs == range(3 * a.n_points, m.n_dofs)
    assert [x.name for x in problem.of_kind(RIGID)] == ["wall"]
    assert problem.body("wall").is_fixed and problem.body("wall").n_dofs == 0


def test_global_and_local_dofs_round_trip():
    problem, a, b, _ = _problem()
    m = problem.dofmap
    local = np.array([0, 5, 3 * b.n_points - 1])
    glob = m.to_global("b", local)
    assert glob.tolist() == (local + 3 * a.n_points).tolist()
    body, back = m.to_local(glob)
    assert body.tolist() == [2, 2, 2] and back.tolist() == local.tolist()
    every = np.arange(m.n_dofs)
    body, back = m.to_local(every)
    assert np.array_equal(m.offsets[body] + back, every)
    assert np.bincount(body, minlength=3).tolist() == np.diff(m.offsets).tolist()
    with pytest.raises(IndexError):
        m.to_global("b", [3 * b.n_points])
    with pytest.raises(IndexError):
        m.to_local([m.n_dofs])
    with pytest.raises(KeyError, match="no body 'c'"):
        m.range_of("c")


def test_block_diagonal_system_holds_each_body_stiffness():
    problem, a, b, _ = _problem()
    m = problem.dofmap
    ka = assemble_stiffness(a.points, a.cells, problem.body("a").material)
    kb = assemble_stiffness(b.points, b.cells, problem.body("b").material)
    k = m.assemble_block_diagonal([ka, None, kb])
    assert k.shape == (m.n_dofs, m.n_dofs)
    ra, rb = problem.body("a").dofs, problem.body("b").dofs
    assert (k[ra.start:ra.stop, ra.start:ra.stop] != ka).nnz == 0
    assert (k[rb.start:rb.stop, rb.start:rb.stop] != kb).nnz == 0
    assert k[ra.start:ra.stop, rb.start:rb.stop].nnz == 0  # no coupling without contact
    # a global vector split per body: K u acts body by body
    u = np.random.default_rng(0).standard_normal(m.n_dofs)
    parts = m.split(k @ u)
    assert np.array_equal(parts["a"], ka @ m.split(u)["a"])
    assert np.array_equal(parts["b"], kb @ m.split(u)["b"])
    assert parts["wall"].size == 0
    with pytest.raises(ValueError, match="block of body 'b'"):
        m.assemble_block_diagonal([ka, None, ka])


def test_bodies_and_pairs_are_checked():
    a = _cube(0.0, 1)
    with pytest.raises(ValueError, match="needs a material"):
        Body("a", DEFORMABLE, a, a.element)
    with pytest.raises(ValueError, match="takes a motion only"):
        Body("w", RIGID, a, a.element, material=Material(1e7, 0.3))
    with pytest.raises(ValueError, match="kind must be"):
        Body("w", "elastic", a, a.element)
    short = BodyLoad((SurfaceLoad("load[0]", "pressure", np.zeros((0, 3), np.int64), (1.0,),
                                  np.zeros((1, 2))),))
    with pytest.raises(ValueError, match="its load is for 2 DOFs"):
        Body("a", DEFORMABLE, a, a.element, material=Material(1e7, 0.3), load=short)
    body = Body("a", DEFORMABLE, a, a.element, material=Material(1e7, 0.3))
    with pytest.raises(ValueError, match="names no body 'x'"):
        Problem.from_bodies([body], [ContactPair("a", "x", "paper")])
    with pytest.raises(ValueError, match="with itself"):
        Problem.from_bodies([body], [ContactPair("a", "a", "paper")])
    with pytest.raises(ValueError, match="unique body names"):
        Problem.from_bodies([body, body], [])
    moving = Body("w", RIGID, a, a.element, motion=RigidMotion.translating((0.0, 1e-3, 0.0)))
    assert moving.translation(2.0).tolist() == [0.0, 2e-3, 0.0]
    assert not moving.is_fixed


def test_dofmap_of_no_body_is_empty():
    m = DofMap.from_sizes([], [])
    assert m.n_dofs == 0 and m.assemble_block_diagonal([]).shape == (0, 0)
    assert sp.issparse(m.assemble_block_diagonal([]))
