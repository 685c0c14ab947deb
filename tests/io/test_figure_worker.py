"""The background figure process: draws in order, reports errors, needs no main guard."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from tetcontact.io.figure_worker import BackgroundFigures, FigureError

ROOT = Path(__file__).resolve().parents[2]


def test_jobs_are_drawn_in_order_and_errors_come_back_in_place(tmp_path):
    bg = BackgroundFigures()
    try:
        t = np.arange(4.0)
        f = np.ones((4, 3))
        bg.submit("plot_force", tmp_path / "a.png", t, f, t)
        bg.submit("plot_force", tmp_path / "b.png", t, f[:2], t)  # shapes do not match
        bg.submit("plot_force", tmp_path / "c.png", t, f, t)
        a, b, c = bg.results()
        assert a == c == ["|F|", "Fx", "Fy", "Fz",
                      "contact nodes (right axis)"]  # the legend drawn
        assert isinstance(b, FigureError)
        assert (tmp_path / "a.png").stat().st_size > 1000
        assert (tmp_path / "c.png").stat().st_size > 1000
        assert bg.results() == []
    finally:
        bg.close()


def test_a_script_without_main_guard_draws_its_snapshots(tmp_path):
    # a multiprocessing child would re-run this script's top level; the worker does not
    case = tmp_path / "case.toml"
    case.write_text("""\
[run]
formulation = "paper"
dt = 1.0
steps = 2
snapshots = [1.0, 2.0]
solver = "superlu"

[target]
mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }

[source]
mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.02 }
material = { E = 5.0e7, nu = 0.3 }

[[source.boundary]]
select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
velocity = { x = -0.002, y = 0.0, z = 0.0 }
""")
    script = tmp_path / "study.py"
    script.write_text(
        "from tetcontact.scenario import load_scenario\n"
        "from tetcontact.stepping.run import run_scenario\n"
        f"run_scenario(load_scenario({str(case)!r}), {str(tmp_path / 'out')!r}, quiet=True)\n"
        "print('ran once')\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("ran once") == 1
    for name in ("state_t001.png", "section_t001.png", "state_t002.png", "force.png"):
        assert (tmp_path / "out" / "figures" / name).stat().st_size > 10_000
