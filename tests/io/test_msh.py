import subprocess
import sys

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.io.msh import read_msh
from tetcontact.mesh.checks import tet_volumes
from tetcontact.mesh.generate import generate_box, generate_hemisphere, write_msh


def _write_text(path, text):
    path.write_text(text)
    return path


# Two tets sharing a face; the second one is given with negative orientation.
TWO_TETS_22 = """$MeshFormat
2.2 0 8
$EndMeshFormat
$Nodes
6
1 0 0 0
2 1 0 0
3 0 1 0
4 0 0 1
5 1 1 1
6 5 5 5
$EndNodes
$Elements
4
1 2 2 5 1 1 2 3
2 15 2 0 1 6
3 4 2 7 1 1 2 3 4
4 4 2 7 1 2 4 3 5
$EndElements
"""


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("version", ["2.2", "4.1"])
@pytest.mark.parametrize("binary", [True, False])
def test_write_read_round_trip(tmp_path, order, version, binary):
    mesh = generate_hemisphere(radius=1.0, axis=(0, 1, 0), size=0.5, order=order)
    mesh.node_groups["picked"] = np.array([0, 4, 7])
    path = tmp_path / "m.msh"
    write_msh(mesh, path, version=version, binary=binary)
    back = read_msh(path)
    # binary stores float64 bit-exact; Gmsh's ASCII writer prints 16 significant digits
    rtol = 0.0 if binary else 1e-15
    assert np.allclose(back.points, mesh.points, rtol=rtol, atol=1e-15 if not binary else 0.0)
    assert np.array_equal(back.cells, mesh.cells)
    assert list(back.node_groups) == list(mesh.node_groups) or (
        sorted(back.node_groups) == sorted(mesh.node_groups)
    )
    for name, nodes in mesh.node_groups.items():
        assert np.array_equal(back.node_groups[name], nodes), name
    assert sorted(back.face_groups) == sorted(mesh.face_groups)
    for name, faces in mesh.face_groups.items():
        assert np.array_equal(back.face_groups[name], faces), name


def test_reading_a_hand_written_file_renumbers_and_orients(tmp_path):
    mesh = read_msh(_write_text(tmp_path / "two.msh", TWO_TETS_22))
    assert mesh.n_points == 5  # node 6 is used by no tet
    assert (tet_volumes(mesh.points, mesh.cells) > 0).all()
    assert set(mesh.node_groups) == {"tag_5", "tag_7"}  # unnamed physical tags
    assert np.array_equal(mesh.node_groups["tag_5"], [0, 1, 2])
    assert "tag_0" not in mesh.node_groups  # node-only vertex had physical 0 -> no group
    # the triangle (1,2,3) is on the boundary: reoriented to point out (-z)
    n = np.cross(*(mesh.points[mesh.face_groups["tag_5"][0, 1:]] - mesh.points[0]))
    assert n[2] < 0


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_msh(tmp_path / "nope.msh")


def test_random_bytes(tmp_path, capsys):
    path = tmp_path / "noise.msh"
    path.write_bytes(np.random.default_rng(0).bytes(4000))
    with pytest.raises(InputError, match="noise.msh"):
        read_msh(path)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_non_mesh_text_file(tmp_path):
    with pytest.raises(InputError, match="notes.msh"):
        read_msh(_write_text(tmp_path / "notes.msh", "hello\nworld\n"))


@pytest.mark.parametrize("version", ["2.2", "4.1"])
@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.95])
def test_truncated_file(tmp_path, version, binary, fraction, capsys):
    path = tmp_path / "cut.msh"
    write_msh(generate_box(size=0.4), path, version=version, binary=binary)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(InputError, match="cut.msh"):
        read_msh(path)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_file_without_tetrahedra(tmp_path):
    text = TWO_TETS_22.replace("4\n1 2 2", "1\n1 2 2").split("2 15 2")[0] + "$EndElements\n"
    with pytest.raises(InputError, match="no tetrahedra"):
        read_msh(_write_text(tmp_path / "surf.msh", text))


def test_degenerate_tet_names_element_and_file(tmp_path):
    text = TWO_TETS_22.replace("5 1 1 1", "5 0.5 0.5 0")  # node 5 in the plane of 2, 3
    text = text.replace("4 4 2 7 1 2 4 3 5", "4 4 2 7 1 2 3 1 5")
    with pytest.raises(InputError, match=r"element 1 has zero volume.*flat.msh"):
        read_msh(_write_text(tmp_path / "flat.msh", text))


def test_non_finite_coordinates(tmp_path):
    text = TWO_TETS_22.replace("5 1 1 1", "5 nan 1 1")
    with pytest.raises(InputError, match="nan.msh"):
        read_msh(_write_text(tmp_path / "nan.msh", text))


def test_reading_does_not_import_gmsh(tmp_path):
    path = _write_text(tmp_path / "two.msh", TWO_TETS_22)
    code = (
        "import sys; from tetcontact.io.msh import read_msh; "
        f"m = read_msh({str(path)!r}); print(m.n_cells, 'gmsh' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "2 False"


def test_unique_nodes_equals_np_unique():
    from tetcontact.io.msh import _unique_nodes

    rng = np.random.default_rng(1)
    nodes = rng.integers(0, 50, (30, 4))
    got = _unique_nodes(nodes, 60)
    np.testing.assert_array_equal(got, np.unique(nodes))
    assert got.dtype == np.int64
    assert _unique_nodes(np.zeros(0, dtype=np.int64), 5).size == 0
