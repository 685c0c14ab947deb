"""Heat transfer across a contact pair through the mortar integrals of the pressure.

A gap conductance h [W/(m^2 K)] makes the heat flux from the master into the slave
``q = h (T_master - T_slave)`` [W/m^2] where the pair is in contact. With the dual
multiplier space of the pressure (``contact/mortar.py``: psi_j on the slave corners), the
flux is ``theta = sum_j theta_j psi_j`` and its weak definition, tested with psi_j,

    d_j theta_j = h_j (sum_k M_jk T_k^master - sum_k D_jk T_k^slave),

gives ``theta_j = h_j (G T)_j / d_j`` with ``G = [-D, M]`` ``(s, n_s + n_m)``, the same
operator whose product with the positions is the weighted gap. Its virtual work puts
``D^T theta`` into the slave's nodes and takes ``M^T theta`` out of the master's, so the
pair adds the symmetric positive semi-definite

    K_c = G^T diag(h_j / d_j) G   [W/K]

to the two bodies' conduction matrix. For a uniform jump on a flat interface
``(G T)_j = d_j (T_m - T_s)`` (the master's shapes are a partition of unity and the dual
basis is biorthogonal), so each node gets the consistent share ``int N_j q dA`` of a
uniform flux on matching or non-matching meshes alike. ``h_j = 0`` at a node not in
contact (no heat crosses an open gap); a pressure-dependent ``h = h0 + h1 p`` takes the
node's multiplier as p.

A heat source on the slave's multiplier nodes (the frictional power q_j [W] of a sliding
pair) splits the same way: as the flux ``theta_j = q_j / d_j`` its virtual work puts
``D^T theta`` on the slave's nodes and ``M^T theta`` on the master's, i.e. ``G^T theta``
with the slave's sign turned (:func:`mortar_heat_source`); each sums to ``sum_j q_j``
(``sum_k M_jk = d_j``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.contact.mortar import MortarCoupling
from tetcontact.errors import RunFailure

__all__ = ["jump_operator", "mortar_conductance", "mortar_heat_flow", "mortar_heat_source"]


def jump_operator(c: MortarCoupling) -> sp.csr_matrix:
    """``G = [-D_full, M]`` ``(s, n_s + n_m)`` [m^2]: the weighted temperature jump
    ``(G T)_j`` [K m^2] of the stacked slave and master temperatures."""
    return sp.hstack([-c.D_full, c.M], format="csr")


def mortar_conductance(c: MortarCoupling, h: np.ndarray) -> sp.csr_matrix:
    """``K_c = G^T diag(h / d) G`` [W/K] ``(n_s + n_m, n_s + n_m)`` (module text).

    Args:
        c: The pair's mortar integrals.
        h: Conductance at each multiplier node ``c.nodes`` [W/(m^2 K)] ``(s,)``; 0 where
            the node is not in contact.
    """
    G = jump_operator(c)
    w = np.asarray(h, dtype=np.float64) / c.d
    return (G.T @ sp.diags(w) @ G).tocsr()


def mortar_heat_flow(c: MortarCoupling, h: np.ndarray, t_slave: np.ndarray,
                     t_master: np.ndarray) -> np.ndarray:
    """Heat flow from the master into the slave at each multiplier node [W] ``(s,)``:
    ``h_j (G T)_j`` (its sum is the pair's heat flow).

    Args:
        c: The pair's mortar integrals.
        h: Conductance at ``c.nodes`` [W/(m^2 K)] ``(s,)``.
        t_slave: Slave nodal temperatures [K] ``(n_s,)``.
        t_master: Master nodal temperatures [K] ``(n_m,)``.
    """
    return np.asarray(h, dtype=np.float64) * (c.M @ t_master - c.D_full @ t_slave)


def mortar_heat_source(c: MortarCoupling, q_slave: np.ndarray, q_master: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Nodal heat sources [W] of powers generated at the multiplier nodes: ``q_slave``
    ``(s,)`` [W] onto the slave's nodes ``(n_s,)``, ``q_master`` ``(s,)`` [W] onto the
    master's ``(n_m,)``, each through ``G^T`` of its flux ``q / d`` (module text).

    Raises:
        RunFailure: a power at a node with ``d_j = 0`` (no flux carries it).
    """
    zero = c.d == 0.0
    if np.any(zero & ((q_slave != 0.0) | (q_master != 0.0))):
        raise RunFailure("a frictional power at a mortar multiplier node of zero weight "
                         "(d_j = 0): its heat has no mortar mapping; use another mesh")
    d = np.where(zero, 1.0, c.d)
    G = jump_operator(c)
    ns = c.D_full.shape[1]
    slave = -(G.T @ (q_slave / d))[:ns]
    master = (G.T @ (q_master / d))[ns:]
    return slave, master
