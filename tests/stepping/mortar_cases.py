"""Two-body problems for the mortar tests: stacked blocks meshed independently."""

from __future__ import annotations

import numpy as np

from tetcontact.materials.linear import LinearElastic
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Driven, Problem


def block_mesh(n, lower, upper, order, seed):
    x, c = box_tets(n, lower, upper, jitter=0.2, seed=seed)
    if order == 2:
        x, c = add_midedge_nodes(x, c)
    return TetMesh(x, c)


def _nearest(x, p):
    return int(np.argmin(np.linalg.norm(x - np.asarray(p), axis=1)))


def holding(mesh, z_face, vz, corner_z):
    """u_z = vz t on the face z = z_face; in-plane rigid motion stopped at two corners
    of that face ((0,0): u_x = u_y = 0; (1,0): u_y = 0), statically determinate."""
    x = mesh.points
    on = np.flatnonzero(np.abs(x[:, 2] - z_face) < 1e-12)
    a = _nearest(x, (0.0, 0.0, corner_z))
    b = _nearest(x, (1.0, 0.0, corner_z))
    dofs = np.concatenate([3 * on + 2, [3 * a, 3 * a + 1, 3 * b + 1]])
    vel = np.concatenate([np.full(on.size, vz), [0.0, 0.0, 0.0]])
    order = np.argsort(dofs)
    return Driven(dofs[order].astype(np.int64), vel[order])


def stacked_blocks(n_low, n_up, order_low=1, order_up=1, E=(1e7, 2e7), nu=(0.3, 0.45),
                   H=(0.5, 0.5), v=1e-3, rigid_low=False, overlap=0.0):
    """Lower block [0,1]^2 x [0, H0] (bottom: u_z = 0), upper block on it, [0,1]^2 x
    [H0, H0 + H1] (top: u_z = -v t). Both have in-plane rigid motion stopped at two
    corners of their outer faces; the interface z = H0 is free to slide.

    Returns the Problem (bodies "low", "up") and the closed-form sigma_zz per unit time
    [Pa/s]: -v / (H0/E0 + H1/E1) (uniaxial stress in both, laterally free).
    """
    H0, H1 = H
    low = block_mesh(n_low, (0, 0, 0), (1, 1, H0), order_low, 1)
    up = block_mesh(n_up, (0, 0, H0 - overlap), (1, 1, H0 + H1), order_up, 2)
    if rigid_low:
        bl = Body("low", RIGID, low, low.element)
    else:
        bl = Body("low", DEFORMABLE, low, low.element, LinearElastic(E[0], nu[0]),
                  holding(low, 0.0, 0.0, 0.0))
    bu = Body("up", DEFORMABLE, up, up.element, LinearElastic(E[1], nu[1]),
              holding(up, H0 + H1, -v, H0 + H1))
    # the upper block starts ``overlap`` [m] inside the lower one (a bad input)
    prob = Problem.from_bodies([bl, bu], [ContactPair("up", "low", "mortar")])
    if rigid_low:
        sigma = -v * E[1] / H1
    else:
        sigma = -v / (H0 / E[0] + H1 / E[1])
    return prob, sigma
