"""The VTU writer: VTK's block layout, the same bytes at any thread count, read back
exactly by meshio (and by VTK's reader, ParaView's, where it is installed), without
meshio's writer."""

from __future__ import annotations

import base64
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
import zlib

import meshio
import numpy as np
import pytest

from tetcontact.elements import element_for_cells
from tetcontact.io import vtu
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.solve.threads import max_threads, using_threads


def _case(order):
    points, cells = box_tets(14, jitter=0.2, seed=5)  # 16 464 tets: ~50 blocks of 32 kB
    if order == 2:
        points, cells = add_midedge_nodes(points, cells)
    rng = np.random.default_rng(0)
    pd = {"displacement": rng.standard_normal(points.shape),
          "contact": (rng.random(len(points)) < 0.1).astype(np.int8)}
    cd = {"von_mises": rng.random(len(cells)) * 1e7,
          "strain": rng.standard_normal((len(cells), 6)),
          "body <&\"'>": np.arange(len(cells), dtype=np.int32)}
    return points, cells, pd, cd


@pytest.mark.parametrize("order", [1, 2])
def test_the_same_bytes_at_one_and_two_threads_and_read_back_exactly(tmp_path, order):
    points, cells, pd, cd = _case(order)
    files = []
    for n in (1, 2):
        if n > max_threads():
            pytest.skip("one thread available")
        with using_threads(n):
            assert vtu.compression_threads() == n
            path = tmp_path / f"t{order}_{n}.vtu"
            vtu.write_vtu(path, points, cells, pd, cd)
        files.append(path.read_bytes())
    assert files[0] == files[1]
    back = meshio.read(tmp_path / f"t{order}_2.vtu")
    element = element_for_cells(cells)
    assert [b.type for b in back.cells] == [element.meshio_type]
    assert np.array_equal(back.cells[0].data[:, element.vtk_to_gmsh], cells)
    assert np.array_equal(back.points, points)
    for k, v in pd.items():
        assert back.point_data[k].dtype == v.dtype and np.array_equal(back.point_data[k], v)
    for k, v in cd.items():
        assert back.cell_data[k][0].dtype == v.dtype and np.array_equal(back.cell_data[k][0], v)


def test_blocks_are_laid_out_as_vtk_expects(tmp_path):
    points, cells, pd, cd = _case(1)
    path = tmp_path / "t.vtu"
    vtu.write_vtu(path, points, cells, pd, cd)
    root = ET.parse(path).getroot()
    assert root.get("header_type") == "UInt64"
    assert root.get("compressor") == "vtkZLibDataCompressor"
    want = {"Points": points, "connectivity": cells, "displacement": pd["displacement"],
            "contact": pd["contact"], "von_mises": cd["von_mises"], "strain": cd["strain"]}
    seen = set()
    for da in root.iter("DataArray"):
        text = da.text.strip().encode()
        n_blocks = int(np.frombuffer(base64.b64decode(text[:12])[:8], "<u8")[0])
        n_head = 8 * (3 + n_blocks)
        head_chars = 4 * ((n_head + 2) // 3)  # the header is encoded on its own
        header = np.frombuffer(base64.b64decode(text[:head_chars]), "<u8")
        assert header[0] == n_blocks and header[1] == vtu.BLOCK_SIZE
        body = base64.b64decode(text[head_chars:])
        assert len(body) == header[3:].sum()
        ends = np.cumsum(header[3:])
        raw = [zlib.decompress(body[a:b]) for a, b in zip(np.r_[0, ends[:-1]], ends,
                                                          strict=True)]
        assert all(len(r) == vtu.BLOCK_SIZE for r in raw[:-1]) and len(raw[-1]) == header[2]
        name = da.get("Name")
        if name in want:
            data = b"".join(raw)
            assert data == np.ascontiguousarray(want[name]).astype(
                want[name].dtype.newbyteorder("<")).tobytes()
            assert n_blocks == -(-len(data) // vtu.BLOCK_SIZE)
            seen.add(name)
    assert seen == set(want)


def test_the_same_arrays_as_meshios_own_writer(tmp_path):
    points, cells, pd, cd = _case(2)
    cd.pop("body <&\"'>")  # meshio's writer does not escape attribute text
    ours, theirs = tmp_path / "ours.vtu", tmp_path / "theirs.vtu"
    vtu.write_vtu(ours, points, cells, pd, cd)
    element = element_for_cells(cells)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        meshio.write(theirs, meshio.Mesh(points, [(element.meshio_type,
                                                   cells[:, element.gmsh_to_vtk])],
                                         point_data=pd, cell_data={k: [v] for k, v in cd.items()}),
                     file_format="vtu", binary=True, compression="zlib")
    a, b = meshio.read(ours), meshio.read(theirs)
    assert np.array_equal(a.points, b.points)
    assert np.array_equal(a.cells[0].data, b.cells[0].data)
    for k in pd:
        assert np.array_equal(a.point_data[k], b.point_data[k])
    for k in cd:
        assert np.array_equal(a.cell_data[k][0], b.cell_data[k][0])


def test_writing_does_not_load_meshio(tmp_path):
    # the former writer replaced meshio's module-level zlib and _chunk_it while writing
    code = ("import sys\nfrom tetcontact.io.vtu import write_vtu\n"
            "from tetcontact.mesh.structured import box_tets\n"
            "p, c = box_tets(2)\n"
            f"write_vtu({str(tmp_path / 'a.vtu')!r}, p, c, {{'x': p}}, {{'y': c[:, 0]}})\n"
            "print('meshio' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_an_array_of_the_wrong_length_is_refused(tmp_path):
    points, cells = box_tets(2)
    with pytest.raises(ValueError, match="'u'.*expected 27 rows"):
        vtu.write_vtu(tmp_path / "a.vtu", points, cells, {"u": points[:-1]})
    assert not (tmp_path / "a.vtu").exists()


@pytest.mark.parametrize("order", [1, 2])
def test_vtk_reads_it(tmp_path, order):
    """ParaView's reader (VTK's vtkXMLUnstructuredGridReader), where VTK is installed."""
    pytest.importorskip("vtkmodules.vtkIOXML")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    points, cells, pd, cd = _case(order)
    path = tmp_path / "t.vtu"
    vtu.write_vtu(path, points, cells, pd, cd)
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(str(path))
    r.Update()
    assert r.GetErrorCode() == 0
    g = r.GetOutput()
    element = element_for_cells(cells)
    assert np.array_equal(vtk_to_numpy(g.GetPoints().GetData()), points)
    conn = vtk_to_numpy(g.GetCells().GetConnectivityArray()).reshape(cells.shape)
    assert np.array_equal(conn[:, element.vtk_to_gmsh], cells)
    assert {g.GetCellType(i) for i in range(0, g.GetNumberOfCells(), 97)} == {element.vtk_type}
    assert np.array_equal(vtk_to_numpy(g.GetPointData().GetArray("displacement")),
                          pd["displacement"])
    assert np.array_equal(vtk_to_numpy(g.GetCellData().GetArray("strain")), cd["strain"])
