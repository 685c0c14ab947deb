"""Mesh files that meshio reads but that do not describe one valid tet mesh: each is refused
with one line naming the file and the element or node (never silently repaired)."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.io.msh import read_msh
from tetcontact.io.msh_tags import read_raw_tags
from tetcontact.mesh.structured import box_tets

# meshio's writers: (file_format, binary)
FORMATS = [("gmsh22", False), ("gmsh22", True), ("gmsh", False), ("gmsh", True)]
FORMAT_IDS = ["2.2-ascii", "2.2-binary", "4.1-ascii", "4.1-binary"]


def _write(path, points, blocks, file_format="gmsh22", binary=False, physical=None):
    """``blocks``: [(meshio type, connectivity)]; every cell gets physical/geometrical tag 1
    unless ``physical`` gives a tag per block."""
    cells = [meshio.CellBlock(kind, np.asarray(data)) for kind, data in blocks]
    tags = physical or [1] * len(blocks)
    data = {"gmsh:physical": [np.full(len(c.data), t) for c, t in zip(cells, tags, strict=True)],
            "gmsh:geometrical": [np.full(len(c.data), 1) for c in cells]}
    # 4.1 wants each node's entity; one volume entity for all is enough here
    point_data = {"gmsh:dim_tags": np.tile([3, 1], (len(points), 1))}
    meshio.write_points_cells(str(path), points, cells, cell_data=data, point_data=point_data,
                              file_format=file_format, binary=binary)
    return path


@pytest.fixture(scope="module")
def box():
    return box_tets(2)


@pytest.mark.parametrize("version", ["2.2", "4.1"])
@pytest.mark.parametrize("binary", [False, True])
def test_raw_tags_agree_with_meshio_on_valid_files(tmp_path, version, binary):
    from tetcontact.mesh.generate import generate_box, write_msh

    path = tmp_path / "ok.msh"
    write_msh(generate_box(size=0.5, order=2), path, version=version, binary=binary)
    raw = read_raw_tags(path)
    ref = meshio.read(path)
    index = np.argsort(raw.node_tags)  # meshio keeps the file's node order
    for kind, gmsh_type in (("triangle6", 9), ("tetra10", 11)):
        mine = np.concatenate([b.node_tags for b in raw.blocks if b.gmsh_type == gmsh_type])
        theirs = np.concatenate([c.data for c in ref.cells if c.type == kind])
        mapped = index[np.searchsorted(raw.node_tags[index], mine)]
        if kind == "tetra10":  # meshio stores tetra10 in VTK order
            mapped = mapped[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]]
        assert np.array_equal(mapped, theirs), kind


@pytest.mark.parametrize(("file_format", "binary"), FORMATS, ids=FORMAT_IDS)
@pytest.mark.parametrize("bad", ["zero", "negative", "beyond"])
def test_element_naming_an_undefined_node_is_refused(tmp_path, box, file_format, binary, bad):
    # meshio maps tag - 1 through a lookup array: tag 0 -> index -1 -> the last node, a
    # negative tag -> another node from the end; both used to be read as valid tets.
    points, cells = box
    cells = cells.copy()
    value = {"zero": -1, "negative": -3, "beyond": len(points) + 4}[bad]  # file tag = value+1
    if bad == "negative" and binary:
        pytest.skip("meshio's binary writers store unsigned tags")
    cells[5, 2] = value
    path = _write(tmp_path / "bad.msh", points, [("tetra", cells)], file_format, binary)
    with pytest.raises(InputError) as err:
        read_msh(path)
    text = str(err.value)
    assert f"element 5 refers to node tag {value + 1}, which $Nodes does not define" in text
    assert text.endswith("bad.msh, element 5)")


def test_undefined_node_in_a_triangle_names_its_element_tag(tmp_path):
    text = TWO_TETS.replace("1 2 2 5 1 1 2 3", "7 2 2 5 1 1 2 0")
    path = tmp_path / "tri.msh"
    path.write_text(text)
    with pytest.raises(InputError, match=r"element tag 7 \(Gmsh type 2\) refers to node tag 0"):
        read_msh(path)


def test_node_tag_defined_twice_is_refused(tmp_path):
    # meshio keeps the last of two nodes with one tag; which one the file meant is unknown
    path = tmp_path / "twice.msh"
    path.write_text(TWO_TETS.replace("6 5 5 5", "5 5 5 5"))
    with pytest.raises(InputError, match=r"node tag 5 is defined twice in \$Nodes.*node tag 5"):
        read_msh(path)


@pytest.mark.parametrize(("file_format", "binary"), FORMATS[::3], ids=FORMAT_IDS[::3])
def test_repeated_tets_are_refused(tmp_path, box, file_format, binary):
    # every tet listed twice: each face is then shared by two tets, the boundary comes out
    # empty and contact is never detected; it used to run to `done` with zero force
    points, cells = box
    twice = np.concatenate([cells, cells[:, [1, 0, 3, 2]]])
    path = _write(tmp_path / "twice.msh", points, [("tetra", twice)], file_format, binary)
    with pytest.raises(InputError) as err:
        read_msh(path)
    m = len(cells)
    assert (f"element {m} repeats element 0 (the same corner nodes; {m} repeated element(s) "
            "in all)") in str(err.value)
    assert str(err.value).endswith(f"element {m})")


def test_one_repeated_tet_is_refused(tmp_path, box):
    points, cells = box
    path = _write(tmp_path / "one.msh", points, [("tetra", np.concatenate([cells, cells[7:8]]))])
    with pytest.raises(InputError, match=rf"element {len(cells)} repeats element 7 "):
        read_msh(path)


def _cracked_box():
    """A 2 x 2 x 2 structured box whose half x > 0.5 has its own copies of the nodes on the
    plane x = 0.5: two halves that touch but share no node."""
    points, cells = box_tets(2)
    right = points[cells].mean(axis=1)[:, 0] > 0.5
    plane = np.flatnonzero(np.isclose(points[:, 0], 0.5))
    copy = np.arange(len(points))
    copy[plane] = len(points) + np.arange(plane.size)
    cracked = cells.copy()
    cracked[right] = copy[cells[right]]
    return np.concatenate([points, points[plane]]), cracked, plane


@pytest.mark.parametrize("shift", [0.0, 1e-9])
def test_coincident_nodes_that_crack_the_body_are_refused(tmp_path, shift):
    # the force came out at less than half with such a mesh: each half deforms alone
    points, cells, plane = _cracked_box()
    points[len(points) - plane.size:, 1] += shift  # written with rounding, not bit-equal
    path = _write(tmp_path / "crack.msh", points, [("tetra", cells)])
    with pytest.raises(InputError) as err:
        read_msh(path)
    text = str(err.value)
    # meshio writes node tags 1..n in order: the first pair is the first plane node and
    # its first copy
    first, copy = plane[0] + 1, len(points) - plane.size + 1
    assert f"nodes with tags {first} and {copy} are at the same point (0.5, " in text
    assert f"({plane.size} such pair(s))" in text and "cracked" in text
    assert text.endswith(f"crack.msh, node tag {first})")


def test_close_but_distinct_nodes_are_accepted(tmp_path):
    # a jittered mesh: every node is far (relative to the element size) from every other
    points, cells = box_tets(3, jitter=0.2, seed=3)
    assert read_msh(_write(tmp_path / "fine.msh", points, [("tetra", cells)])).n_points == 64


@pytest.mark.parametrize("kind", ["hexahedron", "wedge", "pyramid"])
def test_other_3d_cells_are_refused(tmp_path, box, kind):
    # a hex mixed in was silently dropped: part of the body was missing from the model
    points, cells = box
    extra = {"hexahedron": [[0, 1, 4, 3, 9, 10, 13, 12]], "wedge": [[0, 1, 3, 9, 10, 12]],
             "pyramid": [[0, 1, 4, 3, 9]]}[kind]
    path = _write(tmp_path / "mixed.msh", points, [("tetra", cells), (kind, extra)])
    with pytest.raises(InputError, match=rf"3-D cells other than tetrahedra \(1 {kind}\).*"
                                         r"mixed.msh\)$"):
        read_msh(path)


def test_only_hexahedra_say_so(tmp_path, box):
    points, _ = box
    path = _write(tmp_path / "hex.msh", points, [("hexahedron", [[0, 1, 4, 3, 9, 10, 13, 12]])])
    with pytest.raises(InputError, match=r"\(1 hexahedron\)"):
        read_msh(path)


def test_lower_dimensional_cells_for_groups_are_accepted_silently(tmp_path, box, recwarn,
                                                                  capsys):
    points, cells = box
    blocks = [("vertex", [[0]]), ("line", [[0, 1]]), ("triangle", [[0, 1, 3]]),
              ("tetra", cells)]
    path = _write(tmp_path / "groups.msh", points, blocks, physical=[4, 3, 2, 1])
    mesh = read_msh(path)
    assert mesh.n_cells == len(cells)
    assert {"tag_2", "tag_3", "tag_4"} <= set(mesh.node_groups)
    assert capsys.readouterr().err == "" and len(recwarn) == 0


# Two tets sharing a face, a physical triangle and an unused node 6 (Gmsh 2.2 ASCII).
TWO_TETS = """$MeshFormat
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
3
1 2 2 5 1 1 2 3
2 4 2 7 1 1 2 3 4
3 4 2 7 1 2 3 4 5
$EndElements
"""


def test_hand_written_tag_zero(tmp_path):
    path = tmp_path / "zero.msh"
    path.write_text(TWO_TETS.replace("3 4 2 7 1 2 3 4 5", "3 4 2 7 1 2 3 4 0"))
    with pytest.raises(InputError, match=r"^element 1 refers to node tag 0, .*zero.msh"):
        read_msh(path)


def _scaled_two_tets(factor: float) -> str:
    lines = TWO_TETS.split("\n")
    start, end = lines.index("$Nodes") + 2, lines.index("$EndNodes")
    for i in range(start, end):
        tag, *x = lines[i].split()
        lines[i] = " ".join([tag, *(repr(float(v) * factor) for v in x)])
    return "\n".join(lines)


@pytest.mark.parametrize(("factor", "words"), [
    (1e120, r"element 0 has a node beyond 1e\+100 m from the origin \(node 1, largest "
            r"coordinate 1e\+120 m\)"),
    (1e200, r"element 0 has a node beyond 1e\+100 m"),
    (1e-200, r"the mesh is 1e-200 m across, less than 1e-100 m"),
])
def test_coordinates_whose_volumes_overflow_or_underflow_are_refused(tmp_path, capfd, factor,
                                                                    words):
    # 1e120: the volumes overflowed ("zero volume (inf m^3 ...)" and NumPy warnings on
    # stderr); 1e200: an internal KD-tree overflow; 1e-200: "zero volume (0 m^3 ...)"
    path = tmp_path / "far.msh"
    path.write_text(_scaled_two_tets(factor))
    with pytest.raises(InputError, match=words):
        read_msh(path)
    assert capfd.readouterr().err == ""


def test_large_but_bounded_coordinates_read(tmp_path):
    path = tmp_path / "big.msh"
    path.write_text(_scaled_two_tets(1e99))
    assert read_msh(path).points.max() == 1e99


def test_tet10_naming_a_corner_as_its_mid_edge_node_is_refused(tmp_path):
    # corners are fine, so the volume check passed; the quadratic element is singular
    from tetcontact.mesh.structured import add_midedge_nodes

    points, cells = add_midedge_nodes(*box_tets(2))
    cells = cells.copy()
    cells[3, 6] = cells[3, 0]
    gmsh_to_meshio = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]
    path = _write(tmp_path / "mid.msh", points, [("tetra10", cells[:, gmsh_to_meshio])])
    with pytest.raises(InputError, match=rf"^element 3 names node tag {cells[3, 0] + 1} twice "
                                         r"\(1 such element\(s\) in all\).*mid.msh, element 3\)$"):
        read_msh(path)


def test_tet10_neighbours_with_different_mid_edge_nodes_are_refused(tmp_path):
    # each tet with its own mid-edge nodes (moved a little off the midpoint so that they
    # are not coincident): the quadratic fields are not continuous across the edges
    from tetcontact.mesh.checks import find_split_mid_edges
    from tetcontact.mesh.structured import add_midedge_nodes

    points, cells = add_midedge_nodes(*box_tets(1))
    assert find_split_mid_edges(cells).size == 0  # a conforming tet10 mesh
    n = len(points)
    own = n + np.arange(cells.shape[0] * 6).reshape(-1, 6)
    copies = points[cells[:, 4:]].reshape(-1, 3) + 1e-3 * np.arange(own.size)[:, None] / own.size
    split = cells.copy()
    split[:, 4:] = own
    points = np.concatenate([points, copies])
    rows = find_split_mid_edges(split)
    assert rows.shape[0] > 0 and (rows[:, 0] != rows[:, 1]).all()
    gmsh_to_meshio = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]
    path = _write(tmp_path / "split.msh", points, [("tetra10", split[:, gmsh_to_meshio])])
    e, f, a, b = rows[0]
    with pytest.raises(InputError, match=rf"^elements {e} and {f} share the edge from node tag "
                                         rf"{a + 1} to {b + 1} but give it different mid-edge"):
        read_msh(path)


def test_huge_node_tag_is_refused_before_meshio_allocates_for_it(tmp_path):
    # meshio builds a look-up table as long as the largest node tag (4 bytes per entry in
    # 2.2): a corrupted tag of 5e8 took seconds and gigabytes
    path = tmp_path / "huge.msh"
    path.write_text(TWO_TETS.replace("6 5 5 5", "100000000 5 5 5"))
    with pytest.raises(InputError, match=r"^node tags go up to 100000000 for 6 nodes; .*"
                                         r"huge.msh, node tag 100000000\)$"):
        read_msh(path)


def test_sparse_node_tags_are_read(tmp_path):
    # tags need not be 1..n: multiply every tag by 1000 (nodes and elements alike)
    lines = TWO_TETS.split("\n")
    nodes, elems = lines.index("$Nodes"), lines.index("$Elements")
    for i in range(nodes + 2, lines.index("$EndNodes")):
        tag, *x = lines[i].split()
        lines[i] = " ".join([str(int(tag) * 1000), *x])
    for i in range(elems + 2, lines.index("$EndElements")):
        v = lines[i].split()
        ntags = int(v[2])
        lines[i] = " ".join(v[: 3 + ntags] + [str(int(t) * 1000) for t in v[3 + ntags:]])
    path = tmp_path / "sparse.msh"
    path.write_text("\n".join(lines))
    mesh = read_msh(path)
    reference = read_msh(_write_text_file(tmp_path / "plain.msh", TWO_TETS))
    assert np.array_equal(mesh.points, reference.points)
    assert np.array_equal(mesh.cells, reference.cells)


def _write_text_file(path, text):
    path.write_text(text)
    return path


def test_node_tag_zero_in_nodes_is_refused(tmp_path):
    path = tmp_path / "zero.msh"
    path.write_text(TWO_TETS.replace("6 5 5 5", "0 5 5 5"))
    with pytest.raises(InputError, match=r"^node tag 0 in \$Nodes is not a positive integer"):
        read_msh(path)


@pytest.mark.parametrize("section", ["$Nodes", "$Elements"])
def test_negative_block_count_ends_with_an_error(tmp_path, section):
    # a negative count in a 4.1 ASCII block header left the tag walk in place, for as many
    # blocks as the (possibly corrupted) header claims
    from tetcontact.mesh.generate import generate_box, write_msh

    path = tmp_path / "neg.msh"
    write_msh(generate_box(size=0.6), path, version="4.1", binary=False)
    lines = path.read_text().split("\n")
    header = lines.index(section) + 2  # the first block's header
    fields = lines[header].split()
    lines[header] = " ".join([*fields[:3], "-1"])
    path.write_text("\n".join(lines))
    with pytest.raises(InputError, match="neg.msh"):
        read_msh(path)


def test_corrupt_binary_block_count_is_refused_before_meshio(tmp_path, monkeypatch):
    # a byte flip made a 4.1 block claim 3.4e9 elements: meshio allocated 25 GiB for its
    # cell sets and took 28 s before failing
    import struct

    import meshio.gmsh

    from tetcontact.mesh.generate import generate_box, write_msh

    path = tmp_path / "flip.msh"
    write_msh(generate_box(size=0.6), path, version="4.1", binary=True)
    data = bytearray(path.read_bytes())
    at = data.index(b"$Elements\n") + len(b"$Elements\n") + 4 * 8 + 3 * 4
    data[at: at + 8] = struct.pack("<Q", 3_422_552_120)
    path.write_bytes(bytes(data))

    def meshio_must_not_read(*args, **kwargs):
        raise AssertionError("meshio was asked to read a file with a corrupt block count")

    monkeypatch.setattr(meshio.gmsh, "read", meshio_must_not_read)
    with pytest.raises(InputError, match=r"truncated/corrupt: a block of \d+ values runs past "
                                         r"the end of the file \(.*flip.msh\)$"):
        read_msh(path)


def test_overlapping_tet_across_a_boundary_face_is_refused(tmp_path, box):
    # an extra tet on a boundary face of the box with its apex inside the box: it overlaps
    # the tets under that face, the stiffness there counts twice and the face is no longer
    # on the boundary; each tet alone is valid and positive
    from tetcontact.mesh.boundary import extract_boundary

    points, cells = box
    inside = np.flatnonzero(np.all(np.abs(points - points.mean(axis=0)) < 1e-9, axis=1))
    assert inside.size == 1
    faces = extract_boundary(cells)
    # a face whose own tet does not already have the centre node as its apex
    own = {frozenset(c) for c in cells[:, :4].tolist()}
    face = next(f for f in faces if frozenset([*f, inside[0]]) not in own)
    extra = np.array([[face[0], face[2], face[1], inside[0]]])
    path = _write(tmp_path / "fold.msh", points, [("tetra", np.concatenate([cells, extra]))])
    with pytest.raises(InputError) as err:
        read_msh(path)
    assert f"and {len(cells)} share a face and lie on the same side of it" in str(err.value)
    assert "\n" not in str(err.value)
