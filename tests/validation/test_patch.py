"""The contact patch test through the validation module (the numbers validation.md shows)."""

import pytest

from tetcontact.validation.hertz import patch_test


@pytest.mark.parametrize("order", [1, 2])
def test_patch_test_round_off(order):
    r = patch_test(order)
    for key in ("szz", "sxx_syy", "shear", "force", "pressure"):
        assert r[key] <= 1e-8, key
    assert r["penetration"] == 0.0
