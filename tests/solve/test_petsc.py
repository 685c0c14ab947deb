"""The PETSc backend on one process: the same answers as the direct solver, GAMG with the
rigid-body modes (rotated by nodal frames), the options database, and the one-line refusal
when petsc4py is missing. The multi-rank checks are in tests/mpi (``make test-mpi``)."""

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tetcontact.errors import InputError, MissingDependencyError
from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.mesh.structured import box_tets
from tetcontact.solve import DirichletSolver, solve_dirichlet
from tetcontact.solve.hints import SolverHints, frames_matrix

petsc = pytest.importorskip("tetcontact.solve.petsc")
if not petsc.petsc_available():
    pytest.skip("petsc4py/mpi4py not installed (make mpi)", allow_module_level=True)

MAT = Material(5e7, 0.49)


def _problem(n=6):
    p, c = box_tets(n, jitter=0.2, seed=4)
    K = StiffnessAssembler(c, len(p)).assemble(p, MAT)
    left = np.flatnonzero(p[:, 0] < 1e-12)
    right = np.flatnonzero(p[:, 0] > 1 - 1e-12)
    fixed = np.concatenate([3 * left[:, None] + np.arange(3),
                            3 * right[:, None] + np.arange(3)]).ravel()
    vals = np.zeros(fixed.size)
    vals[3 * len(left)::3] = 1e-3
    vals[3 * len(left) + 1::3] = 2e-4
    # a partly constrained node: z of one free node prescribed
    inner = np.setdiff1d(np.arange(len(p)), np.r_[left, right])[0]
    fixed = np.r_[fixed, 3 * inner + 2]
    vals = np.r_[vals, -1e-4]
    return p, c, K, fixed, vals


def test_petsc_matches_direct_solve():
    p, _, K, fixed, vals = _problem()
    ref = solve_dirichlet(K, fixed, vals, points=p, solver="superlu")
    res = solve_dirichlet(K, fixed, vals, points=p, solver="petsc")
    assert res.backend == "petsc"
    assert 0 < res.iterations < 200
    assert np.abs(res.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()
    np.testing.assert_allclose(res.reactions, ref.reactions, rtol=1e-6,
                               atol=1e-8 * np.abs(ref.reactions).max())


def test_rigid_body_modes_cut_iterations():
    """GAMG with the near-null space needs fewer iterations than with none (the modes
    are used, not ignored)."""
    p, _, K, fixed, vals = _problem(8)
    with_modes = DirichletSolver(p, "petsc", reuse_hierarchy=False)
    with_modes.solve(K, fixed, vals)
    without = DirichletSolver(None, "petsc", reuse_hierarchy=False)
    without.solve(K, fixed, vals)
    assert with_modes.backend.iterations < without.backend.iterations


def test_nodal_frames_give_the_same_displacements():
    """DOFs in rotated nodal frames (as the frictionless stepper passes them): the solver
    rotates the modes; the answer, rotated back, is the unrotated one."""
    p, _, K, fixed, vals = _problem()
    ref = solve_dirichlet(K, fixed, vals, points=p, solver="superlu")
    blocks = Rotation.random(len(p), random_state=3).as_matrix()
    R = frames_matrix(blocks)
    Kr = (R.T @ K @ R).tocsr()
    # constrain whole nodes only (rotated values of fully prescribed nodes)
    nodes = np.unique(fixed[:-1] // 3)
    dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
    u_c = np.zeros(K.shape[0])
    u_c[fixed[:-1]] = vals[:-1]
    vr = (R.T @ u_c)[dofs]
    ref = solve_dirichlet(K, dofs, u_c[dofs], points=p, solver="superlu")
    s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
    res = s.solve(Kr, dofs, vr, hints=SolverHints(nodal_frames=blocks))
    assert np.abs(R @ res.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()


def test_options_database_reaches_the_ksp():
    p, _, K, fixed, vals = _problem(4)
    try:
        petsc.set_petsc_options({"ksp_type": "minres", "pc_type": "jacobi"})
        s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
        s.solve(K, fixed, vals)
        assert s.backend._ksp.getType() == "minres"
        assert s.backend._ksp.getPC().getType() == "jacobi"
    finally:
        petsc.set_petsc_options({})
    s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
    s.solve(K, fixed, vals)
    assert (s.backend._ksp.getType(), s.backend._ksp.getPC().getType()) == ("cg", "gamg")


def test_bad_option_name_is_one_line():
    with pytest.raises(InputError, match=r"run.petsc.-ksp_type: not a PETSc option name"):
        petsc.set_petsc_options({"-ksp_type": "cg"})


def test_missing_petsc4py_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "petsc4py", None)
    with pytest.raises(MissingDependencyError, match="make mpi") as e:
        petsc.petsc_module()
    assert "\n" not in str(e.value)


def test_factor_sum_adds_the_parts():
    """``factor_sum`` (the distributed path: the rows summed, then by CSR) on one rank:
    the system given as the entries of two element halves, duplicates and all, solves to
    the direct solution."""
    import scipy.sparse as sp

    from tetcontact.solve.dirichlet import _reduce, padded_dofs

    p, c, K, fixed, vals = _problem()
    K1 = StiffnessAssembler(c[::2], len(p)).assemble(p, MAT).tocoo()
    K2 = StiffnessAssembler(c[1::2], len(p)).assemble(p, MAT).tocoo()
    free = np.ones(K.shape[0], bool)
    free[fixed] = False
    uc = np.zeros(K.shape[0])
    uc[fixed] = vals
    A, b = _reduce(K, free, uc)
    parts = [_reduce(Ki.tocsr(), free, uc)[0].tocoo() for Ki in (K1, K2)]
    both = sp.coo_matrix((np.r_[parts[0].data, parts[1].data],
                          (np.r_[parts[0].row, parts[1].row],
                           np.r_[parts[0].col, parts[1].col])), shape=A.shape)
    assert both.nnz > sp.csr_matrix(A).nnz  # duplicates left for PETSc to sum
    kept, _ = padded_dofs(free)
    s = petsc.PetscSolver(rtol=1e-12)
    s.factor_sum(both, None, np.zeros(kept.sum() // 3, dtype=np.int64))
    assert s.A is None  # no whole matrix kept
    x = s.solve(b)
    ref = sp.linalg.spsolve(sp.csc_matrix(A), b)
    assert np.abs(x - ref).max() <= 1e-8 * np.abs(ref).max()
    assert s.residual <= 1e-11


def test_factor_sum_leaves_a_matrix_it_was_not_handed_as_it_was():
    """A BSR passed directly (not in a list) stays the caller's: its block order is what
    the caller's reduction pattern indexes, so ``factor_sum`` must not sort or sum it in
    place (it did, and the mortar path's next reduction read the wrong blocks)."""
    import scipy.sparse as sp

    from tetcontact.solve.dirichlet import _reduce, padded_dofs

    p, c, K, fixed, vals = _problem(4)
    free = np.ones(K.shape[0], bool)
    free[fixed] = False
    uc = np.zeros(K.shape[0])
    uc[fixed] = vals
    A, b = _reduce(K, free, uc)
    A = sp.bsr_matrix(A, blocksize=(3, 3))
    order = np.random.default_rng(1).permutation(A.indptr[1])  # the first block row
    A.indices[:order.size] = A.indices[order]
    A.data[:order.size] = A.data[order]
    A.has_sorted_indices = False
    before = (A.indices.copy(), A.data.copy())
    kept, _ = padded_dofs(free)
    s = petsc.PetscSolver(rtol=1e-12)
    s.factor_sum(A, None, np.zeros(kept.sum() // 3, dtype=np.int64))
    assert np.array_equal(A.indices, before[0]) and np.array_equal(A.data, before[1])
    x = s.solve(b)
    ref = sp.linalg.spsolve(sp.csc_matrix(A), b)
    assert np.abs(x - ref).max() <= 1e-8 * np.abs(ref).max()


def test_a_warm_start_worse_than_zero_is_dropped():
    """A start whose residual is far above ||b|| (the previous Newton correction offered
    for the next, much smaller one) solves from zero instead of stopping at iteration 0
    with KSP_DIVERGED_DTOL; a good start is kept (fewer iterations)."""
    p, _, K, fixed, vals = _problem()
    s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
    ref = s.solve(K, fixed, vals)
    b_small = 1e-9 * np.random.default_rng(0).standard_normal(K.shape[0])
    res = s.solve(K, fixed, np.zeros(fixed.size), x0=ref.u, forces=b_small)
    exact = DirichletSolver(p, "superlu").solve(K, fixed, np.zeros(fixed.size),
                                                forces=b_small)
    assert np.abs(res.u - exact.u).max() <= 1e-8 * np.abs(exact.u).max()
    cold = s.backend.iterations
    s.solve(K, fixed, vals, x0=ref.u)  # the answer itself: kept, no iteration needed
    assert s.backend.iterations < cold


def test_one_unknown_per_node_factor_and_factor_sum():
    # a scalar field (the temperature of a distributed thermal run): block size 1, no
    # near-null space; factor and factor_sum give the direct solution
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from tetcontact.fem.heat import conduction_matrix

    points, cells = box_tets(3)
    n = len(points)
    assert n % 3  # the default of 3 DOFs per node refuses it
    A = (conduction_matrix(points, cells, 2.0) + sp.identity(n) * 0.5).tocsr()
    b = np.linspace(1.0, 2.0, n)
    x_ref = spla.spsolve(A.tocsc(), b)
    s = petsc.PetscSolver(rtol=1e-13, dofs=1)
    s.factor(A)
    assert np.abs(s.solve(b) - x_ref).max() <= 1e-10 * np.abs(x_ref).max()
    s.factor_sum(A, None, np.zeros(n, dtype=np.int64))
    assert np.abs(s.solve(b) - x_ref).max() <= 1e-10 * np.abs(x_ref).max()
    s.reset()
    with pytest.raises(InputError, match="3 DOFs per node"):
        petsc.PetscSolver().factor(A)


def test_large_arrays_are_mapped_once_petsc_is_loaded():
    """A library PETSc loads (Debian's SuperLU_DIST) turns glibc's mapping of large blocks
    off, which keeps every freed array in the heap; ``petsc_module`` turns it back on:
    a large array is a mapped block (returned to the system when freed)."""
    import ctypes

    petsc.petsc_module()
    try:
        mallinfo2 = ctypes.CDLL("libc.so.6").mallinfo2
    except (OSError, AttributeError):
        pytest.skip("not glibc 2.33 or later (no mallinfo2)")

    class Info(ctypes.Structure):
        _fields_ = [(k, ctypes.c_size_t) for k in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    mallinfo2.restype = Info
    before = mallinfo2().hblkhd
    a = np.ones(2 * petsc.MMAP_THRESHOLD // 8)
    assert mallinfo2().hblkhd - before >= a.nbytes


def test_gamg_is_plain_aggregation_unless_the_options_say(tmp_path):
    """GAMG's prolongators are not smoothed by default (``GAMG_SMOOTHS``); ``[run.petsc]``
    changes that."""
    from petsc4py import PETSc

    def smooths(s):
        path = tmp_path / "pc.txt"
        viewer = PETSc.Viewer().createASCII(str(path))
        s.backend._ksp.getPC().view(viewer)
        viewer.destroy()
        text = path.read_text()
        return int(text.split("Number smoothing steps")[1].split()[0])

    p, _, K, fixed, vals = _problem(4)
    s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
    s.solve(K, fixed, vals)
    assert smooths(s) == petsc.GAMG_SMOOTHS == 0
    try:
        petsc.set_petsc_options({"pc_gamg_agg_nsmooths": 1})
        s = DirichletSolver(p, "petsc", reuse_hierarchy=False)
        s.solve(K, fixed, vals)
        assert smooths(s) == 1
    finally:
        petsc.set_petsc_options({})
