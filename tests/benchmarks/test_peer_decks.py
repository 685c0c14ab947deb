"""The CalculiX decks' element numbering (benchmarks/peers/calculix.py): tetcontact's tet10
(Gmsh's node order) written as CalculiX's C3D10 with each mid-edge node where CalculiX
expects it, and the forces read from ccx's .dat at the end of each step. Fast: one hand-made
element, a hand-written .dat, no mesh generation, no ccx."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from peers import calculix  # noqa: E402
from peers.problems import Body  # noqa: E402

from tetcontact.elements import ELEMENTS  # noqa: E402

# CalculiX's C3D10 (its manual, "Ten-node tetrahedral element"): nodes 5..10 at the middle
# of the edges 1-2, 2-3, 3-1, 1-4, 2-4, 3-4 (here 0-based)
CCX_C3D10_EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def _tet10_body() -> Body:
    """One tet10 in tetcontact's node order, mid-edge nodes numbered by its element's edges,
    nodes stored shuffled so that the test does not rely on node ids."""
    el = ELEMENTS["tet10"]
    corners = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    pts = np.r_[corners, 0.5 * corners[el.edges].sum(axis=1)]
    perm = np.random.default_rng(1).permutation(10)
    cells = np.argsort(perm)[None, :]  # node i of the element is stored at position ...
    points = np.empty_like(pts)
    points[cells[0]] = pts
    faces = cells[:, [0, 2, 1]]
    return Body("b", points, cells, faces, np.unique(cells), {}, element="tet10")


def test_c3d10_mid_edge_nodes_lie_on_calculix_edges():
    b = _tet10_body()
    kind, cc = calculix.ccx_cells(b)
    assert kind == "C3D10" and cc.shape == (1, 10)
    P = b.points[cc[0]]
    for k, (i, j) in enumerate(CCX_C3D10_EDGES):
        np.testing.assert_allclose(P[4 + k], 0.5 * (P[i] + P[j]), atol=1e-15)
    np.testing.assert_array_equal(cc[0, :4], b.cells[0, :4])  # the corners unchanged


def test_tet4_cells_pass_unchanged_and_faces_use_corners():
    b = _tet10_body()
    t4 = Body("c", b.points, b.cells[:, :4], b.faces, b.surface, {}, element="tet4")
    kind, cc = calculix.ccx_cells(t4)
    assert kind == "C3D4" and cc is t4.cells
    # the face (0, 2, 1) of a tet is CalculiX's S1 = 1-2-3, for C3D4 and C3D10 alike
    for body in (b, t4):
        el, fn = calculix.face_labels(body.cells, body.faces)
        assert el.tolist() == [0] and fn.tolist() == [1]


def test_forces_read_at_the_end_of_each_step_only(tmp_path):
    # ccx prints a block after every increment: step 2 cut back (times 1.25, 1.5, 2)
    block = " total force (fx,fy,fz) for set DRIVEN and time  {t:.7E}\n\n   {f:.6E} 0. 1.\n\n"
    dat = tmp_path / "x.dat"
    dat.write_text("".join(block.format(t=t, f=f) for t, f in
                           ((1.0, -10.0), (1.25, -20.0), (1.5, -30.0), (2.0, -40.0))))
    assert calculix.read_forces(dat) == [[-10.0, 0.0, 1.0], [-40.0, 0.0, 1.0]]
