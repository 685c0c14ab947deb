"""``benchmarks/run.py --peers --smoke``: tetcontact, CalculiX and Kratos on the same coarse
meshes (docs/performance.md, "Peers"). Slow: three codes, three problems (about a minute)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from peers import calculix, kratos  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> dict:
    if not (calculix.available() or kratos.available()):
        pytest.skip("neither ccx nor the Kratos venv (.venv-peers) is installed: make peers")
    out = tmp_path_factory.mktemp("peers") / "peers.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--peers",
                        "--smoke", "--out", str(out)], capture_output=True, text=True, env=env,
                       cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    return {"json": json.loads(out.read_text()), "stdout": p.stdout}


def _check(rec: dict, peer: str, tol: float = 0.02) -> None:
    tc, pr, cmp = rec["tetcontact"], rec[peer], rec[f"{peer}_vs_tetcontact"]
    assert "error" not in tc and "error" not in pr, (tc.get("error"), pr.get("error"))
    steps = rec["case"]["steps"]
    assert len(tc["forces"]) == len(pr["forces"]) == steps == 2
    # both steps press (1 and 3 mm): a force of the same sign, growing, in both codes
    assert 0 < tc["forces"][0][0] < tc["forces"][1][0]
    assert cmp["agree"] and cmp["max_force_difference"] < tol, cmp
    assert all(r is not None for r in cmp["force_ratio"])
    for code in (tc, pr):
        assert code["wall"] > 0 and code["cpu"] > 0


def test_neo_hookean_against_calculix(smoke):
    if not calculix.available():
        pytest.skip("ccx is not installed (make peers)")
    _check(smoke["json"]["neo"], "CalculiX")


def test_neo_hookean_tet10_against_calculix(smoke):
    if not calculix.available():
        pytest.skip("ccx is not installed (make peers)")
    rec = smoke["json"]["neo10"]
    _check(rec, "CalculiX")
    assert rec["CalculiX"]["settings"]["element"] == "C3D10"
    assert rec["case"]["bodies"]["source"]["element"] == "tet10"


def test_mortar_against_kratos(smoke):
    if not kratos.available():
        pytest.skip(f"no Kratos venv at {kratos.PYTHON} (make peers)")
    rec = smoke["json"]["mortar"]
    _check(rec, "Kratos")
    assert rec["Kratos"]["unconverged_steps"] == []
    assert rec["Kratos"]["settings"]["slave"] == rec["tetcontact"]["slave"]


def test_mortar_against_calculix(smoke):
    if not calculix.available():
        pytest.skip("ccx is not installed (make peers)")
    rec = smoke["json"]["mortar"]
    _check(rec, "CalculiX", tol=0.03)  # penalty surface-to-surface: 1.7 % at step 1


def test_missing_peer_is_skipped_with_one_line(monkeypatch, capsys, tmp_path):
    import peers

    monkeypatch.setitem(peers.PEERS, "neo", [("CalculiX", lambda: None, "ccx not on PATH")])
    res = peers.run_peers(True, steps=1, problems=("neo",), keep=tmp_path)
    lines = [x for x in capsys.readouterr().out.splitlines() if "CalculiX" in x]
    assert lines == ["  neo     CalculiX: not installed (ccx not on PATH; make peers): skipped"]
    assert res["neo"]["CalculiX"] == {"skipped": "ccx not on PATH"}
    assert "forces" in res["neo"]["tetcontact"]


def test_thermal_against_calculix(smoke):
    """The hot hemisphere on the cold block at smoke size (the module's ``--peers
    --smoke`` run): tetcontact's dual mortar with a gap conductance against CalculiX's
    coupled temperature-displacement analysis (node-to-surface), the force and the heat
    flow across the contact per step within peers.AGREE; CalculiX's surface-to-surface
    variant is run and recorded, not required to agree (its heat flow is a third to a
    half of tetcontact's at this size: docs/validation_thermal.md, "A peer")."""
    import peers

    if not calculix.available():
        pytest.skip("ccx is not on PATH (the thermal peer is CalculiX; make peers)")
    rec = smoke["json"]["thermal"]
    tc, pr, cmp = rec["tetcontact"], rec["CalculiX"], rec["CalculiX_vs_tetcontact"]
    assert "error" not in tc and "error" not in pr, (tc.get("error"), pr.get("error"))
    assert len(tc["heat_flows"]) == len(pr["heat_flows"]) == rec["case"]["steps"] == 2
    # pressed 0.5 and 1 mm: the force along +z on the driven ball and the heat from the
    # hot ball into the cold block grow, in both codes
    for code in (tc, pr):
        assert 0 < code["forces"][0][2] < code["forces"][1][2]
        assert 0 < code["heat_flows"][0] < code["heat_flows"][1]
    assert cmp["agree"], cmp
    assert cmp["max_force_difference"] <= peers.AGREE
    assert cmp["max_heat_difference"] <= peers.AGREE
    assert pr["settings"]["contact"].startswith("NODE TO SURFACE")
    s2s = rec["CalculiX S2S"]
    assert "error" not in s2s and s2s["settings"]["contact"].startswith("SURFACE TO SURFACE")
    assert "max_heat_difference" in rec["CalculiX S2S_vs_tetcontact"]


def test_thermal_step_totals_read_the_last_increment_of_each_step(tmp_path):
    """CalculiX prints a total per increment; the step's value is its last at the step's
    end time, and a step without one ends the list."""
    dat = tmp_path / "x.dat"
    dat.write_text("\n total heat generation for set T1 and time  0.5000000E+00\n\n  1.0\n"
                   "\n total heat generation for set T1 and time  0.1000000E+01\n\n  2.0\n"
                   "\n total heat generation for set T1 and time  0.1000000E+01\n\n  3.0\n"
                   "\n total force (fx,fy,fz) for set D1 and time  0.1000000E+01\n\n"
                   "  1.0 2.0 3.0\n")
    assert calculix.read_step_totals(dat, "heat generation", "T1", [1.0, 2.0]) == [[3.0]]
    assert calculix.read_step_totals(dat, "force", "D1", [1.0]) == [[1.0, 2.0, 3.0]]


def test_thermal_without_ccx_is_skipped_with_one_line(monkeypatch, capsys, tmp_path):
    import peers

    monkeypatch.setitem(peers.PEERS, "thermal", [(p, lambda: None, why) for p, _, why in
                                                 peers.PEERS["thermal"]])
    res = peers.run_peers(True, steps=1, problems=("thermal",), keep=tmp_path)
    lines = [x for x in capsys.readouterr().out.splitlines() if "CalculiX" in x]
    assert lines == ["  thermal CalculiX: not installed (ccx not on PATH; make peers): skipped"]
    skipped = {"skipped": "ccx not on PATH"}
    assert res["thermal"]["CalculiX"] == res["thermal"]["CalculiX S2S"] == skipped
    assert len(res["thermal"]["tetcontact"]["heat_flows"]) == 1
