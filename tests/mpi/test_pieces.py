"""What a 2-rank run distributes beyond the solve: each rank assembles only its own
elements (the partition in summary.json), writes its own VTU piece of every step, and
rank 0 ties them together by a ``.pvtu`` listed in results.pvd once every piece is on
disk; a rank that fails while writing its piece leaves the step uncounted."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio.vtu
import numpy as np
from mpi_launch import error_lines, history, requires_mpi, run, scenario_text, wrapper

import tetcontact
from tetcontact.io.results import pvtu_pieces

pytestmark = requires_mpi

PIECE_FAILS_AT_STEP_2 = """
from tetcontact.errors import RunFailure
from tetcontact.io import results
_write = results.PieceWriter.write
def write(self, out, step, *a, **k):
    if step == 2:
        raise RunFailure("injected piece failure at step 2")
    return _write(self, out, step, *a, **k)
results.PieceWriter.write = write
"""

_VTK = {"float64": "Float64", "int8": "Int8", "int64": "Int64"}


def _case(tmp, formulation="frictionless", steps=2):
    case = tmp / "case.toml"
    case.write_text(scenario_text(formulation, "tet4", steps=steps, solver="petsc"))
    return case


def test_pieces_partition_and_pvtu(tmp_path):
    case = _case(tmp_path)
    out = tmp_path / "out"
    r = run(["run", str(case), "-o", str(out), "--quiet"], ranks=2)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    dist = summary["distribution"]
    m = summary["source"]["elements"]
    assert dist["parts"] == 2 and dist["partitioner"] == "metis"
    assert sum(dist["elements_per_part"]) == m
    assert all(0 < e < m for e in dist["elements_per_part"])  # nobody assembles all
    assert 0 < dist["edge_cut"] < 0.2 * dist["edges"]
    series = [d.get("file") for d in ET.parse(out / "results.pvd").getroot().iter("DataSet")
              if d.get("part") == "0"]
    assert series == ["source_0000.pvtu", "source_0001.pvtu", "source_0002.pvtu"]
    res = tetcontact.read_results(out)
    for k in (0, 1, 2):
        root = ET.parse(out / f"source_{k:04d}.pvtu").getroot()
        pieces = [p.get("Source") for p in root.iter("Piece")]
        assert pieces == [f"source_{k:04d}_p0.vtu", f"source_{k:04d}_p1.vtu"]
        declared = {(a.get("Name"), a.get("type"), int(a.get("NumberOfComponents")))
                    for a in root.find("PUnstructuredGrid/PPointData")}
        declared_cells = {(a.get("Name"), a.get("type"), int(a.get("NumberOfComponents")))
                          for a in root.find("PUnstructuredGrid/PCellData")}
        whole = res.arrays(k)
        cell_ids = []
        for p in pieces:
            piece = meshio.vtu.read(str(out / p))  # each piece a valid VTU on its own
            have = {(n, _VTK[np.asarray(v).dtype.name],
                     1 if np.asarray(v).ndim == 1 else np.asarray(v).shape[1])
                    for n, v in piece.point_data.items()}
            assert have == declared
            have_c = {(n, _VTK[np.asarray(v[0]).dtype.name], 1)
                      for n, v in piece.cell_data.items()}
            assert have_c == declared_cells
            nid = piece.point_data["node_id"]
            np.testing.assert_array_equal(piece.point_data["displacement"],
                                          whole["displacement"][nid])
            cell_ids.append(piece.cell_data["cell_id"][0])
        # the pieces' cells are the rank's own elements: disjoint, all of them
        ids = np.concatenate(cell_ids)
        np.testing.assert_array_equal(np.sort(ids), np.arange(m))
        assert [len(c) for c in cell_ids] == dist["elements_per_part"]


def test_failed_piece_leaves_the_step_uncounted(tmp_path):
    out = tmp_path / "out"
    r = run(["run", str(_case(tmp_path, "paper", steps=3)), "-o", str(out), "--quiet"],
            ranks=2, script=wrapper(tmp_path, 1, PIECE_FAILS_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and "rank 1: injected piece failure at step 2" in lines[0]
    assert list(history(out)["step"]) == [1]
    assert sorted(p.name for p in out.glob("source_*")) == [
        "source_0000.pvtu", "source_0000_p0.vtu", "source_0000_p1.vtu",
        "source_0001.pvtu", "source_0001_p0.vtu", "source_0001_p1.vtu"]
    assert "source_0002" not in (out / "results.pvd").read_text()
    # and the run resumes from step 1 on the same rank count
    r = run(["run", str(_case(tmp_path, "paper", steps=3)), "-o", str(out), "--quiet",
             "--resume"], ranks=2)
    assert r.returncode == 0, r.stderr
    assert list(history(out)["step"]) == [1, 2, 3]
    assert len(tetcontact.read_results(out)) == 4


def test_step0_pieces_read_back_as_the_serial_step0(tmp_path):
    """Step 0 (the rest state) is every rank's piece and a ``.pvtu`` like the other
    steps; read back it is the serial run's step 0, array for array (the same values:
    the rest state involves no solve)."""
    case = _case(tmp_path, steps=1)
    outs = {}
    for label, ranks in (("serial", None), ("two", 2)):
        outs[label] = tmp_path / label
        r = run(["run", str(case), "-o", str(outs[label]), "--quiet"], ranks=ranks)
        assert r.returncode == 0, r.stderr
    assert not (outs["two"] / "source_0000.vtu").exists()
    assert pvtu_pieces(outs["two"] / "source_0000.pvtu") == [
        "source_0000_p0.vtu", "source_0000_p1.vtu"]
    serial, two = (tetcontact.read_results(outs[k]) for k in ("serial", "two"))
    assert two.files[0].name == "source_0000.pvtu"
    a, b = serial.arrays(0), two.arrays(0)
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)
