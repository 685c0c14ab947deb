"""Helpers of the MPI tests: scenarios, launching ``tetcontact run`` serially and under
``mpirun -n P``, and wrappers that make one rank fail (no test hook in the package: the
wrapper replaces a function on the chosen rank, then calls ``tetcontact.cli.main``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"


def mpi_skip_reason() -> str | None:
    """Why the MPI tests cannot run here, or None."""
    import importlib.util

    if shutil.which("mpirun") is None:
        return "mpirun not found (make mpi installs Debian's Open MPI and PETSc)"
    for mod in ("mpi4py", "petsc4py"):
        if importlib.util.find_spec(mod) is None:
            return f"{mod} not installed (make mpi)"
    return None


requires_mpi = [pytest.mark.mpi,
                pytest.mark.skipif(mpi_skip_reason() is not None,
                                   reason=mpi_skip_reason() or "")]


def scenario_text(formulation: str = "paper", element: str = "tet4", steps: int = 3,
                  solver: str = "auto", size: float = 0.004,
                  material: str = "E = 1e7, nu = 0.3") -> str:
    """A hemisphere (R = 20 mm, 0.2 mm above a rigid box) pressed 0.6 mm a step onto
    it: contact from step 1, a contact zone of several elements by step 3. ``material``
    the source's material table's fields."""
    return f"""
[run]
formulation = "{formulation}"
dt = 1.0
steps = {steps}
solver = "{solver}"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.006 }}

[source]
material = {{ {material} }}
element = "{element}"

[source.mesh]
shape = "hemisphere"
center = [0.0, 0.0, 0.0202]
radius = 0.02
axis = [0.0, 0.0, -1.0]
size = {size}

[[source.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = -6e-4 }}
"""


def plate_case(material: str = "") -> str:
    """A load-controlled rigid plate (a z force, then moved along x) on a block with
    Coulomb friction (tests/stepping/test_rigid_load_friction.py's case, coarser);
    ``material``: more fields of the block's material (``', model = "neo-hookean"'``).
    The plate is flat: its facets share one normal, so a node's closest point on an
    edge between two of them has one normal whichever facet the search returns."""
    bottom = "{ point = [0.0, 0.0, -0.02], normal = [0.0, 0.0, -1.0] }"
    return f"""
[run]
dt = 1.0
steps = 4

[[bodies]]
name = "punch"
kind = "rigid"
mesh = {{ shape = "box", lower = [-0.03, -0.03, 0.0005], upper = [0.03, 0.03, 0.005], size = 0.01 }}
motion = {{ velocity = {{ x = [[0.0, 0.0], [2.0, 0.0], [2.0, 1e-3]], y = 0.0 }} }}
load = {{ force = {{ z = [[0.0, 0.0], [1.0, -50.0], [4.0, -200.0]] }} }}

[[bodies]]
name = "block"
kind = "deformable"
mesh = {{ shape = "box", lower = [-0.02, -0.02, -0.02], upper = [0.02, 0.02, 0.0], size = 0.008 }}
material = {{ E = 1.0e7, nu = 0.3{material} }}
element = "tet4"

[[bodies.boundary]]
select = {{ surface = true, halfspace = {bottom} }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

[[contact]]
pair = ["block", "punch"]
formulation = "frictionless"
friction = 0.3
"""


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    return env


def run(args: list[str], ranks: int | None = None, script: Path | None = None,
        timeout: float = 240.0, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``tetcontact ARGS`` (``script`` instead of the command: a wrapper), serially when
    ``ranks`` is None, else under ``mpirun -n ranks``."""
    entry = [str(script)] if script else ["-m", "tetcontact.cli"]
    cmd = [sys.executable, *entry, *args]
    if ranks is not None:
        cmd = ["mpirun", "-n", str(ranks), "--oversubscribe", *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=environment(), cwd=cwd)


def wrapper(tmp: Path, rank: int | None, patch: str) -> Path:
    """A script that runs ``patch`` (Python source, may use ``RANK``) on ``rank`` (None:
    every rank) and then ``tetcontact.cli.main``."""
    path = tmp / f"wrap_{rank}.py"
    path.write_text(f"""
import os, sys
RANK = int(os.environ.get("OMPI_COMM_WORLD_RANK", "0"))
if {"True" if rank is None else f"RANK == {rank}"}:
{_indent(patch)}
from tetcontact.cli import main
sys.exit(main())
""")
    return path


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.strip().splitlines())


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("tetcontact: error:")]


def history(out: Path):
    import tetcontact

    return tetcontact.read_results(out).history

