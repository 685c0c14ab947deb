"""Fuzzing: the scenario loader and the mesh reader raise nothing but InputError (so the
CLI prints one line), whatever bytes they are given."""

from __future__ import annotations

import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reliability_cases import CASE, TWO_TETS

from tetcontact.errors import InputError
from tetcontact.io.msh import read_msh
from tetcontact.scenario import load_scenario

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _load_bytes(data: bytes, name: str = "case.toml") -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / name
        path.write_bytes(data)
        try:
            load_scenario(path)
        except InputError as exc:
            assert "\n" not in str(exc)


@FUZZ
@given(st.binary(max_size=400))
def test_scenario_random_bytes(data):
    _load_bytes(data)


@FUZZ
@given(st.integers(0, len(CASE.encode())))
def test_scenario_truncated(n):
    _load_bytes(CASE.encode()[:n])


@FUZZ
@given(st.integers(0, len(CASE) - 1), st.text(string.printable, min_size=1, max_size=4))
def test_scenario_spliced(pos, junk):
    _load_bytes((CASE[:pos] + junk + CASE[pos:]).encode())


# ----------------------------------------------------------- valid-looking TOML from the schema

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        r = repr(v)
        return {"inf": "inf", "-inf": "-inf", "nan": "nan"}.get(r, r)
    if isinstance(v, str):
        return '"' + "".join(c if c.isalnum() or c in " ._-" else f"\\u{ord(c):04x}"
                             for c in v) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + " }"
    raise TypeError(v)


def _toml(doc: dict) -> str:
    lines = []
    for section, table in doc.items():
        if not isinstance(table, dict):
            lines.append(f'"{section}" = {_toml_value(table)}')
            continue
        lines.append(f'["{section}"]')
        lines += [f'"{k}" = {_toml_value(v)}' for k, v in table.items()]
    return "\n".join(lines) + "\n"


scalars = st.one_of(
    st.booleans(), st.integers(-10**20, 10**20), st.integers(-3, 30),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 1.0),
    st.sampled_from(["paper", "frictionless", "tet4", "tet10", "sphere", "box", "amg", "auto",
                     "hemisphere", "cylinder", "", "x", "part.msh", "\x00"]),
    st.text(max_size=6),
)
vec = st.lists(st.one_of(st.floats(-1, 1), st.integers(-2, 2), st.text(max_size=2)),
               min_size=0, max_size=4)
values = st.recursive(st.one_of(scalars, vec), lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.sampled_from(
        ["x", "y", "z", "point", "normal", "lower", "upper", "E", "nu", "axis", "angle",
         "surface", "group", "halfspace", "box", "select", "velocity", "file", "shape",
         "center", "radius", "size", "refine", "translate", "rotate", "scale"]), inner,
        max_size=4)), max_leaves=8)

RUN_KEYS = ["formulation", "dt", "steps", "snapshots", "solver", "max_contact_iterations",
            "output_every", "max_active_set_iterations", "stps"]
MESH = st.fixed_dictionaries({"shape": st.sampled_from(["sphere", "box", "hemisphere",
                                                        "cylinder", "cube"])},
                             optional={k: st.one_of(vec, scalars) for k in
                                       ["center", "radius", "size", "lower", "upper", "axis",
                                        "base", "refine", "translate", "scale", "rotate"]})
BOUNDARY = st.fixed_dictionaries({}, optional={
    "select": st.dictionaries(st.sampled_from(["surface", "group", "halfspace", "box", "sel"]),
                              values, max_size=3),
    "velocity": st.dictionaries(st.sampled_from(["x", "y", "z", "w"]), scalars, max_size=3)})
documents = st.fixed_dictionaries({}, optional={
    "run": st.dictionaries(st.sampled_from(RUN_KEYS), values, max_size=8),
    "target": st.fixed_dictionaries({}, optional={"mesh": st.one_of(MESH, values)}),
    "source": st.fixed_dictionaries({}, optional={
        "mesh": st.one_of(MESH, values),
        "material": st.dictionaries(st.sampled_from(["E", "nu", "G"]), scalars, max_size=3),
        "element": scalars,
        "boundary": st.one_of(st.lists(BOUNDARY, max_size=2), values)}),
    "extra": values,
})


@settings(max_examples=100, deadline=None)
@given(documents)
def test_scenario_valid_looking_toml(doc):
    _load_bytes(_toml(doc).encode())


def test_schema_generator_reaches_a_valid_scenario():
    # the generator's vocabulary is the schema's: a hand-picked document from it loads
    doc = {"run": {"formulation": "paper", "dt": 1.0, "steps": 2},
           "target": {"mesh": {"shape": "sphere", "center": [0.0, 0.0, 0.0], "radius": 0.05,
                               "size": 0.02}},
           "source": {"mesh": {"shape": "box", "lower": [0.1, 0.0, 0.0],
                               "upper": [0.2, 0.1, 0.1], "size": 0.05},
                      "material": {"E": 1e7, "nu": 0.3},
                      "boundary": {"select": {"surface": True}, "velocity": {"x": -0.001}}}}
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.toml"
        path.write_text(_toml(doc))
        assert load_scenario(path).run.steps == 2


# ------------------------------------------------------------------------------- .msh reader

FORMATS = [("2.2", False), ("2.2", True), ("4.1", False), ("4.1", True)]


@pytest.fixture(scope="module")
def msh_files(tmp_path_factory) -> dict[str, bytes]:
    from tetcontact.mesh.generate import generate_box, write_msh

    folder = tmp_path_factory.mktemp("msh")
    mesh = generate_box(lower=(0, 0, 0), upper=(1, 1, 1), size=0.6)
    files = {"2.2-hand": TWO_TETS.encode()}
    for version, binary in FORMATS:
        p = folder / f"box-{version}-{binary}.msh"
        write_msh(mesh, p, version=version, binary=binary)
        files[f"{version}-{'bin' if binary else 'ascii'}"] = p.read_bytes()
    return files


def _read_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "part.msh"
        path.write_bytes(data)
        try:
            mesh = read_msh(path)
        except InputError as exc:
            assert "\n" not in str(exc) and "part.msh" in str(exc)
        else:
            assert mesh.n_cells > 0


@FUZZ
@given(st.binary(max_size=600))
def test_msh_random_bytes(data):
    _read_bytes(data)


@FUZZ
@given(st.binary(max_size=200))
def test_msh_random_bytes_after_a_valid_header(data):
    _read_bytes(b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n" + data)


@pytest.mark.parametrize("fmt", ["2.2-hand", "2.2-ascii", "2.2-bin", "4.1-ascii", "4.1-bin"])
@FUZZ
@given(fraction=st.floats(0.0, 1.0))
def test_msh_truncated(msh_files, fmt, fraction):
    data = msh_files[fmt]
    _read_bytes(data[: int(fraction * len(data))])


@pytest.mark.parametrize("fmt", ["2.2-hand", "2.2-ascii", "2.2-bin", "4.1-ascii", "4.1-bin"])
@FUZZ
@given(data=st.data())
def test_msh_corrupted_bytes(msh_files, fmt, data):
    raw = bytearray(msh_files[fmt])
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] = data.draw(st.integers(0, 255))
    _read_bytes(bytes(raw))
