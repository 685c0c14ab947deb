"""The .msh walker's element-size table agrees with Gmsh's own."""

import pytest

from tetcontact.io.msh_tags import NODES_PER_TYPE, TET_TYPES


def test_nodes_per_type_is_gmsh_s_table():
    gmsh = pytest.importorskip("gmsh")
    # getElementProperties needs an initialised Gmsh; no model, no signal handlers kept
    from tetcontact.mesh.isolated import keep_signal_handlers

    with keep_signal_handlers():
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Verbosity", 0)
        checked = 0
        for kind, n in NODES_PER_TYPE.items():
            try:
                got = gmsh.model.mesh.getElementProperties(kind)[3]
            except Exception:  # Gmsh cannot describe a few high-order prisms
                continue
            assert got == n, kind
            checked += 1
        assert checked >= 50
    finally:
        gmsh.finalize()
    assert [NODES_PER_TYPE[k] for k in TET_TYPES] == [4, 10]
