"""A small plate case shared by the output tests (no fixtures here)."""

from __future__ import annotations

from pathlib import Path

from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

# A ball (R = 20 mm) above a plate whose top face is at z = 0.1 m: a cut at z = 0 misses
# both bodies. Pressed 0.5 mm per step after a 0.5 mm gap.
PLATE = """\
[run]
formulation = "{formulation}"
dt = 1.0
steps = {steps}
snapshots = [0.0, 2.0, {steps}.0]
solver = "superlu"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, 0.08], upper = [0.03, 0.03, 0.1], size = 0.008 }}

[source]
mesh = {{ shape = "sphere", center = [0.0, 0.0, {zc}], radius = 0.02, size = 0.005 }}
material = {{ E = 1.0e6, nu = 0.3 }}
element = "{element}"

[[source.boundary]]
select = {{ surface = true, halfspace = {{ point = [0.0, 0.0, {zc}], normal = [0.0, 0.0, 1.0] }} }}
velocity = {{ x = 0.0, y = 0.0, z = {vz} }}
{extra}"""

ARRAYS = {"point": {"displacement", "contact", "contact_force", "contact_pressure", "gap"},
          "cell": {"von_mises"}}


def write_plate(folder: Path, formulation: str = "paper", steps: int = 3, vz: float = -0.0005,
                gap: float = 0.0005, element: str = "tet4", extra: str = "") -> Path:
    path = folder / "case.toml"
    path.write_text(PLATE.format(formulation=formulation, steps=steps, vz=vz,
                                 zc=0.1 + 0.02 + gap, element=element, extra=extra))
    return path


def run_plate(folder: Path, **kw) -> Path:
    out = folder / "out"
    run_scenario(load_scenario(write_plate(folder, **kw)), out, quiet=True)
    return out
