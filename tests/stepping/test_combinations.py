"""What runs with what: every cell of {linear, Neo-Hookean} x {frictionless, mu > 0} x
{rigid fixed, rigid moving, rigid load-controlled, deformable} as a tiny `[[bodies]]`
scenario, run end to end; a cell that is not available is refused in one line naming the
combination and the key (docs/scenario.md, "What runs with what")."""

from __future__ import annotations

import itertools
import json
import re
import textwrap

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

MU = 0.3
SLIDE = 2e-5  # tangential motion per step [m]: above the stick limit of the rim nodes
PRESS = 1e-4  # normal motion per step [m], 50 um past the 50 um gap in the first step

# (material, mu, other body) -> (words of the refusal, key), for the cells refused
REFUSED = {
}

CELLS = list(itertools.product(("linear", "neo-hookean"), (0.0, MU),
                               ("rigid fixed", "rigid moving", "rigid load-controlled",
                                "deformable")))


def scenario(material: str, mu: float, other: str) -> str:
    """A 20 mm x 20 mm x 10 mm block (bottom held, or driven up and along +x when the
    rigid plate is fixed) under a rigid plate 50 um above it, or under a second
    deformable block (12 mm x 12 mm x 8 mm) on it by mortar, its top driven down and
    along +x. Node-to-surface friction: formulation "coulomb" (a Neo-Hookean body: the
    finite-strain stepper of "frictionless" with `friction`)."""
    model = ', model = "neo-hookean"' if material == "neo-hookean" else ""
    bottom = "x = 0.0, y = 0.0, z = 0.0"
    rigid = ""
    if other == "rigid fixed":
        bottom = f"x = {SLIDE}, y = 0.0, z = {PRESS}"
    elif other == "rigid moving":
        rigid = f"motion = {{ velocity = {{ x = {SLIDE}, z = {-PRESS} }} }}"
    elif other == "rigid load-controlled":
        # pressed by its load, moved along x (friction: its balance takes the friction)
        rigid = (f"motion = {{ velocity = {{ x = {SLIDE} }} }}\n"
                 "load = { force = { z = -20.0 } }")
    if other == "deformable":
        second = f"""
            [[bodies]]
            name = "top"
            kind = "deformable"
            mesh = {{ shape = "box", lower = [-0.006, -0.006, 0.0], upper = [0.006, 0.006, 0.008], size = 0.004 }}
            material = {{ E = 1.0e7, nu = 0.3{model} }}

            [[bodies.boundary]]
            select = {{ group = "zmax" }}
            velocity = {{ x = {SLIDE}, y = 0.0, z = {-PRESS} }}
            """  # noqa: E501
        pair = '["block", "top"]\nformulation = "mortar"\nslave = "top"'
    else:
        second = f"""
            [[bodies]]
            name = "plate"
            kind = "rigid"
            mesh = {{ shape = "box", lower = [-0.02, -0.02, 5e-5], upper = [0.02, 0.02, 0.01], size = 0.01 }}
            {rigid}
            """  # noqa: E501
        form = "coulomb" if mu else "frictionless"
        pair = f'["block", "plate"]\nformulation = "{form}"'
    return textwrap.dedent(f"""
        [run]
        dt = 1.0
        steps = 2
        solver = "superlu"

        [[bodies]]
        name = "block"
        kind = "deformable"
        mesh = {{ shape = "box", lower = [-0.01, -0.01, -0.01], upper = [0.01, 0.01, 0.0], size = 0.005 }}
        material = {{ E = 1.0e7, nu = 0.3{model} }}

        [[bodies.boundary]]
        select = {{ group = "zmin" }}
        velocity = {{ {bottom} }}
        """) + textwrap.dedent(second) + textwrap.dedent(f"""
        [[contact]]
        pair = {pair}
        {f"friction = {mu}" if mu else ""}
        """)  # noqa: E501


def _column(history: np.ndarray, end: str) -> np.ndarray:
    """The one pair's column ending in ``end`` (its name with or without a pair prefix)."""
    names = [c for c in history.dtype.names if c.endswith(end)]
    assert len(names) == 1, names
    return np.asarray(history[names[0]])


@pytest.mark.parametrize(("material", "mu", "other"), CELLS,
                         ids=[f"{m}-{'coulomb' if mu else 'frictionless'}-{o.replace(' ', '-')}"
                              for m, mu, o in CELLS])
def test_every_combination_runs_or_is_refused_in_one_line(tmp_path, monkeypatch,
                                                          material, mu, other):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "case.toml"
    path.write_text(scenario(material, mu, other))
    out = tmp_path / "out"
    refused = REFUSED.get((material, mu, other))
    if refused is not None:
        words, key = refused
        with pytest.raises(InputError) as e:
            run_scenario(load_scenario(path), out, quiet=True)
        line = str(e.value)
        assert "\n" not in line and words in line and key in line, line
        return
    run_scenario(load_scenario(path), out, quiet=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "done" and summary["steps_completed"] == 2
    cert = summary["certificate"]
    assert cert["penetration"]["checked"] and cert["residual"]["checked"]
    for name, c in cert.items():
        assert not c["checked"] or c["worst"] <= c["tolerance"], (name, c)
    h = read_results(out).history
    # the block is pressed down by the plate (force on it -z); the slave "top" up (+z)
    normal = _column(h, "force_z") * (1.0 if other == "deformable" else -1.0)
    assert np.all(_column(h, "contact_nodes") > 0) and np.all(normal > 0.0)
    if other == "rigid load-controlled":
        np.testing.assert_allclose(normal, 20.0, rtol=1e-8)  # it balances the load
    tangential = np.hypot(_column(h, "force_x"), _column(h, "force_y"))
    if mu:
        # sliding, once contact has closed (step 1 closes the 50 um gap; at finite strain
        # that step's tangential force does not depend on the motion, ~1e-3 F_n): friction
        # carries a part of mu F_n (partial slip), never more
        assert tangential[-1] > 0.1 * mu * normal[-1]
        assert np.all(tangential <= mu * normal * (1.0 + 1e-3))
        assert summary["friction"]["mu"] == mu and summary["friction"]["slip_nodes"] > 0
    else:
        assert "friction" not in summary or summary["friction"] is None
        if other != "deformable":  # the plate's face normal is z: no tangential force
            assert np.all(tangential <= 1e-12 * normal)


def test_the_docs_table_says_what_the_cells_do():
    """docs/scenario.md "What runs with what": a cell says "runs" where the test runs it
    and "refused at" its key and words (or "the same line") where the test refuses it."""
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "scenario.md").read_text()
    section = text.split("## What runs with what\n")[1].split("\n## ")[0]
    rows = [line.strip("|").split(" | ") for line in section.splitlines()
            if line.startswith(("| linear,", "| Neo-Hookean,"))]
    assert len(rows) == 4
    cells = iter(CELLS)
    for row in rows:
        assert len(row) == 5
        for text in row[1:]:
            refused = REFUSED.get(next(cells))
            if refused is None:
                assert text.strip() == "runs"
            else:
                words, key = refused
                assert text.startswith(f"refused at `{re.sub(r'[0-9]+', 'i', key)}`")
                assert words in text or "the same line" in text
