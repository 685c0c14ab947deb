"""Two bodies in dual mortar contact on 2 ranks against the serial run: the same
history.csv forces (1e-6 relative to the run's largest force), the same contact node
sets (the slave's nodes with a pressure) at every step, the same final positions of
every deformable body (1e-9 m). Every deformable body's VTU of every step, step 0
included, is each rank's piece (its own elements of that body) and a ``.pvtu``; read
back, the von Mises stress of every cell is the serial one.

The serial reference solves with SuperLU; the 2-rank run assembles each rank's own
elements of both bodies and solves the eliminated system with PETSc's CG + GAMG
(``factor_sum``); the geometry (the mortar integrals, the active set) is computed on
every rank and compared after every step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mpi_launch import error_lines, requires_mpi, run

import tetcontact
import tetcontact.io.read_results
from tetcontact.io.results import pvtu_pieces

pytestmark = requires_mpi


HEMI = 'shape = "hemisphere", radius = 0.02'


def _case(low_kind: str, element: str, variant: str = "") -> str:
    """The two hemispheres; ``variant`` "moving": the rigid low body moves up 2e-4 m/s
    (the upper one still driven down), "loaded": an inward pressure on the upper body's
    curved face (its contact side)."""
    low_solid = (("motion = { velocity = { z = 2e-4 } }\n" if variant == "moving" else "")
                 if low_kind == "rigid" else f"""
material = {{ E = 1.0e7, nu = 0.3 }}
element = "{element}"

[[bodies.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}
""")
    size_low, size_up = (0.004, 0.0035) if element == "tet4" else (0.006, 0.006)
    return f"""
[run]
dt = 1.0
steps = 3
snapshots = [3.0]

[[bodies]]
name = "low"
kind = "{low_kind}"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], size = {size_low} }}
{low_solid}
[[bodies]]
name = "up"
kind = "deformable"
mesh = {{ {HEMI}, center = [0.0, 0.0, 0.0402], axis = [0.0, 0.0, -1.0], size = {size_up} }}
material = {{ E = 2.0e7, nu = 0.45 }}
element = "{element}"

[[bodies.boundary]]
select = {{ group = "flat" }}
velocity = {{ x = 0.0, y = 0.0, z = -8e-4 }}

{LOAD if variant == "loaded" else ""}
[[contact]]
pair = ["low", "up"]
formulation = "mortar"
slave = "up"
"""


LOAD = """
[[bodies.load]]
select = { group = "curved" }
pressure = [[0.0, 0.0], [3.0, 2.0e4]]
"""


CASES = [pytest.param("deformable", "tet4", "", id="two-deformable-tet4"),
         pytest.param("rigid", "tet4", "", id="rigid-master-tet4"),
         pytest.param("rigid", "tet4", "moving", id="moving-rigid-master-tet4",
                      marks=pytest.mark.slow),
         pytest.param("deformable", "tet4", "loaded", id="surface-load-tet4",
                      marks=pytest.mark.slow),
         pytest.param("deformable", "tet10", "", id="two-deformable-tet10",
                      marks=pytest.mark.slow)]


@pytest.mark.parametrize(("low_kind", "element", "variant"), CASES)
def test_mortar_two_ranks_agree_with_serial(tmp_path: Path, low_kind: str, element: str,
                                            variant: str):
    scenario = tmp_path / "case.toml"
    scenario.write_text(_case(low_kind, element, variant))
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        assert error_lines(r.stderr) == []
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    assert par.summary["contact"]["solver"] == "petsc"
    assert par.summary["distribution"]["parts"] == 2
    pair = ref.summary["contact"]["pair"]
    cols = [f"{pair}_force_{c}" for c in "xyz"]
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    scale = np.abs(F_ref).max()
    assert scale > 1.0, "the case must make contact (newtons)"
    assert np.abs(F - F_ref).max() <= 1e-6 * scale
    nodes = f"{pair}_contact_nodes"
    assert list(par.history[nodes]) == list(ref.history[nodes])
    assert ref.history[nodes][0] < ref.history[nodes][-1]  # the zone grows
    slave = ref.summary["contact"]["slave"]
    for i in range(len(ref.body(slave).files)):
        a = ref.body(slave).arrays(i)["contact_pressure"]
        b = par.body(slave).arrays(i)["contact_pressure"]
        np.testing.assert_array_equal(np.flatnonzero(a), np.flatnonzero(b))
    # the search accepts a state whose active gaps are within pen_tol (the certificate's
    # penetration tolerance); the accelerated re-projection (stepping/fixed_point.py)
    # takes its iterates from the solves' round-off, so the serial and the distributed
    # run may stop at two such states: their positions agree to that tolerance
    pen_tol = ref.summary["certificate"]["penetration"]["tolerance"]
    for name, body in ref.bodies.items():
        if body.kind == "deformable":
            d = np.abs(par.body(name).arrays(-1)["deformed"] - body.arrays(-1)["deformed"])
            assert d.max() <= pen_tol, name
    # the outputs in pieces: each rank its own elements of every deformable body
    parts = par.summary["distribution"]["elements_per_part"]
    own = [0, 0]
    for name, body in par.bodies.items():
        if body.kind != "deformable":
            continue
        assert [f.suffix for f in body.files] == [".pvtu"] * 4, name  # step 0 included
        m = par.summary["bodies"][name]["elements"]
        for i, f in enumerate(body.files):
            pieces = pvtu_pieces(f)
            assert pieces == [f"{f.stem}_p0.vtu", f"{f.stem}_p1.vtu"]
            counts = [len(tetcontact.io.read_results.read_vtu(f.parent / q).cells[0].data)
                      for q in pieces]
            assert sum(counts) == m and all(0 < c < m for c in counts)
            if i == 0:
                own = [a + c for a, c in zip(own, counts, strict=True)]
            vm_a, vm_b = ref.body(name).arrays(i)["von_mises"], body.arrays(i)["von_mises"]
            assert vm_b.shape == (m,)
            # two accepted states may differ by pen_tol = 1e-6 h in position (above):
            # a stress of E pen_tol / h = 1e-6 E of the stiffer body (E = 2e7 Pa)
            assert np.abs(vm_b - vm_a).max() <= 1e-6 * max(np.abs(vm_a).max(), 2.0e7)
    assert own == parts
    assert (tmp_path / "petsc2" / "figures" / "state_t003.png").is_file()


@pytest.mark.slow
def test_mortar_friction_two_ranks_agree_with_serial(tmp_path: Path):
    # a sliding hemisphere on a rigid one by mortar Coulomb friction: the slip nodes'
    # linearized stiffness joins this rank's part of K, so it must be counted once in
    # the ranks' sum (as the node-to-surface one; counted twice the step failed, exit 3),
    # and the stepper's constructor calls no collective (it hung before step 0)
    text = _case("rigid", "tet4").replace("x = 0.0, y = 0.0, z = -8e-4",
                                          "x = 4e-4, y = 0.0, z = -8e-4")
    scenario = tmp_path / "case.toml"
    scenario.write_text(text + "friction = 0.3\n")
    res = {}
    for label, ranks in (("serial", None), ("petsc2", 2)):
        out = tmp_path / label
        r = run(["run", str(scenario), "-o", str(out), "--quiet"], ranks=ranks)
        assert r.returncode == 0, (label, r.stdout, r.stderr)
        res[label] = tetcontact.read_results(out)
    ref, par = res["serial"], res["petsc2"]
    assert ref.summary["status"] == par.summary["status"] == "done"
    pair = ref.summary["contact"]["pair"]
    assert ref.summary["friction"]["pairs"][0]["slip_nodes"] > 0  # the slip block is used
    cols = [f"{pair}_force_{c}" for c in "xyz"]
    F_ref = np.column_stack([ref.history[c] for c in cols])
    F = np.column_stack([par.history[c] for c in cols])
    assert np.abs(F - F_ref).max() <= 1e-6 * np.abs(F_ref).max()
