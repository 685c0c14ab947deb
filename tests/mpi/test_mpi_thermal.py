"""Thermomechanical runs (``run.thermal``) on 2 ranks against the serial run.

Coarse copies of the two thermal examples: ``examples/mould.toml`` (a deformable part
against a moving rigid mould at a fixed temperature: node-to-surface contact heat) and
``examples/thermal_blocks.toml`` (two deformable blocks: mortar contact heat), both
with thermal expansion (staggered passes), transient, and the mould also steady. The
serial run solves the heat with SuperLU; the 2-rank run assembles each rank's own
elements, facets and multiplier nodes and solves with PETSc's CG + GAMG on the
mechanics' node partition. Asked: the pair's heat flow and forces within 1e-6 of their
largest, the same contact node sets at every step and the contact pressures within
1e-6, every node's temperature at every step within 1e-8 of the serial one
(relative), the heat flux of every cell within 1e-6, and each rank's VTU piece carrying
the temperature of its nodes and the heat flux of its own cells. A run stopped at step
2 and resumed on 2 ranks repeats the uninterrupted one bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run

import tetcontact
from tetcontact.io.read_results import read_vtu
from tetcontact.io.results import pvtu_pieces

pytestmark = requires_mpi

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _mould(mode: str) -> str:
    """examples/mould.toml coarser (part h = 5 mm) and shorter (3 steps); steady: the
    part's floor cooled by convection (insulated, it would reach the mould's
    temperature and carry no heat); "friction": transient, the mould sliding 2 um/s
    with friction = 0.3 (the frictional heat of each rank's own nodes)."""
    text = (EXAMPLES / "mould.toml").read_text()
    text = text.replace("steps = 6", "steps = 3").replace("snapshots = [1.0, 6.0]",
                                                          "snapshots = [3.0]")
    text = text.replace("size = 0.0025", "size = 0.005")
    if mode == "friction":
        text = text.replace('formulation = "frictionless"',
                            'formulation = "coulomb"\nfriction = 0.3')
        text = text.replace("velocity = { x = 0.0, y = 0.0, z = [[",
                            "velocity = { x = 2.0e-6, y = 0.0, z = [[")
        mode = "transient"
    if mode == "steady":
        text = text.replace("[[contact]]", """[[bodies.thermal]]
select = { group = "zmin" }
convection = { h = 500.0, T_inf = 293.15 }

[[contact]]""")
    return text.replace('thermal = "transient"', f'thermal = "{mode}"')


def _blocks(mode: str) -> str:
    """examples/thermal_blocks.toml coarser (h = 5 mm both) and shorter (3 steps);
    "friction": transient, the hot block's top also moved 2 um/s along x with
    friction = 0.3 (the mortar pair's frictional heat of each rank's own multiplier
    nodes)."""
    text = (EXAMPLES / "thermal_blocks.toml").read_text()
    text = text.replace("steps = 8", "steps = 3\nsnapshots = [1.5]").replace("size = 0.004",
                                                                     "size = 0.005")
    if mode == "friction":
        text = text.replace("velocity = { x = 0.0, y = 0.0, z = -2.0e-7 }",
                            "velocity = { x = 2.0e-6, y = 0.0, z = -2.0e-7 }")
        text = text.replace('formulation = "mortar"', 'formulation = "mortar"\nfriction = 0.3')
        mode = "transient"
    return text.replace('thermal = "transient"', f'thermal = "{mode}"')


CASES = [pytest.param(_mould, "transient", "part", "contact", id="mould-transient"),
         pytest.param(_mould, "steady", "part", "contact", id="mould-steady"),
         pytest.param(_mould, "friction", "part", "contact", id="mould-coulomb"),
         pytest.param(_blocks, "transient", "hot", "contact_pressure",
                      id="blocks-mortar-transient"),
         pytest.param(_blocks, "friction", "hot", "contact_pressure",
                      id="blocks-mortar-coulomb")]


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300))


@pytest.mark.slow
@pytest.mark.parametrize(("case", "mode", "contact_body", "contact_array"), CASES)
def test_thermal_two_ranks_agree_with_serial(tmp_path: Path, case, mode: str,
                                             contact_body: str, contact_array: str):
    scenario = tmp_path / "case.toml"
    scenario.write_text(case(mode))
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        assert "warning" not in r.stderr, (label, r.stderr)  # the figures read the pieces
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    assert par.summary["distribution"]["parts"] == 2
    assert par.summary["thermal"]["passes"] == ref.summary["thermal"]["passes"]
    assert ref.summary["thermal"]["passes"] > 3  # the expansion staggers the steps
    column = ref.summary["thermal"]["heat_flow_column"]
    pair = column[:-len("_heat_flow")]
    q_ref, q = ref.history[column], par.history[column]
    assert np.abs(q_ref).max() > 1.0  # watts: heat crosses the contact
    assert _rel(q_ref, q) <= 1e-6
    heat = ref.summary["thermal"].get("frictional_heat_column")
    assert (heat is not None) == (mode == "friction")
    if heat is not None:
        assert np.abs(ref.history[heat]).max() > 1e-3  # watts
        assert _rel(ref.history[heat], par.history[heat]) <= 1e-6
    cols = [f"{pair}_force_{c}" for c in "xyz"]
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    assert np.abs(F_ref).max() > 1.0
    assert _rel(F_ref, F) <= 1e-6
    nodes = f"{pair}_contact_nodes"
    assert list(par.history[nodes]) == list(ref.history[nodes])
    for i in range(len(ref.body(contact_body).files)):
        a = ref.body(contact_body).arrays(i)[contact_array]
        b = par.body(contact_body).arrays(i)[contact_array]
        np.testing.assert_array_equal(np.flatnonzero(a), np.flatnonzero(b))
        # the pressure of every piece at every step (a worker's were those of its first
        # written step: its surface fields were kept from step to step)
        pa = ref.body(contact_body).arrays(i)["contact_pressure"]
        pb = par.body(contact_body).arrays(i)["contact_pressure"]
        assert np.abs(pa - pb).max() <= 1e-6 * max(np.abs(pa).max(), 1.0), i
    thermal = [n for n, b in ref.bodies.items() if b.kind == "deformable"]
    for name in thermal:
        files = par.body(name).files
        assert [f.suffix for f in files] == [".pvtu"] * 4, name  # step 0 included
        for i in range(len(files)):
            a, b = ref.body(name).arrays(i), par.body(name).arrays(i)
            assert _rel(a["temperature"], b["temperature"]) <= 1e-8, (name, i)
            if i:
                assert np.ptp(a["temperature"]) > 1.0  # the field has moved
                assert _rel(a["heat_flux"], b["heat_flux"]) <= 1e-6, (name, i)
        # each rank's piece: the temperature of its nodes, the heat flux of its cells
        cells = 0
        for piece in pvtu_pieces(files[-1]):
            m = read_vtu(files[-1].parent / piece)
            ids = np.asarray(m.point_data["node_id"], dtype=np.int64)
            assert _rel(ref.body(name).arrays(-1)["temperature"][ids],
                        np.asarray(m.point_data["temperature"])) <= 1e-8
            assert m.cell_data["heat_flux"][0].shape == (len(m.cells[0].data), 3)
            cells += len(m.cells[0].data)
        assert cells == len(read_vtu(ref.body(name).files[-1]).cells[0].data)
    assert list((tmp_path / "petsc2" / "figures").glob("temperature_t*.png"))  # from pieces


# every rank fails before step 2's mechanics (the temperature of step 1 is saved)
FAIL_AT_STEP_2 = """
from tetcontact.errors import RunFailure
from tetcontact.stepping import thermomechanics
_advance = thermomechanics.ThermoStepper.advance
def advance(self):
    if self.step + 1 == 2:
        raise RunFailure("injected failure at step 2")
    return _advance(self)
thermomechanics.ThermoStepper.advance = advance
"""


@pytest.mark.slow
def test_thermal_two_ranks_resume_bit_for_bit(tmp_path: Path):
    """A 2-rank thermal run stopped at step 2 and resumed on 2 ranks: the temperatures
    (saved whole, every rank's) and the heat flows of the uninterrupted run, bit for
    bit."""
    from mpi_launch import wrapper

    scenario = tmp_path / "case.toml"
    scenario.write_text(_mould("transient"))
    full, out = tmp_path / "full", tmp_path / "out"
    r = run(["run", str(scenario), "-o", str(full), "--quiet"], ranks=2)
    assert r.returncode == 0, r.stderr
    r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=2,
            script=wrapper(tmp_path, None, FAIL_AT_STEP_2))
    assert r.returncode == 3, r.stderr
    assert len(tetcontact.read_results(out).history) == 1
    r = run(["run", str(scenario), "-o", str(out), "--quiet", "--resume"], ranks=2)
    assert r.returncode == 0, r.stderr
    a, b = tetcontact.read_results(full), tetcontact.read_results(out)
    column = a.summary["thermal"]["heat_flow_column"]
    np.testing.assert_array_equal(a.history[column], b.history[column])
    assert a.summary["thermal"]["passes"] == b.summary["thermal"]["passes"]
    for i in range(len(a.body("part").files)):
        for key in ("temperature", "heat_flux", "displacement"):
            np.testing.assert_array_equal(a.body("part").arrays(i)[key],
                                          b.body("part").arrays(i)[key])
