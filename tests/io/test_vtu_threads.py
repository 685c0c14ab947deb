"""VTU blocks compressed by several threads: the file is the same bytes for any thread
count, and the bytes of meshio's sequential writer at zlib level 1."""

from __future__ import annotations

import types
import warnings
import zlib

import meshio
import numpy as np
import pytest

from tetcontact.io import vtu
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.solve.threads import max_threads, using_threads


def _sequential_level1(path, points, cells, point_data, cell_data):
    """meshio's own writer with only its zlib swapped for level 1 (the former path)."""
    from meshio.vtu import _vtu

    saved = _vtu.zlib
    _vtu.zlib = types.SimpleNamespace(compress=lambda d: zlib.compress(d, 1),
                                      decompress=zlib.decompress)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            meshio.write(path, meshio.Mesh(points, [("tetra10" if cells.shape[1] == 10
                                                      else "tetra", cells)],
                                           point_data=point_data,
                                           cell_data={k: [v] for k, v in cell_data.items()}),
                         file_format="vtu", binary=True, compression="zlib")
    finally:
        _vtu.zlib = saved


@pytest.mark.parametrize("order", [1, 2])
def test_the_same_bytes_at_one_and_two_threads_and_as_before(tmp_path, order):
    points, cells = box_tets(14, jitter=0.2, seed=5)  # 16 464 tets: ~50 blocks of 32 kB
    if order == 2:
        points, cells = add_midedge_nodes(points, cells)
    rng = np.random.default_rng(0)
    pd = {"displacement": rng.standard_normal(points.shape),
          "contact": (rng.random(len(points)) < 0.1).astype(np.int8)}
    cd = {"von_mises": rng.random(len(cells)) * 1e7}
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
    if order == 1:  # tet10 is written in VTK node order: compare tet4 with meshio directly
        ref = tmp_path / "ref.vtu"
        _sequential_level1(ref, points, cells, pd, cd)
        assert files[0] == ref.read_bytes()
    back = meshio.read(tmp_path / f"t{order}_2.vtu")
    assert np.array_equal(back.point_data["displacement"], pd["displacement"])
    assert np.array_equal(back.cell_data["von_mises"][0], cd["von_mises"])
