"""The accelerated mortar search (stepping/mortar.py, stepping/fixed_point.py): the
predictor and the Anderson mixing of the re-projections cut the solves of the two-balls
example (coarse) against the plain re-projection, reach the same accepted states within
the gap tolerance, and resume bit for bit with the secants in the state."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from tetcontact.scenario import load_scenario
from tetcontact.stepping.base import StepperState
from tetcontact.stepping.common import Timers
from tetcontact.stepping.fixed_point import Anderson
from tetcontact.stepping.run import build_run

# examples/two_deformable_balls.toml at four times its element sizes, ten steps
BALLS = """
[run]
dt = 1.0
steps = 10

[[bodies]]
name = "ball1"
kind = "deformable"
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.01312 }
material = { E = 5.0e7, nu = 0.49 }

[[bodies.boundary]]
select = { surface = true, halfspace = { point = [0.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] } }
velocity = { x = 0.0, y = 0.0, z = 0.0 }

[[bodies]]
name = "ball2"
kind = "deformable"
mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.0132 }
material = { E = 5.0e7, nu = 0.49 }

[[bodies.boundary]]
select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
velocity = { x = -0.001, y = 0.0, z = 0.0 }

[[contact]]
pair = ["ball1", "ball2"]
formulation = "mortar"
"""


def _stepper(tmp_path: Path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    p = tmp_path / "balls.toml"
    p.write_text(BALLS)
    return build_run(load_scenario(p), Path(tmp_path), None, None, Timers()).stepper


def _own_gaps(st) -> np.ndarray:
    """The active nodes' |g_j / d_j| [m] with the integrals at the accepted positions."""
    c = st.coupling(st.u, st.time)
    xs, xm = st._positions(st.u, st.time)
    g = np.einsum("ij,ij->i", c.normals, c.M @ xm - c.D_full @ xs) / c.d
    return np.abs(g[st.pairs[0].usable(c) & st.active[c.nodes]])


def test_fewer_solves_than_the_plain_reprojection_same_states(tmp_path):
    """Plain: no predictor, no mixing (the search as it was: 60 solves in these ten
    steps, 3, 3, 3, 3, 4, 4, 8, 10, 12, 10). Accelerated: fewer in total and in the
    steps with geometric iterations; every accepted state meets pen_tol with its own
    integrals and the contact forces agree within the tolerance's effect."""
    fast, plain = _stepper(tmp_path / "a"), _stepper(tmp_path / "b")
    plain.accel = None
    n_fast, n_plain = [], []
    for _ in range(10):
        plain.previous = None  # no predictor
        ra, rb = fast.advance(), plain.advance()
        n_fast.append(ra.iterations)
        n_plain.append(rb.iterations)
        for st, r in ((fast, ra), (plain, rb)):
            assert _own_gaps(st).max() <= st.pen_tol
            assert r.certificate.check(st.certificate_tolerances) == ()
        f_a, f_b = ra.force, rb.force
        assert np.linalg.norm(f_a - f_b) <= 1e-4 * np.linalg.norm(f_b) + 1e-9
    assert sum(n_fast) < 0.8 * sum(n_plain)
    assert max(n_fast[6:]) < max(n_plain[6:])
    assert fast.relaxations_total > 0  # mixed re-projections happened


def test_resume_with_the_secants_is_bitwise(tmp_path):
    a, b = _stepper(tmp_path / "a"), _stepper(tmp_path / "b")
    for _ in range(8):
        a.advance()
    assert a.accel.size > 0 and a.previous is not None
    buf = io.BytesIO()
    np.savez(buf, **a.state().to_arrays())
    buf.seek(0)
    with np.load(buf) as z:
        saved = StepperState.from_arrays(dict(z))
    b.load_state(saved)
    b.reset_solver_state()
    ra, rb = a.advance(), b.advance()
    assert ra.iterations == rb.iterations
    assert np.array_equal(a.u, b.u) and np.array_equal(a.lam, b.lam)


def test_anderson_on_a_linear_map():
    """x = A x + b with a slow contraction (spectral radius 0.9): the mixing reaches
    1e-10 in at most n + 2 steps (exact on a linear map once it holds n independent
    differences); the plain iteration needs over 200."""
    rng = np.random.default_rng(3)
    n = 4
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    A = Q @ np.diag([0.9, -0.8, 0.5, 0.1]) @ Q.T
    b = rng.standard_normal(n)
    x_star = np.linalg.solve(np.eye(n) - A, b)
    acc = Anderson(depth=n)
    x, steps = np.zeros(n), 0
    while np.linalg.norm(x - x_star) >= 1e-10 and steps < 50:
        x = acc.step(x, A @ x + b)
        steps += 1
    assert steps <= n + 2
    y = np.zeros(n)
    for _ in range(200):
        y = A @ y + b
    assert np.linalg.norm(y - x_star) > 1e-10
    with pytest.raises(ValueError, match="depth"):
        Anderson(0)
