"""Signals while Gmsh meshes, with a cold mesh cache (nothing cached: Gmsh really runs).

Before: ``gmsh.initialize()`` reset SIGTERM to the default action at C level, so SIGTERM
killed the run with exit 143 and no message; SIGINT waited for Gmsh to return (40 s and
more). Now meshing runs in a child process and both stop the run at once with exit 130.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[2] / "src")

# The source ball takes Gmsh about a minute (~700 000 tets); the signal comes while it runs.
CASE = """
[run]
formulation = "paper"
dt = 1.0
steps = 2
solver = "superlu"

[target]
mesh = { shape = "box", lower = [-0.1, -0.1, -0.02], upper = [0.1, 0.1, 0.0], size = 0.02 }

[source]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.051], radius = 0.05, size = 0.0015 }
material = { E = 5.0e7, nu = 0.3 }

[[source.boundary]]
select = { surface = true, halfspace = { point = [0.0, 0.0, 0.09], normal = [0.0, 0.0, 1.0] } }
velocity = { x = 0.0, y = 0.0, z = -0.001 }
"""


_HAS_PROC_CHILDREN = Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists()


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except (FileNotFoundError, ProcessLookupError):
        return []


def _alive(pid: int) -> bool:
    try:  # a zombie (state Z) waiting for a reaper counts as gone
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def _start(tmp_path: Path) -> tuple[subprocess.Popen, Path, int | None]:
    """Start the run; return once Gmsh meshes the ball (the box is cached), with the pid
    of the meshing child process (None if there is none)."""
    (tmp_path / "case.toml").write_text(CASE)
    cache = tmp_path / "cache"  # cold: a fresh folder
    env = dict(os.environ, TETCONTACT_CACHE=str(cache), PYTHONPATH=SRC)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "tetcontact.cli", "run",
                             str(tmp_path / "case.toml"), "-o", str(out), "--quiet"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and proc.poll() is None:
        if list(cache.glob("box-*.msh")):
            time.sleep(0.5)  # well inside the ball's meshing
            kids = _children(proc.pid)
            return proc, out, kids[0] if kids else None
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"the run never started meshing the ball: {proc.communicate()}")


@pytest.mark.skipif(not _HAS_PROC_CHILDREN, reason="needs Linux /proc/PID/task/TID/children")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_while_meshing_stops_at_once_with_exit_130(tmp_path, sig):
    proc, out, child = _start(tmp_path)
    t0 = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    waited = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert waited < 10, waited  # not after Gmsh finished
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"tetcontact: error: interrupted by {sig.name} while meshing"), err
    assert not (out / "summary.json").exists()  # nothing ran; nothing claims to be running
    assert child is not None and not _alive(child)  # the meshing child is gone


@pytest.mark.skipif(not _HAS_PROC_CHILDREN, reason="needs Linux /proc/PID/task/TID/children")
def test_meshing_child_exits_when_the_run_is_killed(tmp_path):
    proc, _, child = _start(tmp_path)
    assert child is not None
    proc.kill()
    proc.communicate(timeout=60)
    t0 = time.monotonic()
    while _alive(child) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not _alive(child)
