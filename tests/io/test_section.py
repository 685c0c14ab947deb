"""Section figures: the plane cuts the contact zone, a plane set in the scenario, one
colour range for all snapshots, an empty section said aloud."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from output_cases import run_plate, write_plate

import tetcontact
from tetcontact.contact.target import RigidTarget
from tetcontact.errors import InputError
from tetcontact.io.section import SectionPlane, cut_tets, plane_containing
from tetcontact.mesh.structured import box_tets
from tetcontact.scenario import load_scenario
from tetcontact.stepping.setup import build_mesh
from tetcontact.stepping.snapshots import choose_section, read_snapshot


def _polygon_area(polys: np.ndarray) -> float:
    x, y = polys[..., 0], polys[..., 1]
    return float(0.5 * np.abs((x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y)
                              .sum(axis=1)).sum())


@pytest.mark.parametrize(("point", "normal", "area"), [
    ((0.5, 0.5, 0.3), (0, 0, 1), 1.0),
    ((0.5, 0.5, 0.5), (0, 1, 0), 1.0),
    # the unit cube cut through its centre normal to (1, 1, 1): a regular hexagon of side
    # sqrt(2)/2, area 3 sqrt(3) / 4
    ((0.5, 0.5, 0.5), (1, 1, 1), 3 * np.sqrt(3) / 4),
])
def test_cut_area_of_a_cube_is_the_closed_form(point, normal, area):
    points, tets = box_tets(5, jitter=0.2)
    polys, cut = cut_tets(points, tets, SectionPlane.from_point_normal(point, normal))
    assert cut.size > 0
    assert _polygon_area(polys) == pytest.approx(area, rel=1e-12)


def test_plane_axes_are_orthonormal_and_follow_the_coordinates():
    p = SectionPlane.from_point_normal((0, 0, 0.01), (0, 0, 2))
    np.testing.assert_array_equal(p.u, [1, 0, 0])
    np.testing.assert_array_equal(p.v, [0, 1, 0])
    assert p.describe() == "z = 0.01 m"
    q = plane_containing((0.05, 0, 0), (-1, 0, 0))  # the two balls' approach: z = 0
    assert abs(q.normal[2]) == 1.0
    r = SectionPlane.from_point_normal((0, 0, 0), (0.2, 0.3, -1))
    m = np.vstack([r.u, r.v, r.normal])
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-14)


@pytest.fixture(scope="module")
def plate(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("plate")
    return folder / "case.toml", run_plate(folder)


def test_the_section_contains_the_contact_zone(plate):
    case, out = plate
    sc = load_scenario(case)
    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", case.name))
    state = read_snapshot(out, 3, 3.0)
    contact = np.flatnonzero(state.contact)
    assert contact.size >= 5
    plane, toward, rule = choose_section(target, state)
    assert rule == "contact"
    np.testing.assert_allclose(toward, [0, 0, -1], atol=1e-9)  # the plate is below
    tets = tetcontact.read_results(out).arrays(3)["cells"][:, :4]
    _, cut = cut_tets(state.points, tets, plane)
    # the plane passes through the contact patch: cut tets hold contact nodes on both
    # sides of it, and the contact nodes' centroid lies on it
    hit = np.intersect1d(np.unique(tets[cut]), contact)
    side = (state.points[hit] - plane.point) @ plane.normal
    assert (side > 0).any() and (side < 0).any()
    assert abs((state.points[contact].mean(axis=0) - plane.point) @ plane.normal) < 1e-12
    # the old fixed cut z = 0 misses this source altogether
    assert cut_tets(state.points, tets, SectionPlane.from_point_normal((0, 0, 0), (0, 0, 1))
                    )[1].size == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["figures"]["section"]["rule"] == "contact"
    assert not [w for w in summary["warnings"] if "section" in w]
    for t in ("t000", "t002", "t003"):
        assert (out / "figures" / f"section_{t}.png").stat().st_size > 10_000
        assert (out / "figures" / f"state_{t}.png").stat().st_size > 10_000


class _InProcess:
    """BackgroundFigures' interface, drawing in this process when the results are
    asked for (after the next steps, as the worker would), so that spies see it."""

    def __init__(self):
        self.jobs = []

    def submit(self, name, *args):
        self.jobs.append((name, args))

    def results(self):
        import tetcontact.io.figures as figures

        jobs, self.jobs = self.jobs, []
        return [getattr(figures, name)(*args) for name, args in jobs]

    def close(self):
        self.jobs = []


def _figures_in_this_process(monkeypatch) -> None:
    import tetcontact.stepping.snapshots as snapshots

    monkeypatch.setattr(snapshots, "BackgroundFigures", _InProcess)


def test_all_snapshots_share_one_colour_range(tmp_path, monkeypatch):
    import tetcontact.io.figures as figures

    calls: list[tuple[str, tuple, tuple]] = []
    plot_state, plot_section = figures.plot_state, figures.plot_section

    def state_spy(path, *args, **kw):
        calls.append(("state", kw["vm_range"], kw["p_range"]))
        return plot_state(path, *args, **kw)

    def section_spy(path, *args, **kw):
        calls.append(("section", kw["vm_range"], ()))
        return plot_section(path, *args, **kw)

    monkeypatch.setattr(figures, "plot_state", state_spy)
    monkeypatch.setattr(figures, "plot_section", section_spy)
    _figures_in_this_process(monkeypatch)
    out = run_plate(tmp_path)
    # three snapshots drawn during the run, then all three redrawn at the end
    assert len(calls) == 12
    final = calls[6:]
    res = tetcontact.read_results(out)
    vm_top = max(np.percentile(res.arrays(i)["von_mises"], 99.5) for i in (0, 2, 3))
    p = [res.arrays(i)["contact_pressure"][res.arrays(i)["contact"] > 0] for i in (0, 2, 3)]
    p_low = min([0.0] + [float(np.percentile(q, 1)) for q in p if q.size])
    p_top = max(float(np.percentile(q, 99)) for q in p if q.size)
    [vm_range] = {c[1] for c in final}  # one range for every final figure
    [p_range] = {c[2] for c in final if c[0] == "state"}
    assert vm_range == (0.0, pytest.approx(vm_top, rel=1e-12))
    assert p_range == (pytest.approx(p_low, rel=1e-12), pytest.approx(p_top, rel=1e-12))
    assert p_top > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["figures"]["von_mises_range"][1] == pytest.approx(vm_top, rel=1e-12)
    # during the run the first snapshot (t = 0, no stress) could not know the range
    assert calls[0][1][1] < vm_top


def test_a_section_set_in_the_scenario_that_misses_the_source_is_said(tmp_path, capsys):
    extra = "[output]\nsection = { point = [0.0, 0.0, 0.5], normal = [0.0, 0.0, 2.0] }\n"
    case = write_plate(tmp_path, steps=2, extra=extra)
    assert load_scenario(case).output.section == ((0.0, 0.0, 0.5), (0.0, 0.0, 1.0))
    from tetcontact.stepping.run import run_scenario

    run_scenario(load_scenario(case), tmp_path / "out")
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["figures"]["section"]["rule"] == "scenario"
    missed = [w for w in summary["warnings"] if "does not cut the source" in w]
    # once per snapshot (t = 0 and 2), not again when the figures are redrawn at the end
    assert len(missed) == 2 and all(w in err for w in missed)
    assert "z = 0.5 m" in missed[0]
    assert (tmp_path / "out" / "figures" / "section_t002.png").is_file()


@pytest.mark.parametrize(("body", "message"), [
    ("section = { point = [0, 0, 0], normal = [0, 0, 0] }",
     r"must not be the zero vector \(case.toml, output.section.normal\)"),
    ("section = { point = [0, 0], normal = [0, 0, 1] }",
     r"expected an array of 3 numbers, got \[0, 0\] \(case.toml, output.section.point\)"),
    ("section = { normal = [0, 0, 1] }",
     r"missing required key 'point' \(case.toml, output.section.point\)"),
    ("section = { point = [0, 0, 0], normal = [0, 0, 1], size = 1 }",
     r"unknown key 'size'.*\(case.toml, output.section.size\)"),
    ("sektion = { point = [0, 0, 0], normal = [0, 0, 1] }",
     r"unknown key 'sektion'; did you mean 'section'\? \(case.toml, output.sektion\)"),
    ("section = [0, 0, 1]", r"expected a table, got an array \(case.toml, output.section\)"),
    ("section = { point = [0, 0, 0], normal = [1e-320, 0, 0] }",
     r"finite, non-zero length \(case.toml, output.section.normal\)"),
])
def test_output_section_errors_name_the_key(tmp_path, body, message):
    case = write_plate(tmp_path, extra=f"[output]\n{body}\n")
    with pytest.raises(InputError, match=message) as info:
        load_scenario(case)
    assert "\n" not in str(info.value)


def test_figures_of_a_failed_run_are_redrawn_in_one_range_on_resume(tmp_path, monkeypatch):
    import tetcontact.io.figures as figures
    from tetcontact.errors import RunFailure
    from tetcontact.stepping.paper import PaperStepper
    from tetcontact.stepping.run import run_scenario

    case = write_plate(tmp_path, steps=3)
    out = tmp_path / "out"
    advance = PaperStepper.advance

    def fail_at_3(self):
        if self.step + 1 == 3:
            raise RunFailure("a failure in step 3")
        return advance(self)

    monkeypatch.setattr(PaperStepper, "advance", fail_at_3)
    with pytest.raises(RunFailure):
        run_scenario(load_scenario(case), out, quiet=True)
    assert (out / "figures" / "section_t002.png").is_file()
    assert not (out / "figures" / "section_t003.png").exists()
    monkeypatch.setattr(PaperStepper, "advance", advance)
    drawn: list[tuple[str, tuple]] = []
    plot_section = figures.plot_section

    def spy(path, *args, **kw):
        drawn.append((kw["title"], kw["vm_range"]))
        return plot_section(path, *args, **kw)

    monkeypatch.setattr(figures, "plot_section", spy)
    _figures_in_this_process(monkeypatch)
    run_scenario(load_scenario(case), out, quiet=True, resume=True)
    # t = 3 drawn when its step completes, then t = 0, 2 and 3 redrawn from the VTUs,
    # the two snapshots of the failed run included, all in one range (the redraw is
    # shared with the background process, which draws t = 3 again after its run figure:
    # the last drawing of each snapshot is its redraw)
    titles = [t.split(":")[0] for t, _ in drawn]
    assert sorted(titles) == ["t = 0 s", "t = 2 s", "t = 3 s", "t = 3 s"]
    last = {t: r for t, r in drawn}
    assert len(set(last.values())) == 1
    for t in ("t000", "t002", "t003"):
        assert (out / "figures" / f"section_{t}.png").stat().st_size > 10_000


def test_an_unreadable_snapshot_vtu_is_a_warning_at_the_redraw(plate, tmp_path):
    import shutil

    from tetcontact.io.results import ResultWriter
    from tetcontact.stepping.common import SourceBody
    from tetcontact.stepping.snapshots import SnapshotFigures

    case, done = plate
    out = tmp_path / "out"
    shutil.copytree(done, out)
    (out / "source_0002.vtu").write_bytes(b"not a vtu")
    sc = load_scenario(case)
    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", case.name))
    source = SourceBody(build_mesh(sc.source.mesh, 1, "source.mesh", case.name))
    said: list[str] = []
    writer = ResultWriter(out, {"source": source.mesh.cells})
    try:
        used = SnapshotFigures(target, source, warn=said.append).redraw_all(
            writer, {0: 0.0, 2: 2.0, 3: 3.0})
    finally:
        writer.close()
    assert said == ["warning: figures of t = 2 s not redrawn: source_0002.vtu is unreadable "
                    "(ReadError); they keep the colour range of the run so far"]
    assert used["section"]["rule"] == "contact"


def test_the_redraw_shared_with_the_background_process_gives_the_same_files(plate, tmp_path):
    """The end-of-run redraw split between the worker process and this one (as at the end
    of a run, one snapshot's run figures still queued) writes the bytes of a redraw in
    this process alone, and gives the same summary."""
    import hashlib
    import shutil

    from tetcontact.io.figure_worker import BackgroundFigures
    from tetcontact.io.results import ResultWriter
    from tetcontact.stepping.common import SourceBody
    from tetcontact.stepping.snapshots import SnapshotFigures

    case, done = plate
    sc = load_scenario(case)
    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", case.name))
    source = SourceBody(build_mesh(sc.source.mesh, 1, "source.mesh", case.name))
    snaps = {0: 0.0, 2: 2.0, 3: 3.0}
    digests, used = [], []
    for shared in (False, True):
        out = tmp_path / f"out{int(shared)}"
        shutil.copytree(done, out)
        for png in (out / "figures").glob("state_*.png"):
            png.unlink()
        writer = ResultWriter(out, {"source": source.mesh.cells})
        figs = SnapshotFigures(target, source)
        try:
            if shared:
                figs._pool = BackgroundFigures()
                figs.draw(writer, read_snapshot(out, 3, 3.0), background=True)
            used.append(figs.redraw_all(writer, snaps))
        finally:
            figs.close()
            writer.close()
        digests.append({p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                        for p in sorted((out / "figures").glob("s*_t*.png"))})
    assert len(digests[0]) == 6
    assert digests[0] == digests[1]
    assert used[0] == used[1]


@pytest.mark.parametrize(("size", "unit", "tick"), [(0.02, "mm", 10.0), (4.0, "m", 2.0)])
def test_section_axes_of_a_small_body_read_in_millimetres(monkeypatch, tmp_path, size, unit,
                                                           tick):
    """A body 20 mm across is labelled x [mm] with ticks 0, 5, 10 ... (in metres its ticks
    0.0000, 0.0025, ... overlap); one of 4 m stays in metres."""
    from matplotlib.figure import Figure

    from tetcontact.io import figures

    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: drawn.append(self))
    points, tets = box_tets(2)
    points = points * size
    plane = SectionPlane.from_point_normal((0.0, 0.4 * size, 0.0), (0, 1, 0))
    assert figures.plot_section(tmp_path / "s.png", points, tets, np.full(len(tets), 1e6),
                                plane=plane)
    ax = drawn[0].axes[0]
    assert ax.get_xlabel() == f"x [{unit}]"
    assert ax.get_ylabel() == f"z [{unit}]"
    if unit == "mm":  # the axes hold metres, the ticks say millimetres
        assert ax.xaxis.get_major_formatter()(-tick / 1e3, 0) == f"\N{MINUS SIGN}{tick:g}"
        assert ax.yaxis.get_major_formatter()(tick / 1e3, 0) == f"{tick:g}"
    else:
        assert ax.get_xlim()[1] > tick
