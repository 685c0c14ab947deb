"""The frictional heat of a mortar pair on the nodes (contact.conductance.
mortar_heat_source): the slave's share on its multiplier nodes, the master's through M /
d, each summing to its power on non-matching, partly overlapping meshes; a power at a
node of zero weight stops the run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tetcontact.contact.conductance import mortar_heat_source
from tetcontact.contact.mortar import mortar_coupling
from tetcontact.errors import RunFailure
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.mesh.structured import box_tets


def _coupling():
    """A slave block's top (4 x 4 cells) on a master's bottom (3 x 3), the master shifted
    by a third of the slave's width: partly overlapping, non-matching."""
    xs, cs = box_tets(4, (0, 0, 0), (1, 1, 0.5), jitter=0.2, seed=1)
    xm, cm = box_tets(3, (0.3, 0.1, 0.5), (1.3, 1.1, 1.0), jitter=0.2, seed=2)
    fs, fm = extract_boundary(cs), extract_boundary(cm)
    fs = fs[np.all(np.abs(xs[fs, 2] - 0.5) < 1e-12, axis=1)]
    fm = fm[np.all(np.abs(xm[fm, 2] - 0.5) < 1e-12, axis=1)]
    return mortar_coupling(xs, fs, xm, fm, search_distance=0.1), len(xs), len(xm)


def test_shares_reach_the_nodes_and_sum_to_the_power():
    c, ns, nm = _coupling()
    assert 0.5 < c.area < 0.9  # (partly covered)
    q = np.random.default_rng(0).uniform(1.0, 2.0, c.nodes.size)  # [W]
    slave, master = mortar_heat_source(c, 0.3 * q, 0.7 * q)
    assert slave.shape == (ns,) and master.shape == (nm,)
    # D = diag(d) (tri3 slave facets): the slave's share on its own node
    assert np.allclose(slave[c.nodes], 0.3 * q, rtol=1e-14, atol=0.0)
    assert np.count_nonzero(np.delete(slave, c.nodes)) == 0
    # the master's: M^T (q / d), the weights of each row summing to one
    assert np.allclose(master, c.M.T @ (0.7 * q / c.d), rtol=1e-13, atol=0.0)
    assert abs(master.sum() - 0.7 * q.sum()) <= 1e-13 * q.sum()
    assert np.count_nonzero(master) < nm  # (only the nodes under the overlap)


def test_a_power_at_a_node_of_zero_weight_stops():
    c, _, _ = _coupling()
    d = c.d.copy()
    d[0] = 0.0
    q = np.zeros(c.nodes.size)
    mortar_heat_source(dataclasses.replace(c, d=d), q, q)  # no power there: fine
    q[0] = 1.0
    with pytest.raises(RunFailure, match="zero weight"):
        mortar_heat_source(dataclasses.replace(c, d=d), 0.5 * q, 0.5 * q)
