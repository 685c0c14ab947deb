"""The figures of a thermal run: the temperature figure of a snapshot and the heat-flow
history, drawn from a run's VTUs and history; what they draw is the VTU's temperature
field and the history's heat column (not only that a file exists)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tetcontact.io.figures import heat_flow_figure, temperature_figure
from tetcontact.io.read_results import read_results
from tetcontact.io.section import SectionPlane, cut_tets
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.setup import build_mesh
from tetcontact.stepping.thermal_figures import read_temperature_bodies

ROOT = Path(__file__).resolve().parents[2]


def _run(tmp_path: Path) -> Path:
    text = (ROOT / "examples" / "mould.toml").read_text()
    text = text.replace("steps = 6", "steps = 2").replace("size = 0.0025", "size = 0.005")
    text = text.replace("snapshots = [1.0, 6.0]", "snapshots = [2.0]")
    case = tmp_path / "mould.toml"
    case.write_text(text)
    out = tmp_path / "out"
    run_scenario(load_scenario(case), out, quiet=True)
    return out


def test_temperature_and_heat_flow_figures_draw_the_run_fields(tmp_path):
    out = _run(tmp_path)
    res = read_results(out)
    # the moving mould's series is a rigid body's though heat columns follow its NAME_ux..
    assert res.body("mould").kind == "rigid"
    assert res.times.tolist() == [0.0, 1.0, 2.0]  # the one deformable body's series
    s = json.loads((out / "summary.json").read_text())
    figs = s["figures"]
    assert figs["heat_flow"] == "figures/heat_flow.png"
    assert figs["temperature"] == {"t002": "figures/temperature_t002.png"}
    assert (out / "figures" / "temperature_t002.png").stat().st_size > 0
    assert (out / "figures" / "heat_flow.png").stat().st_size > 0
    # the snapshot's field, read independently of the figure code
    a = res.body("part").arrays(2)
    T = a["temperature"]
    x = a["points"] + a["displacement"]
    assert figs["temperature_range"] == [float(T.min()), 453.15]  # part and mould
    sc = load_scenario(tmp_path / "mould.toml")
    part = build_mesh(sc.body("deformable").mesh, 1, "bodies[1].mesh", "mould.toml")
    mould = build_mesh(sc.body("rigid").mesh, 1, "bodies[0].mesh", "mould.toml")
    bodies = read_temperature_bodies(out, 2, {"part": part}, {"mould": (mould, 453.15)}, {})
    plane = SectionPlane.from_point_normal(figs["section"]["point"], figs["section"]["normal"])
    fig, drawn = temperature_figure(bodies, plane, t_range=tuple(figs["temperature_range"]))
    tris = boundary_faces(part)[:, :3]
    assert np.array_equal(drawn["scene"]["part"], T[tris].mean(axis=1))
    assert np.all(drawn["scene"]["mould"] == 453.15)
    _, cut = cut_tets(x, a["cells"][:, :4], plane)
    assert cut.size > 0
    assert np.array_equal(drawn["section"]["part"], T[a["cells"][cut, :4]].mean(axis=1))
    # the section's cells carry those values on the figure, on the run's colour range
    pc = next(c for ax in fig.axes for c in ax.collections
              if c.get_gid() == "temperature:part")
    assert np.array_equal(np.asarray(pc.get_array()), drawn["section"]["part"])
    assert pc.get_clim() == tuple(figs["temperature_range"])
    assert any(ax.get_ylabel() == "temperature [K]" for ax in fig.axes)  # the colour bar
    # the heat-flow history: the column, from 0 at t = 0
    q = res.history["mould-part_heat_flow"]
    hf = heat_flow_figure(np.r_[0.0, res.history["time"]], {"mould-part_heat_flow":
                                                           np.r_[0.0, q]})
    (line,) = [ln for ln in hf.axes[0].lines if ln.get_label() == "mould-part_heat_flow"]
    assert np.array_equal(line.get_ydata(), np.r_[0.0, q])
    assert hf.axes[0].get_ylabel() == "heat flow [W]"
