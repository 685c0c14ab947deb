"""Two-body problems for the mortar tests: stacked blocks meshed independently (the
builders live in the validation module, which ``tetcontact validate`` runs too), and the
state round trip the friction tests share."""

import io

import numpy as np

from tetcontact.stepping.base import StepperState
from tetcontact.validation.mortar import block_mesh, holding, stacked_blocks

__all__ = ["assert_friction_round_trip", "through_npz", "block_mesh", "holding", "stacked_blocks"]


def through_npz(state: StepperState) -> StepperState:
    """``state`` written to .npz bytes and read back, as a resume reads it."""
    buf = io.BytesIO()
    np.savez(buf, **state.to_arrays())
    buf.seek(0)
    with np.load(buf) as z:
        return StepperState.from_arrays(dict(z))


def assert_friction_round_trip(make):
    """Two steps of ``make()`` (a new frictional ``MortarStepper`` of one problem) against
    one step, its state saved to .npz bytes and loaded into a third stepper, then a second
    step: u, the multipliers, the force and the whole friction state bitwise equal.
    Returns (the two-step stepper, the resumed one) for further checks."""
    a = make()
    for _ in range(2):
        ra = a.advance()
    b = make()
    b.advance()
    c = make()
    c.load_state(through_npz(b.state()))
    c.reset_solver_state()
    rc = c.advance()
    assert np.array_equal(c.u, a.u) and np.array_equal(c.lam, a.lam)
    assert np.array_equal(rc.force, ra.force)
    for name in ("stick", "direction", "tangential", "slip", "outer"):
        assert np.array_equal(getattr(c.friction.state, name),
                              getattr(a.friction.state, name))
    assert c.friction.state.dissipation == a.friction.state.dissipation
    return a, c
