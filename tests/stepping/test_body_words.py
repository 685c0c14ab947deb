"""A [[bodies]] run against a rigid body names its bodies in its messages and figure
titles (stepping/target_notes.py: BodyWords); the [source]/[target] form keeps "source"
and "target". The force figure's lines are told apart by colour and legend."""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np
import pytest

import tetcontact.io.figures as figures
import tetcontact.stepping.snapshots as snapshots
from tetcontact.cli import main
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.target_notes import BodyWords

PART = ('mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.02, 0.02, 0.01], '
        'size = 0.005 }\nmaterial = { E = 7.0e10, nu = 0.33 }\n')
HELD = 'select = { group = "zmin" }\nvelocity = { x = 0.0, y = 0.0, z = 0.0 }\n'


def _bodies(mould: str, steps: int = 1, snapshots: str = "") -> str:
    """A [[bodies]] scenario: the deformable "part" (held at its bottom) and the rigid
    "mould" of mesh ``mould``, node to surface."""
    return (f'[run]\ndt = 1.0\nsteps = {steps}\nformulation = "frictionless"\n{snapshots}\n'
            f'[[bodies]]\nname = "mould"\nkind = "rigid"\nmesh = {mould}\n\n'
            f'[[bodies]]\nname = "part"\nkind = "deformable"\n{PART}\n'
            f'[[bodies.boundary]]\n{HELD}\n[[contact]]\npair = ["mould", "part"]\n')


def _legacy(mould: str) -> str:
    """The same bodies in the [source]/[target] form."""
    return (f'[run]\ndt = 1.0\nsteps = 1\nformulation = "frictionless"\n\n'
            f'[target]\nmesh = {mould}\n\n[source]\n{PART}\n[[source.boundary]]\n{HELD}')


def _box(lower, upper, size) -> str:
    return f'{{ shape = "box", lower = {list(lower)}, upper = {list(upper)}, size = {size} }}'


OVERLAPS = [  # (mould mesh, the [[bodies]] words, the [source]/[target] words)
    # the mould's bottom 1 mm into the part's top: part nodes inside the mould
    (_box((-0.005, -0.005, 0.009), (0.025, 0.025, 0.02), 0.01),
     "interpenetrate at t = 0: node 0 of 'part' at (0, 0, 0.01) m is 1 mm inside 'mould', "
     "30 node(s) in all (case.toml, bodies[1].mesh)",
     "interpenetrate at t = 0: source node 0 at (0, 0, 0.01) m is 1 mm inside the target, "
     "30 node(s) in all (case.toml, source.mesh)"),
    # a post between the part's nodes, 2 mm deep: mould nodes inside the part
    (_box((0.006, 0.006, 0.008), (0.009, 0.009, 0.03), 0.01),
     "of 'mould' at (0.006, 0.006, 0.008) m is 2 mm inside 'part'",
     "target node 0 at (0.006, 0.006, 0.008) m is 2 mm inside the source"),
    # the mould the part's own box: every node on the other's surface, centroids inside
    (_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.01), 0.005),
     "the centroid of element 77 of 'part' at (0.007894, 0.005923, 0.006041) m is "
     "3.959 mm inside 'mould', 244 element(s) in all",
     "the centroid of source element 77 at (0.007894, 0.005923, 0.006041) m is 3.959 mm "
     "inside the target"),
]


@pytest.mark.parametrize(("mould", "named", "legacy"), OVERLAPS)
def test_the_overlap_at_the_start_names_the_bodies(tmp_path, capsys, monkeypatch, mould,
                                                   named, legacy):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    for text, words in ((_bodies(mould), named), (_legacy(mould), legacy)):
        p = tmp_path / "case.toml"
        p.write_text(text)
        assert main(["run", str(p), "-o", str(tmp_path / "out"), "--quiet",
                     "--overwrite"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and words in err, err
        if text.startswith("[run]") and "[[bodies]]" in text:
            assert "source" not in err and "target" not in err, err


def test_body_words():
    named, legacy = BodyWords("part", "mould", False), BodyWords()
    assert named.part("source", "node 3") == "node 3 of 'part'"
    assert named.the("target") == "'mould'"
    assert legacy.part("source", "node 3") == "source node 3"
    assert legacy.the("target") == "the target"


def test_a_bodies_run_names_its_bodies_in_the_warning_and_the_figures(tmp_path, capsys,
                                                                       monkeypatch):
    """The mould 1 mm above the part, never touching: the 'never touched' line, the
    force figure's title, the state figure's titles and the section's words name them."""
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    titles, jobs = [], []
    plot_force = figures.plot_force
    draw = figures.draw_snapshot_files
    monkeypatch.setattr(figures, "plot_force", lambda p, t, f, n, title="": (
        titles.append(title), plot_force(p, t, f, n, title))[1])
    monkeypatch.setattr(figures, "draw_snapshot_files", lambda *a: (
        jobs.append(a), draw(*a))[1])

    class HerePool:  # the background figures, drawn in this process to see their jobs
        def __init__(self):
            self.done = []

        def submit(self, name, *args):
            self.done.append(getattr(figures, name)(*args))

        def results(self):
            out, self.done = self.done, []
            return out

        def close(self):
            pass

    monkeypatch.setattr(snapshots, "BackgroundFigures", HerePool)
    p = tmp_path / "case.toml"
    p.write_text(_bodies(_box((-0.005, -0.005, 0.011), (0.025, 0.025, 0.02), 0.01),
                         snapshots="snapshots = [1.0]"))
    run_scenario(load_scenario(p), tmp_path / "out", quiet=True)
    err = capsys.readouterr().err
    assert ("the closest distance of a surface node of 'part' to 'mould' was 1 mm" in err
            ), err
    assert titles == ["Contact force on 'part'"]
    # the snapshot's figures: the state figure's and the section's words
    assert jobs and all(j[3]["names"] == ("mould", "part") for j in jobs)
    assert all(j[5]["source_name"] == "'part'" for j in jobs)


def test_the_state_figure_titles_use_the_names(tmp_path, monkeypatch):
    made = []

    class Recorded(figures.Figure):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    monkeypatch.setattr(figures, "Figure", Recorded)
    tri = np.array([[0, 1, 2]])
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    figures.plot_state(tmp_path / "s.png", pts + [0, 0, 1], tri, pts, tri,
                       np.ones(3, bool), "t = 1 s", node_von_mises=np.ones(3),
                       pressure=np.ones(3), toward_target=np.array([0.0, 0, 1]),
                       names=("mould", "part"))
    (fig,) = made
    got = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert got == ["t = 1 s: scene, mould grey", "part seen from mould, 3 contact nodes"]


def test_the_force_figure_tells_fx_from_the_contact_nodes():
    """Fx and the contact-node line had the same blue; now each line has its own colour
    (one pair) and the legend names it, the contact nodes on the right axis."""
    t = np.arange(4.0)
    f = np.array([[0.0, 0, 0], [1, 0.5, -2], [2, 1, -4], [3, 1.5, -6]])
    fig = figures.force_figure(t, f, np.array([0, 3, 5, 6]))
    left, right = fig.axes
    lines = {ln.get_label(): ln for ln in [*left.get_lines(), *right.get_lines()]}
    assert list(lines) == ["|F|", "Fx", "Fy", "Fz", "contact nodes (right axis)"]
    colours = [mcolors.to_hex(ln.get_color()) for ln in lines.values()]
    assert len(set(colours)) == len(colours), colours
    assert lines["contact nodes (right axis)"] in right.get_lines()
    assert lines["contact nodes (right axis)"].get_linestyle() == ":"
    legend = [x.get_text() for x in left.get_legend().get_texts()]
    assert legend == list(lines)
    # several pairs: one colour per pair; within a pair every line has its own style
    two = figures.force_figure(t, {"a-b": f, "b-c": -f}, {"a-b": t, "b-c": t})
    styles, colours = {}, {}
    for ln in [*two.axes[0].get_lines(), *two.axes[1].get_lines()]:
        pair = "a-b" if "a-b" in ln.get_label() else "b-c"
        styles.setdefault(pair, []).append((ln.get_linestyle(), ln.get_marker(),
                                            ln.get_drawstyle()))
        colours.setdefault(pair, set()).add(mcolors.to_hex(ln.get_color()))
    for pair, s in styles.items():
        assert len(set(s)) == len(s) == 5 and len(colours[pair]) == 1, (pair, s)
    assert colours["a-b"] != colours["b-c"]
