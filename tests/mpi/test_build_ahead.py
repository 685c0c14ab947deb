"""A worker builds its run while rank 0 builds its own (``parallel.run._build_ahead``):
with its meshes in the cache it partitions the nodes itself and, when rank 0's
partition (sent with "ready") is the same, steps with the run it built; with another
partition it builds again with rank 0's. Each test has a cache of its own: the first
run meshes (rank 0 alone; the worker builds after "ready", as before the build ahead),
and its history (contact nodes and forces of every step) is the same bits as the
later runs' with the build ahead."""

from __future__ import annotations

import numpy as np
from mpi_launch import error_lines, history, requires_mpi, run, scenario_text, wrapper

pytestmark = requires_mpi

# rank 1 records what its build ahead found (``RECORD`` is replaced by a path)
RECORD_SAME_PARTS = """
from tetcontact.parallel import ranks
_same = ranks.Coordinator.same_parts
def same_parts(self, payload):
    got = _same(self, payload)
    with open(RECORD, "a") as f:
        f.write(f"{got}\\n")
    return got
ranks.Coordinator.same_parts = same_parts
"""

# rank 1 partitions the nodes the other way round: not rank 0's parts
OTHER_PARTITION = RECORD_SAME_PARTS + """
from tetcontact.solve import distributed
_partition = distributed.partition_nodes_of_cells
def partition_nodes_of_cells(cells, n_points, parts):
    p, stats = _partition(cells, n_points, parts)
    return (parts - 1 - p).astype(p.dtype), stats
distributed.partition_nodes_of_cells = partition_nodes_of_cells
"""


def _mpirun(tmp, name, patch=None):
    case = tmp / "case.toml"
    if not case.exists():
        case.write_text(scenario_text("frictionless", "tet4", steps=2, solver="petsc"))
    out = tmp / name
    script = None
    if patch is not None:
        record = tmp / f"{name}.record"
        script = wrapper(tmp, 1, patch.replace("RECORD", repr(str(record))))
    r = run(["run", str(case), "-o", str(out), "--quiet"], ranks=2, script=script)
    assert r.returncode == 0, r.stderr
    assert error_lines(r.stderr) == []
    return out


def _columns(out):
    h = history(out)
    return {c: np.asarray(h[c]) for c in ("step", "contact_nodes", "force_x", "force_y",
                                          "force_z")}


def test_a_worker_builds_ahead_with_rank_0s_partition(tmp_path, monkeypatch):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    plain = _mpirun(tmp_path, "plain", RECORD_SAME_PARTS)  # meshed here: built after "ready"
    assert not (tmp_path / "plain.record").exists()
    ahead = _mpirun(tmp_path, "ahead", RECORD_SAME_PARTS)
    assert (tmp_path / "ahead.record").read_text().split() == ["True"]
    a, b = _columns(ahead), _columns(plain)
    for c in a:
        np.testing.assert_array_equal(a[c], b[c])


def test_another_partition_is_built_again_with_rank_0s(tmp_path, monkeypatch):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    plain = _mpirun(tmp_path, "plain")
    other = _mpirun(tmp_path, "other", OTHER_PARTITION)
    assert (tmp_path / "other.record").read_text().split() == ["False"]
    a, b = _columns(other), _columns(plain)
    for c in a:
        np.testing.assert_array_equal(a[c], b[c])
