"""Numbers that parse but would overflow or collapse a run: refused with the key named."""

from __future__ import annotations

from pathlib import Path

import pytest

from test_scenario import GOOD
from tetcontact.errors import InputError
from tetcontact.scenario import E_RANGE, load_scenario

ROTATED = GOOD.replace("size = 0.003 }\nmaterial",
                       "size = 0.003, rotate = { axis = [0.0, 0.0, 1.0], angle = 30.0 } }\n"
                       "material")
assert ROTATED != GOOD


def _load(tmp_path: Path, text: str):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return load_scenario(path)


@pytest.mark.parametrize("value", ["1e308", "1.0e16", "1e-300", "1.0e-4"])
def test_youngs_modulus_out_of_range_is_refused(tmp_path, value):
    # E = 1e308 ran to `done` with forces of 1e304 and infinite von Mises stresses
    with pytest.raises(InputError) as err:
        _load(tmp_path, GOOD.replace("E = 5.0e7", f"E = {value}"))
    text = str(err.value)
    assert f"Young's modulus {float(value):g} Pa is outside the supported" in text
    assert text.endswith("(case.toml, source.material.E)")


@pytest.mark.parametrize("value", [E_RANGE[0], E_RANGE[1], 5.0e7])
def test_youngs_modulus_in_range_is_accepted(tmp_path, value):
    assert _load(tmp_path, GOOD.replace("E = 5.0e7", f"E = {value!r}")).source.E == value


DIRECTIONS = [
    ("halfspace", "normal = [1.0, 0.0, 0.0]", "normal = [{v}, 0.0, 0.0]",
     "source.boundary[0].select.halfspace.normal"),
    ("rotate", "axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, {v}]", "source.mesh.rotate.axis"),
]


@pytest.mark.parametrize(("old", "new", "key"), [d[1:] for d in DIRECTIONS],
                         ids=[d[0] for d in DIRECTIONS])
@pytest.mark.parametrize("value", ["1e-310", "5e-324", "-2e-308"])
def test_subnormal_direction_is_refused(tmp_path, old, new, key, value):
    with pytest.raises(InputError) as err:
        _load(tmp_path, ROTATED.replace(old, new.format(v=value)))
    assert "too short to give a direction" in str(err.value)
    assert str(err.value).endswith(f"(case.toml, {key})")


@pytest.mark.parametrize(("old", "new", "key"), [d[1:] for d in DIRECTIONS],
                         ids=[d[0] for d in DIRECTIONS])
@pytest.mark.parametrize("value", ["1e-300", "2.2250738585072014e-308", "1e308", "-1.7e308"])
def test_tiny_and_huge_directions_are_accepted(tmp_path, old, new, key, value):
    # normalised later by their largest component, they give their true direction
    _load(tmp_path, ROTATED.replace(old, new.format(v=value)))
