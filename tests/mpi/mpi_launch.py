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

