"""Fixtures of the contact tests: small target meshes."""

from __future__ import annotations

import pytest
from contact_meshes import delaunay_box, gmsh_ball

from tetcontact.mesh.tetmesh import TetMesh


@pytest.fixture(scope="session")
def ball_mesh() -> TetMesh:
    return gmsh_ball(0.05, 0.012)


@pytest.fixture(scope="session")
def box_mesh() -> TetMesh:
    return delaunay_box()
