"""SolverHints reach the backend; the one rigid-body rank check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tetcontact.errors import InputError
from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.solve.base import SuperLUSolver, rigid_body_modes
from tetcontact.solve.dirichlet import DirichletSolver, padded_dofs, restrict_coarsening
from tetcontact.solve.hierarchy import p1_dof_interpolation
from tetcontact.solve.hints import Coarsening, SolverHints, frames_matrix
from tetcontact.solve.rigid import RigidMotionFree, rigid_mode_rank

MAT = Material(5e7, 0.45)


def _rotated_problem(order=1, n=6):
    """A box held at z = 0, its top nodes constrained in the normal DOF of random nodal
    frames (the frictionless stepper's kind of system): ``(points, cells, R, Kr, fixed,
    vals)`` with Kr = R^T K R and the constraints in the rotated DOFs."""
    points, cells = box_tets(n, upper=(0.1, 0.1, 0.1), jitter=0.15, seed=3)
    if order == 2:
        points, cells = add_midedge_nodes(points, cells)
    K = StiffnessAssembler(cells, len(points)).assemble(points, MAT)
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    blocks = np.tile(np.eye(3), (len(points), 1, 1))
    blocks[top] = Rotation.random(top.size, random_state=7).as_matrix()
    R = frames_matrix(blocks)
    fixed = np.sort(np.r_[(3 * bottom[:, None] + np.arange(3)).ravel(), 3 * top])
    vals = np.where(fixed % 3 == 0, -1e-4, 0.0) * np.isin(fixed // 3, top)
    return points, cells, R, (R.T @ K @ R).tocsr(), fixed, vals


def test_hierarchy_is_built_on_the_rotated_modes():
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    s = DirichletSolver(points, "amg")
    res = s.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=R))
    free = np.ones(Kr.shape[0], dtype=bool)
    free[fixed] = False
    kept, free_k = padded_dofs(free)
    expected = np.asarray(R.T @ rigid_body_modes(points))[kept] * free_k[:, None]
    assert np.array_equal(s.backend.ml.levels[0].B, expected)
    assert np.array_equal(s.backend.built_near_null_space, expected)
    # the same rotated system by a direct backend, which takes no hint
    ref = DirichletSolver(points, "superlu").solve(Kr, fixed, vals,
                                                   hints=SolverHints(nodal_frames=R))
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-8 * np.abs(ref.u).max())
    np.testing.assert_allclose(res.reactions, ref.reactions, rtol=0,
                               atol=1e-7 * np.abs(ref.reactions).max())


def test_frames_as_blocks_or_matrix_build_the_same_hierarchy():
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    blocks = R.tobsr(blocksize=(3, 3)).data  # block-diagonal: one block per node row
    a = DirichletSolver(points, "amg")
    b = DirichletSolver(points, "amg")
    ua = a.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=R)).u
    ub = b.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=blocks)).u
    assert np.array_equal(a.backend.ml.levels[0].B, b.backend.ml.levels[0].B)
    assert np.array_equal(ua, ub)


def test_given_near_null_space_is_used_and_evaluated_only_to_build():
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    modes = np.asarray(R.T @ rigid_body_modes(points))
    calls = []

    def modes_in_xyz():
        calls.append(1)
        return rigid_body_modes(points)

    s = DirichletSolver(None, "amg")  # no points: the modes come from the hint only
    hints = SolverHints(near_null_space=modes_in_xyz, nodal_frames=R)
    s.solve(Kr, fixed, vals, hints=hints)
    s.solve(Kr, fixed, 2 * vals, hints=hints)  # same constraints: the hierarchy is kept
    assert len(calls) == 1 and s.backend.builds == 1
    free = np.ones(Kr.shape[0], dtype=bool)
    free[fixed] = False
    kept, free_k = padded_dofs(free)
    assert np.array_equal(s.backend.ml.levels[0].B, modes[kept] * free_k[:, None])


def test_rotated_coarsening_is_used_for_tet10():
    points, cells, R, Kr, fixed, vals = _rotated_problem(order=2, n=4)
    s = DirichletSolver(points, "amg", cells=cells)
    res = s.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=R))
    free = np.ones(Kr.shape[0], dtype=bool)
    free[fixed] = False
    Pd, cdofs = p1_dof_interpolation(cells, len(points))
    Rc = R[cdofs][:, cdofs]
    P, Bc = restrict_coarsening(R.T @ Pd @ Rc, cdofs, free,
                                np.asarray(Rc.T @ rigid_body_modes(points)[cdofs]))
    c = s.backend.coarsening
    assert c is not None and s.backend.ml.levels[0].P.shape == P.shape
    assert (abs(c.interpolation - P)).max() == 0.0
    assert np.array_equal(c.near_null_space, Bc)
    assert np.array_equal(s.backend.ml.levels[1].B, Bc)  # aggregation starts from them
    ref = DirichletSolver(points, "superlu").solve(Kr, fixed, vals,
                                                   hints=SolverHints(nodal_frames=R))
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-8 * np.abs(ref.u).max())
    # a caller's coarsening replaces the default: here, none of the corners' kind
    plain = DirichletSolver(points, "amg", cells=cells)
    empty = Coarsening(Pd[:, :0], np.zeros((0, 6)), cdofs[:0])
    plain.solve(Kr, fixed, vals, hints=SolverHints(coarsening=empty, nodal_frames=R))
    assert plain.backend.coarsening is None


def test_partly_constrained_corners_keep_the_coarse_level_invertible():
    # the top corner nodes are constrained in their rotated normal DOF: their coarse
    # DOF is decoupled with its diagonal, not a zero row, so the compiled smoother takes
    # every level and pyamg's smoothers are never set up
    from tetcontact.solve.smoothers import HAVE_NUMBA, block_diagonal_inverse

    points, cells, R, Kr, fixed, vals = _rotated_problem(order=2, n=4)
    s = DirichletSolver(points, "amg", cells=cells, max_coarse=10)
    res = s.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=R))
    ml = s.backend.ml
    P = ml.levels[0].P.tocsr()
    free = np.ones(Kr.shape[0], dtype=bool)
    free[fixed] = False
    kept, free_k = padded_dofs(free)
    _, cdofs = p1_dof_interpolation(cells, len(points))
    fixed_c = np.flatnonzero(~free[cdofs[kept[cdofs]]])  # constrained corner columns
    assert fixed_c.size
    col = P[:, fixed_c].tocsc()
    col.eliminate_zeros()  # (the BSR blocks' fill)
    fine_row = (np.cumsum(kept) - 1)[cdofs[kept[cdofs]][fixed_c]]  # the DOF's own row
    assert np.array_equal(col.indptr, np.arange(fixed_c.size + 1))  # one entry each,
    assert np.array_equal(col.indices, fine_row) and np.all(col.data == 1.0)  # a 1 there
    A1 = ml.levels[1].A
    assert block_diagonal_inverse(A1) is not None
    rows = A1.tocsr()[fixed_c]
    rows.eliminate_zeros()
    # each such row of P^T A P holds the fine diagonal of its DOF alone
    assert np.array_equal(rows.indices, fixed_c) and np.array_equal(rows.indptr,
                                                                    np.arange(fixed_c.size + 1))
    assert np.array_equal(rows.data, ml.levels[0].A.diagonal()[fine_row])
    if HAVE_NUMBA:
        assert not ml.smoothers_installed
        assert not hasattr(ml.levels[0], "presmoother")
    ref = DirichletSolver(points, "superlu").solve(Kr, fixed, vals,
                                                   hints=SolverHints(nodal_frames=R))
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-8 * np.abs(ref.u).max())


def test_rtol_hint_sets_the_iterative_tolerance():
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    # max_coarse=10: a hierarchy of several levels, else the coarse LU solves in one
    tight = DirichletSolver(points, "amg", max_coarse=10).solve(Kr, fixed, vals)
    s = DirichletSolver(points, "amg", max_coarse=10)
    loose = s.solve(Kr, fixed, vals, hints=SolverHints(rtol=1e-4))
    assert s.backend.residual <= 1e-4
    assert loose.iterations < tight.iterations


def test_backend_without_hint_support_ignores_them():
    """SuperLU takes no hint: a near-null space of the wrong kind and a loose rtol (which
    AMG would use) change nothing, bit for bit; the frames only change the rank check."""
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    plain = DirichletSolver(points, "superlu").solve(Kr, fixed, vals)
    hints = SolverHints(near_null_space=np.ones((Kr.shape[0], 1)), nodal_frames=R,
                        rtol=1e-2)
    s = DirichletSolver(points, "superlu", hints=hints)  # constructor hints: every solve
    hinted = s.solve(Kr, fixed, vals)
    assert isinstance(s.backend, SuperLUSolver)
    assert np.array_equal(hinted.u, plain.u)
    assert np.array_equal(hinted.reactions, plain.reactions)


def test_rank_check_counts_the_restrained_modes():
    points, _ = box_tets(3, upper=(0.1, 0.1, 0.1))
    face = np.flatnonzero(points[:, 2] < 1e-9)
    all3 = lambda nodes: (3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()  # noqa: E731
    assert rigid_mode_rank(points, all3(face)) == 6  # enough: a whole face held
    line = face[np.abs(points[face, 1]) < 1e-9]  # nodes on the x axis: collinear
    assert len(line) >= 3
    assert rigid_mode_rank(points, all3(line)) == 5  # the rotation about the line is free
    assert rigid_mode_rank(points, all3(face[:1])) == 3  # too few: one node
    assert rigid_mode_rank(points, np.zeros(0, dtype=np.int64)) == 0
    # the same constraints on a body of 1 um, or far from the origin: the same ranks
    for x in (points * 1e-5, points + 1e3):
        assert rigid_mode_rank(x, all3(face)) == 6
        assert rigid_mode_rank(x, all3(line)) == 5


def test_rank_check_in_nodal_frames():
    points, _ = box_tets(3, upper=(0.1, 0.1, 0.1))
    face = np.flatnonzero(points[:, 2] < 1e-9)
    blocks = np.tile(np.eye(3), (len(points), 1, 1))
    blocks[face] = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # n = z
    # the first DOF of the face nodes: x in the global frame (x, and the rotation about
    # z), the normal z in the nodal frames (z and the rotations about x and y)
    assert rigid_mode_rank(points, 3 * face) == 2
    assert rigid_mode_rank(points, 3 * face, frames=blocks) == 3
    assert rigid_mode_rank(points, 3 * face, frames=frames_matrix(blocks)) == 3


def test_solver_refuses_free_rigid_motion_in_nodal_frames():
    """Only the normal DOFs of the top face, all normals along z: the x, y translations
    and the rotation about z stay free; the solver says so before it solves."""
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    blocks = np.tile(np.eye(3), (len(points), 1, 1))
    blocks[top] = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    with pytest.raises(RigidMotionFree) as err:
        DirichletSolver(points, "amg").solve(Kr, 3 * top, np.zeros(top.size),
                                             hints=SolverHints(nodal_frames=blocks))
    assert isinstance(err.value, InputError)
    assert err.value.rank == 3
    assert str(err.value) == (f"the system is singular: rigid-body motion possible ({top.size} "
                              "constrained DOFs remove only 3 of the 6 rigid-body modes)")


class _Recorder(SuperLUSolver):
    """A direct backend that keeps the hints it was given."""

    name = "recorder"

    def factor(self, A, hints=None):
        self.hints = hints
        super().factor(A, hints)


@pytest.mark.parametrize("rotated", [False, True])
def test_near_null_rows_are_the_rows_of_the_whole(rotated):
    points, cells, R, Kr, fixed, vals = _rotated_problem()
    if not rotated:
        Kr, R = StiffnessAssembler(cells, len(points)).assemble(points, MAT), None
    s = DirichletSolver(points, "recorder")
    s.backend = _Recorder()
    s.solve(Kr, fixed, vals, hints=SolverHints(nodal_frames=R))
    hints = s.backend.hints
    whole = hints.near_null_space()
    rows = np.random.default_rng(2).permutation(whole.shape[0])[: whole.shape[0] // 3]
    for r in (rows, np.arange(whole.shape[0])):
        assert hints.near_null_rows(r).tobytes() == whole[r].tobytes()


def test_rigid_body_modes_of_some_nodes_are_those_rows():
    points = np.random.default_rng(4).normal(size=(300, 3)) * 0.02 + [0.1, -0.3, 2.0]
    nodes = np.array([7, 3, 299, 0, 150])
    dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
    assert (rigid_body_modes(points, nodes).tobytes()
            == rigid_body_modes(points)[dofs].tobytes())
