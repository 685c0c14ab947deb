"""Dirichlet solves: backends agree, singular systems are reported, state reuse is correct."""

import numpy as np
import pytest

from tetcontact.errors import InputError, MissingDependencyError
from tetcontact.fem import Material, StiffnessAssembler, compute_reactions
from tetcontact.mesh.structured import box_tets
from tetcontact.solve import (
    DirichletSolver,
    available_backends,
    make_solver,
    solve_dirichlet,
)
from tetcontact.solve.rotation import PatternKey

MAT = Material(5e7, 0.49)


def _problem(n=6):
    p, c = box_tets(n, jitter=0.2, seed=4)
    K = StiffnessAssembler(c, len(p)).assemble(p, MAT)
    left = np.flatnonzero(p[:, 0] < 1e-12)
    right = np.flatnonzero(p[:, 0] > 1 - 1e-12)
    fixed = np.concatenate([3 * left[:, None] + np.arange(3), 3 * right[:, None] + np.arange(3)])
    fixed = fixed.ravel()
    vals = np.zeros(fixed.size)
    vals[3 * len(left) :: 3] = 1e-3  # stretch in x
    vals[3 * len(left) + 1 :: 3] = 2e-4
    return p, c, K, fixed, vals


@pytest.mark.parametrize("name", available_backends())
def test_installed_backends_agree(name):
    p, _, K, fixed, vals = _problem()
    ref = solve_dirichlet(K, fixed, vals, points=p, solver="superlu")
    res = solve_dirichlet(K, fixed, vals, points=p, solver=name)
    assert res.backend == name
    assert np.abs(res.u - ref.u).max() <= 1e-7 * np.abs(ref.u).max()
    np.testing.assert_allclose(res.reactions, compute_reactions(K, res.u, fixed), atol=1e-9)
    # Free DOFs are in equilibrium: (K u)_free = 0.
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    assert np.abs((K @ res.u)[free]).max() <= 1e-7 * np.abs(res.reactions).max()


@pytest.mark.parametrize("name", ["cholmod", "pardiso"])
def test_optional_backend_missing_is_reported(name):
    if name in available_backends():
        pytest.skip(f"{name} is installed; its agreement is tested above")
    with pytest.raises(MissingDependencyError, match=name):
        make_solver(name)


@pytest.mark.parametrize("name", ["amg", "superlu"])
def test_singular_system_raises_clear_error(name):
    p, _, K, _, _ = _problem(3)
    node = 0
    fixed = 3 * node + np.arange(3)  # one node pinned: rotations still free
    with pytest.raises(InputError, match="rigid-body motion possible"):
        solve_dirichlet(K, fixed, np.zeros(3), points=p, solver=name)


def test_unknown_backend_is_input_error():
    with pytest.raises(InputError, match="unknown solver"):
        make_solver("magic")


def test_reused_hierarchy_solves_the_new_matrix():
    p, c, K, fixed, vals = _problem()
    asm = StiffnessAssembler(c, len(p))
    ds = DirichletSolver(p, solver="amg", reuse_hierarchy=True)
    r1 = ds.solve(K, fixed, vals)
    moved = p + 0.2 * r1.u.reshape(-1, 3) * 50
    K2 = asm.assemble(moved, MAT)
    ds.set_points(moved)
    r2 = ds.solve(K2, fixed, vals)
    assert ds.backend.builds == 1  # same constrained set: the old hierarchy was reused
    ref = solve_dirichlet(K2, fixed, vals, points=moved, solver="superlu")
    assert np.abs(r2.u - ref.u).max() <= 1e-7 * np.abs(ref.u).max()
    assert r2.iterations > 0


def test_changed_constraints_or_reset_rebuild_the_hierarchy():
    p, _, K, fixed, vals = _problem()
    ds = DirichletSolver(p, solver="amg", reuse_hierarchy=True)
    ds.solve(K, fixed, vals)
    # One more node fixed: the free block has another size, a new hierarchy is built.
    extra = np.setdiff1d(np.arange(K.shape[0]), fixed)[:3]
    fixed2, vals2 = np.concatenate([fixed, extra]), np.concatenate([vals, np.zeros(3)])
    r2 = ds.solve(K, fixed2, vals2)
    assert ds.backend.builds == 2
    ref = solve_dirichlet(K, fixed2, vals2, points=p, solver="superlu")
    assert np.abs(r2.u - ref.u).max() <= 1e-7 * np.abs(ref.u).max()
    ds.reset()
    ds.solve(K, fixed2, vals2)
    assert ds.backend.builds == 3


def test_step_results_do_not_depend_on_earlier_solves_after_reset():
    # What bitwise-identical resumes rely on: after reset() a solve is a function of
    # its own inputs only, whatever was solved before.
    p, c, K, fixed, vals = _problem()
    fresh = DirichletSolver(p, solver="amg").solve(K, fixed, 2 * vals)
    ds = DirichletSolver(p, solver="amg")
    ds.solve(K, fixed, vals)
    ds.reset()
    again = ds.solve(K, fixed, 2 * vals)
    assert np.array_equal(fresh.u, again.u)


def test_partially_constrained_nodes_use_csr_and_agree():
    p, _, K, fixed, vals = _problem()
    node = int(np.setdiff1d(np.arange(len(p)), fixed // 3)[0])
    fixed2 = np.concatenate([fixed, [3 * node + 2]])  # one component of one more node
    vals2 = np.concatenate([vals, [1e-4]])
    ref = solve_dirichlet(K, fixed2, vals2, points=p, solver="superlu")
    res = solve_dirichlet(K, fixed2, vals2, points=p, solver="amg")
    assert np.abs(res.u - ref.u).max() <= 1e-7 * np.abs(ref.u).max()


def test_cholmod_reanalyses_a_new_pattern_of_the_same_size():
    # the symbolic analysis was reused whenever (n, nnz) matched: a different pattern with
    # the same size and entry count then refactorized on the old fill
    import scipy.sparse as sp

    from tetcontact.solve.base import CholmodSolver

    calls = []

    class _Factor:
        def __init__(self, A):
            calls.append("analyse")

        def cholesky_inplace(self, A):
            calls.append("refactor")

    class _Cholmod:
        CholmodError = RuntimeError

        @staticmethod
        def cholesky(A):
            return _Factor(A)

    solver = CholmodSolver.__new__(CholmodSolver)
    solver._cholmod, solver.factorization, solver._pattern = _Cholmod, None, None
    a = sp.csc_matrix(np.array([[4.0, 1, 0], [1, 4, 0], [0, 0, 4]]))
    b = sp.csc_matrix(np.array([[4.0, 0, 1], [0, 4, 0], [1, 0, 4]]))  # same n and nnz
    assert a.nnz == b.nnz
    solver.factor(a)
    solver.factor(2.0 * a)
    solver.factor(b)
    assert calls == ["analyse", "refactor", "analyse"]


def test_solves_that_reuse_the_reduction_pattern_give_the_bits_of_fresh_solves():
    """DirichletSolver keeps the reduction's index work while K's pattern and the free set
    hold (friction's outer iterations): a second solve with new values in the same
    pattern, and a partly constrained node, equals a fresh solver's bit for bit; a
    changed free set makes a new pattern."""
    from tetcontact.fem import Material, StiffnessAssembler
    from tetcontact.mesh.structured import box_tets
    from tetcontact.solve.dirichlet import DirichletSolver

    points, cells = box_tets(4, upper=(0.1, 0.1, 0.1), jitter=0.2)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.3)).tocsr()
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    fixed = np.concatenate([(3 * bottom[:, None] + np.arange(3)).ravel(), 3 * top + 2])
    vals = np.concatenate([np.zeros(3 * bottom.size), np.full(top.size, -1e-4)])
    K2 = K.copy()
    K2.data = K2.data * 1.5  # the same pattern, other values
    reused = DirichletSolver(points, solver="superlu")
    reused.solve(K, fixed, vals)
    first_pattern = reused._pattern[2]
    a = reused.solve(K2, fixed, 2 * vals)
    assert reused._pattern[2] is first_pattern
    b = DirichletSolver(points, solver="superlu").solve(K2, fixed, 2 * vals)
    assert a.u.tobytes() == b.u.tobytes() and a.reactions.tobytes() == b.reactions.tobytes()
    reused.solve(K2, fixed[:-1], 2 * vals[:-1])
    assert reused._pattern[2] is not first_pattern


def test_a_pattern_changed_in_place_is_not_taken_for_the_kept_one():
    """DirichletSolver recognises K's pattern by its contents, not by the identity of its
    index arrays: the same K object whose ``indptr`` and ``indices`` are overwritten in
    place with another pattern (the nodes renumbered: the same size and number of
    entries) is solved as a fresh solver solves it, bit for bit. A serial run compares
    copies of the index arrays; a distributed one their digest (``PatternKey``),
    which the change alters too."""
    import scipy.sparse as sp

    points, cells = box_tets(4, upper=(0.1, 0.1, 0.1), jitter=0.2)
    K = StiffnessAssembler(cells, len(points)).assemble(points, MAT).copy()
    # (a copy: an assembler's matrices share its read-only pattern arrays)
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    fixed = np.concatenate([(3 * bottom[:, None] + np.arange(3)).ravel(), 3 * top + 2])
    vals = np.concatenate([np.zeros(3 * bottom.size), np.full(top.size, -1e-4)])
    node = np.random.default_rng(3).permutation(len(points))  # new number of each node
    old = np.argsort((3 * node[:, None] + np.arange(3)).ravel())  # old DOF of each new
    Kp = sp.csr_matrix(K[old][:, old])  # (indexing keeps K's stored zeros)
    Kp.sort_indices()
    assert Kp.nnz == K.nnz and not np.array_equal(Kp.indices, K.indices)
    ds = DirichletSolver(points, solver="superlu")
    ds.solve(K, fixed, vals)
    before = PatternKey(K, digest=True)
    K.indptr[:] = Kp.indptr  # the same arrays, another pattern
    K.indices[:] = Kp.indices
    K.data[:] = Kp.data
    assert not before.matches(K)
    a = ds.solve(K, fixed, vals)
    b = DirichletSolver(points, solver="superlu").solve(Kp, fixed, vals)
    assert a.u.tobytes() == b.u.tobytes() and a.reactions.tobytes() == b.reactions.tobytes()
