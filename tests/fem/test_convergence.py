"""L2 convergence with an exact polynomial elastic solution (zero body force)."""

import numpy as np
import pytest

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.fem.loads import QUAD_POINTS, quadrature_points
from tetcontact.fem.tet10 import tet10_shape
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.solve import solve_dirichlet

MAT = Material(1.0e6, 0.3)


def u_exact(x):
    """u = grad(phi), phi harmonic of degree 5: div u = 0 and lap u = 0, so the Navier
    equations hold with zero body force for any material; u is of degree 4."""
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]

    # phi = Re((x + i y)^5) + Re((y + i z)^5) + x y z
    def grad_re5(a, b):
        return 5 * (a**4 - 6 * a**2 * b**2 + b**4), -20 * a**3 * b + 20 * a * b**3

    ux, uy = grad_re5(X, Y)
    vy, vz = grad_re5(Y, Z)
    return 1e-3 * np.column_stack([ux + Y * Z, uy + vy + X * Z, vz + X * Y])


def l2_error(p, c, u):
    xq, wq = quadrature_points(p, c)
    if c.shape[1] == 4:
        N = np.column_stack([1.0 - QUAD_POINTS.sum(axis=1), QUAD_POINTS])
    else:
        N = tet10_shape(QUAD_POINTS)
    uh = np.einsum("qa,mai->mqi", N, u.reshape(-1, 3)[c])
    ue = u_exact(xq.reshape(-1, 3)).reshape(uh.shape)
    return np.sqrt(np.sum(wq * np.sum((uh - ue) ** 2, axis=2)))


@pytest.mark.parametrize("order, sizes, rate", [(1, [3, 6, 12], 2.0), (2, [2, 4, 8], 3.0)])
def test_l2_convergence_rate(order, sizes, rate):
    hs, errs = [], []
    for n in sizes:
        p, c = box_tets(n, jitter=0.15, seed=n)
        if order == 2:
            p, c = add_midedge_nodes(p, c)
        K = StiffnessAssembler(c, len(p)).assemble(p, MAT)
        bn = np.flatnonzero(np.any((p < 1e-12) | (p > 1 - 1e-12), axis=1))
        fixed = (3 * bn[:, None] + np.arange(3)).ravel()
        res = solve_dirichlet(K, fixed, u_exact(p).ravel()[fixed], points=p)
        hs.append(1.0 / n)
        errs.append(l2_error(p, c, res.u))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope == pytest.approx(rate, abs=0.25)
