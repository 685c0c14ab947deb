"""The README's Python examples run as written."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_parameter_study_example_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- parameter-study -->\n```python\n(.*?)```", text, re.S)
    assert block, "the README lost its parameter-study example"
    (tmp_path / "study.py").write_text(block.group(1))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"),
               TETCONTACT_CACHE=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "study.py"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    forces = [float(x) for x in re.findall(r"F_z = ([-0-9.e+]+) N", r.stdout)]
    assert len(forces) == 3 and all(f > 0 for f in forces)
    assert forces[1] / forces[0] == pytest.approx(10, rel=1e-9)
    claimed = re.search(r"It prints F_z = (\S+), (\S+) and (\S+) N", text)
    assert claimed and [float(x) for x in claimed.groups()] == [
        float(f"{f:.4g}") for f in forces]
    for E in ("1e+06", "1e+07", "1e+08"):
        assert (tmp_path / "results" / f"study_E{E}" / "summary.json").is_file()


def test_mortar_example_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- mortar-example -->\n```python\n(.*?)```", text, re.S)
    assert block, "the README lost its mortar example"
    (tmp_path / "mortar.py").write_text(block.group(1))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    r = subprocess.run([sys.executable, "mortar.py"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    claimed = re.search(r"It prints (F_z on the slave = \S+ N, on the master = \S+ N)", text)
    assert claimed and claimed.group(1) in r.stdout
