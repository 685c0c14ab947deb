"""Catalogue, second round: broken mesh files and geometry or motion that would collapse or
overflow. Each gives exit 2 and one line naming the file and the element, node or key;
the run is refused before the first step (``docs/reliability.md``)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from reliability_cases import (
    CASE,
    SOURCE_SHAPE,
    TARGET_SHAPE,
    TWO_TETS,
    history_without_timing,
    run_main,
    write_case,
)

NAMED = "; named by case.toml, target.mesh.file)"
TETS = "3\n1 2 2 1 1 2 3 4\n2 4 2 7 1 1 2 3 4\n3 4 2 7 1 2 3 4 5\n"
CRACKED = TWO_TETS.replace("5\n1 0 0 0", "8\n1 0 0 0").replace(
    "5 1 1 1\n", "5 1 1 1\n6 1 0 0\n7 0 1 0\n8 0 0 1\n").replace(
    "3 4 2 7 1 2 3 4 5", "3 4 2 7 1 6 7 8 5")
MESH_CASES = [
    ("node-tag-zero", TWO_TETS.replace("3 4 2 7 1 2 3 4 5", "3 4 2 7 1 2 3 4 0"),
     "element 1 refers to node tag 0, which $Nodes does not define",
     f"(part.msh, element 1{NAMED}"),
    ("node-tag-beyond", TWO_TETS.replace("3 4 2 7 1 2 3 4 5", "3 4 2 7 1 2 3 4 9"),
     "element 1 refers to node tag 9", f"(part.msh, element 1{NAMED}"),
    ("node-tag-twice", TWO_TETS.replace("5 1 1 1", "4 1 1 1"), "node tag 4 is defined twice",
     f"(part.msh, node tag 4{NAMED}"),
    ("repeated-tet", TWO_TETS.replace(TETS, TETS.replace("3\n", "4\n", 1)
                                      + "4 4 2 7 1 4 3 2 1\n"),
     "element 2 repeats element 0", f"(part.msh, element 2{NAMED}"),
    ("coincident-nodes", CRACKED, "nodes with tags 2 and 6 are at the same point (1, 0, 0) m",
     f"(part.msh, node tag 2{NAMED}"),
    ("hexahedron", TWO_TETS.replace(TETS, TETS.replace("3\n", "4\n", 1)
                                    + "4 5 2 7 1 1 2 3 4 5 1 2 3\n"),
     "3-D cells other than tetrahedra (1 hexahedron)", f"(part.msh{NAMED}"),
]


@pytest.mark.parametrize(("text", "words", "where"), [c[1:] for c in MESH_CASES],
                         ids=[c[0] for c in MESH_CASES])
def test_broken_mesh_file(tmp_path, capsys, text, words, where):
    assert text != TWO_TETS
    (tmp_path / "part.msh").write_text(text)
    case = write_case(tmp_path, CASE.replace(TARGET_SHAPE, 'mesh = { file = "part.msh" }'))
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert words in err and err.endswith(where), err


def _place(extra: str, shape: str = SOURCE_SHAPE) -> str:
    return CASE.replace(shape, shape[:-2] + ", " + extra + " }")


GEOMETRY_CASES = [
    ("translate-1e308", _place("translate = [1e308, 0.0, 0.0]"),
     "puts the body 1e+308 m from the origin", "(case.toml, source.mesh.translate)"),
    ("target-translate", _place("translate = [0.0, -1e300, 0.0]", TARGET_SHAPE),
     "from the origin, more than 1e+06 times its size", "(case.toml, target.mesh.translate)"),
    ("scale-1e308", _place("scale = 1e308"), "scaling by 1e+308 makes the body",
     "(case.toml, source.mesh.scale)"),
    ("scale-1e-300", _place("scale = 1e-300"), "outside the supported 1e-06 to 1e+06 m",
     "(case.toml, source.mesh.scale)"),
    ("axis-subnormal", _place("rotate = { axis = [5e-324, 0.0, 0.0], angle = 30.0 }"),
     "too short to give a direction", "(case.toml, source.mesh.rotate.axis)"),
    ("normal-subnormal", CASE.replace("normal = [1.0, 0.0, 0.0]", "normal = [1e-310, 0.0, 0.0]"),
     "too short to give a direction", "(case.toml, source.boundary[0].select.halfspace.normal)"),
    ("velocity-1e308", CASE.replace("x = -0.002", "x = -1e308"),
     "moves the source beyond 1.8e308 m", "(case.toml, source.boundary[0].velocity.x)"),
    ("dt-1e300", CASE.replace("dt = 1.0", "dt = 1e300").replace("snapshots = [2.0]\n", ""),
     "(dt = 1e+300 s, 4 steps)", "(case.toml, source.boundary[0].velocity.x)"),
    ("E-1e308", CASE.replace("E = 5.0e7", "E = 1e308"), "Young's modulus 1e+308 Pa is outside",
     "(case.toml, source.material.E)"),
    ("E-1e-300", CASE.replace("E = 5.0e7", "E = 1e-300"), "Young's modulus 1e-300 Pa is outside",
     "(case.toml, source.material.E)"),
]


@pytest.mark.parametrize(("text", "words", "where"), [c[1:] for c in GEOMETRY_CASES],
                         ids=[c[0] for c in GEOMETRY_CASES])
def test_geometry_that_overflows_or_collapses(tmp_path, capsys, text, words, where):
    assert text != CASE
    case = write_case(tmp_path, text)
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert words in err and err.endswith(where), err
    assert not (Path(tmp_path) / "out" / "history.csv").exists()


@pytest.mark.parametrize(("text", "same_as"), [
    # a 1e308 normal selected every node (`done`, no force); a 1e308 axis became no rotation;
    # an angle of 1e308 degrees was rotated by deg2rad(1e308), not by the angle mod 360
    (CASE.replace("normal = [1.0, 0.0, 0.0]", "normal = [1e308, 0.0, 0.0]"), CASE),
    (_place("rotate = { axis = [1e308, 1e308, 0.0], angle = 30.0 }"),
     _place("rotate = { axis = [1.0, 1.0, 0.0], angle = 30.0 }")),
    (_place("rotate = { axis = [1.0, 0.0, 0.0], angle = 1e308 }"),
     _place(f"rotate = {{ axis = [1.0, 0.0, 0.0], angle = {math.fmod(1e308, 360.0)!r} }}")),
], ids=["normal-1e308", "axis-1e308", "angle-1e308"])
def test_huge_directions_and_angles_run_as_their_normalised_form(tmp_path, capsys, text,
                                                                 same_as):
    results = []
    for name, scenario in (("a", text), ("b", same_as)):
        case = write_case(tmp_path, scenario, name=f"{name}.toml")
        code, err = run_main(["run", str(case), "-o", str(tmp_path / name), "--quiet"], capsys)
        assert code == 0, err
        results.append(history_without_timing(tmp_path / name))
    assert results[0] == results[1]
    assert float(results[0][-1][3]) != 0.0  # there is contact: the comparison means something


def test_mesh_file_out_of_the_run_bounds_names_the_file_key(tmp_path, capsys):
    lines = TWO_TETS.split("\n")
    for i in range(lines.index("$Nodes") + 2, lines.index("$EndNodes")):
        tag, *x = lines[i].split()
        lines[i] = " ".join([tag, *(repr(float(v) * 1e99) for v in x)])
    (tmp_path / "part.msh").write_text("\n".join(lines))
    case = write_case(tmp_path, CASE.replace(TARGET_SHAPE, 'mesh = { file = "part.msh" }'))
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert "the mesh file makes the body 1e+99 m across, outside the supported" in err
    assert err.endswith("(case.toml, target.mesh.file)"), err
