"""tetcontact against CalculiX and Kratos on the same meshes (``benchmarks/run.py --peers``).

Four problems (``problems.py``): ``neo`` and ``neo10``, the Neo-Hookean two balls of tet4
and of tet10 against CalculiX's C3D4 and C3D10 (``calculix.py``), ``mortar``, two
deformable hemispheres by dual mortar against Kratos's ALM mortar (``kratos.py``) and
CalculiX's surface-to-surface penalty contact, and ``thermal``, a hot hemisphere pressed
onto a cold block (dual mortar with a gap conductance, steady heat) against CalculiX's
coupled temperature-displacement analysis with node-to-surface contact (``CalculiX``)
and surface-to-surface (``CalculiX S2S``); there also the heat flow across the contact
per step is compared (tetcontact: history.csv's pair heat flow; CalculiX: the RFL total
of the hot body's fixed-temperature nodes, which in steady state is the heat that
crosses the contact). Each problem is exported once (scenario and meshes); tetcontact
and each peer then run on it in child processes, one after the other, each at
``threads`` threads. For each code: wall time, CPU time (the child's user + system time,
``RUSAGE_CHILDREN``), the contact force per step (tetcontact: history.csv's force; a peer:
minus the driven nodes' total reaction, which balances it), the load average before and
after; and for each peer the ratios to tetcontact (time, CPU, force per step) and whether
the forces agree within AGREE (the relative difference the two discretisations of the
same mesh leave: contact enforcement, material form; measured in docs/performance.md,
"Peers"). A peer that is not installed is skipped with one line.
"""

from __future__ import annotations

import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from peers import calculix, kratos
from peers.problems import Case, export

ROOT = Path(__file__).resolve().parents[2]
AGREE = 0.05  # relative force difference [-] above which a peer's deck is suspect
MIN_FORCE = 1.0  # [N] steps with a smaller tetcontact force are not compared


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd: list[str], cwd: Path, env: dict) -> dict:
    """Run ``cmd``; wall [s], CPU [s] (children's user + system), exit code, output."""
    load0 = os.getloadavg()[0]
    c0, t0 = _cpu(), time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    return {"wall": wall, "cpu": cpu, "exit": p.returncode, "stdout": p.stdout,
            "stderr": p.stderr, "load": [load0, os.getloadavg()[0]]}


def _env(threads: int) -> dict:
    n = str(threads)
    return dict(os.environ, TETCONTACT_THREADS=n, OMP_NUM_THREADS=n, OPENBLAS_NUM_THREADS=n,
                CCX_NPROC_STIFFNESS=n, CCX_NPROC_EQUATION_SOLVER=n, CCX_NPROC_RESULTS=n,
                PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _tail(text: str) -> str:
    return " | ".join(text.strip().splitlines()[-3:])[-400:]


def run_tetcontact(case: Case, work: Path, threads: int) -> dict:
    """``tetcontact run`` on the case's scenario; forces per step from history.csv, as
    the force on the driven body (the peers' minus reaction of its driven nodes)."""
    out = work / "tetcontact"
    cmd = [sys.executable, "-c", "import sys; from tetcontact.cli import main; "
           "sys.exit(main(sys.argv[1:]))", "run", str(case.scenario), "-o", str(out),
           "--overwrite", "--quiet"]
    r = timed(cmd, work, _env(threads))
    res = {"wall": r["wall"], "cpu": r["cpu"], "exit": r["exit"], "load": r["load"]}
    if r["exit"]:
        res["error"] = _tail(r["stderr"])
        return res
    with open(out / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    key = next(k for k in rows[0] if k.endswith("force_x"))
    res["forces"] = [[float(row[key[:-1] + c]) for c in "xyz"] for row in rows]
    heat = [k for k in rows[0] if k.endswith("heat_flow")]
    if heat:  # the pair's heat flow, first body to second: the problem's hot to cold
        res["heat_flows"] = [float(row[heat[0]]) for row in rows]
    summary = json.loads((out / "summary.json").read_text())
    res["slave"] = (summary.get("contact") or {}).get("slave")  # mortar: the chosen slave
    if res["slave"] not in (None, case.driven):  # history.csv: the force on the slave
        res["forces"] = [[-f for f in row] for row in res["forces"]]
    res["force_on"] = case.driven
    control = summary.get("step_control")
    if control:
        res["newton_per_step"] = [sum(s) for s in control["newton_iterations"]]
    if summary.get("contact_iterations") is not None:
        res["contact_iterations"] = summary["contact_iterations"]
    return res


def run_calculix(case: Case, work: Path, threads: int, slave: str,
                 contact: str = "NODE TO SURFACE") -> dict:
    """CalculiX on ``case`` (``neo``, ``neo10``: the rigid target deck; ``mortar``: two bodies;
    ``thermal``: the coupled deck with ``contact``)."""
    if case.name == "thermal":
        return _run_calculix_thermal(case, work, threads, slave, contact)
    inp = work / f"{case.name}_ccx.inp"
    if any(b.rigid for b in case.bodies):
        calculix.write_deck(case, inp)
        settings = calculix.settings(case)
    else:
        calculix.write_mortar_deck(case, inp, slave)
        settings = calculix.mortar_settings(case, slave)
    r = timed(calculix.command(inp), work, _env(threads))
    res = {"wall": r["wall"], "cpu": r["cpu"], "exit": r["exit"], "load": r["load"],
           "settings": settings}
    dat = inp.with_suffix(".dat")
    forces = calculix.read_forces(dat) if dat.exists() else []
    if r["exit"] or len(forces) != case.steps or "*ERROR" in r["stdout"]:
        res["error"] = _tail(r["stdout"] + r["stderr"])
    res["forces"] = [[-f for f in row] for row in forces]
    return res


def _run_calculix_thermal(case: Case, work: Path, threads: int, slave: str,
                          contact: str) -> dict:
    inp = work / f"thermal_{contact.split()[0].lower()}_ccx.inp"
    calculix.write_thermal_deck(case, inp, slave, contact)
    r = timed(calculix.command(inp), work, _env(threads))
    res = {"wall": r["wall"], "cpu": r["cpu"], "exit": r["exit"], "load": r["load"],
           "settings": calculix.thermal_settings(case, slave, contact)}
    dat = inp.with_suffix(".dat")
    times = [k * case.dt for k in range(1, case.steps + 1)]
    hot = 1 + [b.name for b in case.bodies].index(case.driven)
    forces = calculix.read_step_totals(dat, "force", f"D{hot}", times) if dat.exists() else []
    heat = calculix.read_step_totals(dat, "heat generation", f"T{hot}", times) \
        if dat.exists() else []
    if r["exit"] or len(forces) != case.steps or len(heat) != case.steps \
            or "*ERROR" in r["stdout"]:
        res["error"] = _tail(r["stdout"] + r["stderr"])
    res["forces"] = [[-f for f in row] for row in forces]
    res["heat_flows"] = [row[0] for row in heat]  # into the hot body at its fixed nodes
    return res


def run_kratos(case: Case, work: Path, threads: int, slave: str) -> dict:
    params = kratos.write_input(case, work, slave)
    r = timed(kratos.command(params, case.driven), work, _env(threads))
    res = {"wall": r["wall"], "cpu": r["cpu"], "exit": r["exit"], "load": r["load"],
           "settings": kratos.settings(case, slave)}
    line = [x for x in r["stdout"].splitlines() if x.startswith("RESULT ")]
    if r["exit"] or not line:
        res["error"] = _tail(r["stderr"] or r["stdout"])
        return res
    out = json.loads(line[-1][7:])
    res["forces"] = [[-f for f in row] for row in out["forces"]]
    res["newton_per_step"] = out["iterations"]
    res["unconverged_steps"] = [k + 1 for k, n in enumerate(out["iterations"])
                                if n >= kratos.MAX_ITERATIONS]
    if res["unconverged_steps"]:
        res["error"] = f"Newton not converged in steps {res['unconverged_steps']}"
    return res


def compare(tc: dict, peer: dict, axis: int = 0) -> dict:
    """Ratios peer / tetcontact: wall, CPU and the force component ``axis`` per step; the
    largest relative force difference over the steps with a force above MIN_FORCE; with
    heat flows (problem ``thermal``) their ratios and largest difference as well, and
    ``agree`` then needs both within AGREE."""
    out = {"wall_ratio": peer["wall"] / tc["wall"], "cpu_ratio": peer["cpu"] / tc["cpu"]}
    a, b = tc.get("forces", []), peer.get("forces", [])
    out["force_ratio"] = [q[axis] / p[axis] if abs(p[axis]) >= MIN_FORCE else None
                          for p, q in zip(a, b, strict=False)]  # a failed peer: fewer
    diffs = [abs(r - 1.0) for r in out["force_ratio"] if r is not None]
    out["max_force_difference"] = max(diffs) if diffs else None
    out["agree"] = bool(diffs) and len(a) == len(b) and max(diffs) <= AGREE
    if "heat_flows" in tc:
        qa, qb = tc["heat_flows"], peer.get("heat_flows", [])
        out["heat_ratio"] = [y / x if x != 0.0 else None for x, y in zip(qa, qb, strict=False)]
        hd = [abs(r - 1.0) for r in out["heat_ratio"] if r is not None]
        out["max_heat_difference"] = max(hd) if hd else None
        out["agree"] = out["agree"] and bool(hd) and len(qa) == len(qb) and max(hd) <= AGREE
    return out


CCX = ("CalculiX", calculix.available, "ccx not on PATH")
KRATOS = ("Kratos", kratos.available, f"no Kratos venv at {kratos.PYTHON}")
CCX_S2S = ("CalculiX S2S", calculix.available, "ccx not on PATH")
# the first: the peer of each
PEERS = {"neo": [CCX], "neo10": [CCX], "mortar": [KRATOS, CCX],
         "thermal": [CCX, CCX_S2S]}
PROBLEMS = tuple(PEERS)


def run_peers(smoke: bool, steps: int | None = None, threads: int = 1,
              problems=PROBLEMS, keep: Path | None = None) -> dict:
    """Each problem, tetcontact then its peers; prints one line per code and returns the
    records (``{problem: {"case", "tetcontact", PEER, PEER + "_vs_tetcontact"}}``).
    ``keep``: the directory for the decks and outputs (default: a temporary one)."""
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(keep) if keep else Path(tmp)
        for name in problems:
            work = base / name
            work.mkdir(parents=True, exist_ok=True)
            case = export(name, work, smoke=smoke, steps=steps)
            rec = {"case": {"steps": case.steps, "dt": case.dt, "smoke": smoke,
                            "threads": threads,
                            "bodies": {b.name: {"nodes": len(b.points), "tets": len(b.cells),
                                                "element": b.element, "rigid": b.rigid}
                                       for b in case.bodies}}}
            tc = rec["tetcontact"] = run_tetcontact(case, work, threads)
            _print(name, "tetcontact", tc, case.axis)
            slave = tc.get("slave") or case.driven
            for peer, found, why in PEERS[name]:
                if not found():
                    if not any(r.get("skipped") == why for r in rec.values()):
                        # one line per missing code (thermal's two CalculiX decks: one)
                        print(f"  {name:7s} {peer}: not installed ({why}; make peers): "
                              "skipped")
                    rec[peer] = {"skipped": why}
                    continue
                if "forces" not in tc:
                    print(f"  {name:7s} {peer}: not run (tetcontact failed)")
                    continue
                contact = "SURFACE TO SURFACE" if peer == "CalculiX S2S" else "NODE TO SURFACE"
                pr = (run_kratos(case, work, threads, slave) if peer == "Kratos"
                      else run_calculix(case, work, threads, slave, contact))
                rec[peer] = pr
                _print(name, peer, pr, case.axis)
                if "forces" in pr:
                    _report(name, peer, rec.setdefault(f"{peer}_vs_tetcontact",
                                                       compare(tc, pr, case.axis)))
            results[name] = rec
    return results


def _report(name: str, peer: str, cmp: dict) -> None:
    ratios = ", ".join("-" if r is None else f"{r:.4f}" for r in cmp["force_ratio"])
    force = cmp["max_force_difference"]
    heat = "heat_ratio" in cmp
    # the verdict of each quantity (``agree`` needs every one within AGREE)
    words = "agree" if cmp["agree"] else "DISAGREE"
    if heat:
        words = ("force agrees" if force is not None and force <= AGREE else
                 "force DISAGREES")
    print(f"  {name:7s} {peer} / tetcontact: wall {cmp['wall_ratio']:.2f}, CPU "
          f"{cmp['cpu_ratio']:.2f}; force per step {ratios}; {words} (max difference "
          f"{(force or float('nan')) * 100:.2f} %, limit {AGREE * 100:g} %)", flush=True)
    if heat:
        q = ", ".join("-" if r is None else f"{r:.4f}" for r in cmp["heat_ratio"])
        hd = cmp["max_heat_difference"]
        verdict = "agrees" if hd is not None and hd <= AGREE else "DISAGREES"
        print(f"  {name:7s} {peer} / tetcontact: heat flow per step {q}; heat flow {verdict} "
              f"(max difference {(hd or float('nan')) * 100:.2f} %, limit {AGREE * 100:g} %)",
              flush=True)


def _print(name: str, code: str, r: dict, axis: int = 0) -> None:
    f = r.get("forces") or [[float("nan")] * 3]
    q = f"  last heat flow {r['heat_flows'][-1]:10.5g} W" if r.get("heat_flows") else ""
    print(f"  {name:7s} {code:10s} wall {r['wall']:8.2f} s  CPU {r['cpu']:8.2f} s  "
          f"load {r['load'][0]:.2f}-{r['load'][1]:.2f}  last force_{'xyz'[axis]} "
          f"{f[-1][axis]:12.5g} N{q}  {r.get('error', '')}", flush=True)
