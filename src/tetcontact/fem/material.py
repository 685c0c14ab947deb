"""``Material(E, nu)``: the name the steppers, the validation and the tests use for the
isotropic linear-elastic material, ``tetcontact.materials.LinearElastic`` (paper eqs. 2
and 5). Other materials live in ``tetcontact.materials``."""

from __future__ import annotations

from tetcontact.materials.linear import LinearElastic

__all__ = ["Material"]

Material = LinearElastic
"""Isotropic linear-elastic material ``Material(E [Pa], nu [-])`` (= ``LinearElastic``)."""
