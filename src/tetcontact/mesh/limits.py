"""Checks of a generated shape before Gmsh runs: parameter ranges and the element count.

Gmsh either fails with an unhelpful message or runs for hours on parameters that are
plainly impossible or far too large. Everything that can be decided from the parameters
alone is decided here, and reported as :class:`MeshParamError` naming the parameter, so
that the command line can say ``--size`` and a scenario ``target.mesh.size``.

The element count is estimated as ``TETS_PER_SIZE_CUBED * integral of h(x)^-3 dV`` over
the body, ``h`` the element-size field of :mod:`tetcontact.mesh.generate` (``size``
everywhere; with a refinement, ``refine.size`` within ``refine.radius`` of the point,
growing linearly to ``size`` over a further ``2 (size - refine.size)``). The refined part
is integrated radially around the refinement point, with the fraction of each sphere
around it that lies inside the body sampled on 2 000 directions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tetcontact.errors import InputError

__all__ = [
    "DEFAULT_MAX_ELEMENTS",
    "TETS_PER_SIZE_CUBED",
    "MIN_EXTENT",
    "MAX_EXTENT",
    "MeshParamError",
    "ShapeEstimate",
    "check_shape",
    "as_length",
    "as_vector3",
    "format_count",
]

#: Default limit on the estimated element count of one generated mesh (about 30 GB of
#: memory for the solve at tet4; override with ``run.max_elements`` or ``--force``).
DEFAULT_MAX_ELEMENTS = 20_000_000

#: Gmsh's Delaunay meshes hold about this many tetrahedra per ``size^3`` of volume.
#: Measured with Gmsh 4.15 (tests/mesh/test_limits.py): real count / (V / h^3) = 4.52 to
#: 5.32 on spheres, boxes, a plate, a cylinder and refined hemispheres and spheres of 560
#: to 772 000 tets (larger meshes towards 4.5, coarse ones towards 5.3); so the estimate
#: is within -6 % / +11 % of the real count. A regular tetrahedron of edge h would give 8.5.
TETS_PER_SIZE_CUBED = 4.8

#: Range of body dimensions [m] Gmsh/OpenCASCADE meshes reliably: its geometric
#: tolerances are absolute (1e-7 in model units), so a box 1e-7 m thick fails and a
#: sphere of radius 1e7 m has no tetrahedra. Larger or smaller bodies: generate at a
#: sane scale and use ``mesh.scale``.
MIN_EXTENT = 1e-6
MAX_EXTENT = 1e6


class MeshParamError(InputError):
    """A shape parameter Gmsh cannot mesh: ``what`` is wrong with ``param`` (``"size"``,
    ``"radius"``, ``"refine.size"``, ... or ``""`` for the shape as a whole)."""

    def __init__(self, what: str, param: str = ""):
        self.what, self.param = what, param
        super().__init__(f"{what} ({param or 'shape'})")

    def __reduce__(self):  # pickled from the meshing child process
        return (type(self), (self.what, self.param))

    def located(self, where: str, key: str) -> InputError:
        """The same error ending in ``(<where>, <key>.<param>)``, e.g. a scenario key."""
        full = f"{key}.{self.param}" if self.param else key
        return InputError(f"{self.what} ({where}, {full})")


class ShapeEstimate(NamedTuple):
    """Size of a shape: ``volume`` [m^3], ``min_extent`` [m] (its thinnest dimension) and
    the estimated tetrahedron count ``elements`` (float, may be ``inf``)."""

    volume: float
    min_extent: float
    elements: float


def format_count(n: float) -> str:
    """An element count for messages: ``'4.4 million'``, ``'1.2e+12'``."""
    if not math.isfinite(n) or n >= 1e15:
        return "more than 1e15"
    if n >= 1e6:
        return f"{n / 1e6:.3g} million"
    return f"{n:.3g}"


def as_vector3(value, param: str) -> np.ndarray:
    """``value`` as 3 finite float64 numbers ``shape=(3,)``, else :class:`MeshParamError`
    naming ``param``."""
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise MeshParamError(f"must be 3 numbers, got {value!r}", param) from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise MeshParamError(f"must be 3 finite numbers, got {value!r}", param)
    return v


def _vec(value, param: str) -> np.ndarray:
    v = as_vector3(value, param)
    if np.abs(v).max() > MAX_EXTENT:
        raise MeshParamError(f"coordinates beyond {MAX_EXTENT:g} m are outside what Gmsh "
                             f"meshes reliably, got {v.tolist()}", param)
    return v


def as_length(value, param: str) -> float:
    """``value`` as a finite length > 0 [m], else :class:`MeshParamError` naming ``param``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MeshParamError(f"must be a number, got {value!r}", param) from None
    if not math.isfinite(v) or v <= 0:
        raise MeshParamError(f"must be a finite length > 0 m, got {value!r}", param)
    return v


def _in_range(v: float, what: str, param: str) -> None:
    if not MIN_EXTENT <= v <= MAX_EXTENT:
        raise MeshParamError(
            f"{what} {v:g} m is outside the range Gmsh meshes reliably ({MIN_EXTENT:g} to "
            f"{MAX_EXTENT:g} m; its tolerances are absolute); generate the shape at a "
            "sane scale and scale it (mesh.scale)", param)


def _shape_geometry(shape: str, params: dict):
    """(volume, area, extents {param: (what, value)}, inside(points) -> bool)."""
    if shape in ("sphere", "hemisphere"):
        c = _vec(params.get("center", (0.0, 0.0, 0.0)), "center")
        r = as_length(params.get("radius", 1.0), "radius")
        _in_range(r, "radius", "radius")
        if shape == "sphere":
            def inside(x):
                return np.einsum("ij,ij->i", x - c, x - c) <= r * r
            return 4 / 3 * math.pi * r**3, {"radius": ("diameter", 2 * r)}, inside
        a = _vec(params.get("axis", (0.0, 0.0, 1.0)), "axis")
        n = float(np.linalg.norm(a))
        if not n > 0 or not math.isfinite(n):
            raise MeshParamError("must be a non-zero vector", "axis")
        a = a / n

        def inside(x):
            d = x - c
            return (np.einsum("ij,ij->i", d, d) <= r * r) & (d @ a >= 0)
        return 2 / 3 * math.pi * r**3, {"radius": ("height (its radius)", r)}, inside
    if shape == "box":
        lo = _vec(params.get("lower", (0.0, 0.0, 0.0)), "lower")
        hi = _vec(params.get("upper", (1.0, 1.0, 1.0)), "upper")
        if not (hi > lo).all():
            raise MeshParamError(f"upper {hi.tolist()} must exceed lower {lo.tolist()} in x, "
                                 "y and z", "upper")
        ext = hi - lo
        for k, e in enumerate(ext):
            _in_range(float(e), f"the box's {'xyz'[k]} extent", "upper")

        def inside(x):
            return np.all((x >= lo) & (x <= hi), axis=1)
        k = int(np.argmin(ext))
        return float(np.prod(ext)), {"upper": (f"{'xyz'[k]} extent", float(ext[k]))}, inside
    if shape == "cylinder":
        b = _vec(params.get("base", (0.0, 0.0, 0.0)), "base")
        a = _vec(params.get("axis", (0.0, 0.0, 1.0)), "axis")
        r = as_length(params.get("radius", 1.0), "radius")
        h = float(np.linalg.norm(a))
        if not h > 0:
            raise MeshParamError("must be a non-zero vector (its length is the height)", "axis")
        _in_range(h, "height (the axis length)", "axis")
        _in_range(r, "radius", "radius")
        _vec(b + a, "axis")  # the top centre, too, within the range
        u = a / h

        def inside(x):
            d = x - b
            t = d @ u
            perp = d - np.outer(t, u)
            return (t >= 0) & (t <= h) & (np.einsum("ij,ij->i", perp, perp) <= r * r)
        thin = {"axis": ("height (axis length)", h)} if h <= 2 * r else {
            "radius": ("diameter", 2 * r)}
        return math.pi * r * r * h, thin, inside
    raise MeshParamError(f"unknown shape {shape!r}", "shape")


def _fibonacci_directions(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = math.pi * (3 - math.sqrt(5)) * k
    s = np.sqrt(1 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _refined_integral(inside, point, radius: float, fine: float, size: float) -> float:
    """Integral over the body of ``h^-3 - size^-3`` [m^-3] within the refinement."""
    dirs = _fibonacci_directions(2000)
    p = np.asarray(point, dtype=np.float64)

    def shell_fraction(r: np.ndarray) -> np.ndarray:  # (k,) fraction of each sphere inside
        x = p + r[:, None, None] * dirs[None, :, :]
        return inside(x.reshape(-1, 3)).reshape(r.size, -1).mean(axis=1)

    n = 128
    # constant part: r in [0, radius], h = fine
    r = (np.arange(n) + 0.5) / n * radius
    inner = float(np.sum(4 * math.pi * r**2 * shell_fraction(r)) * radius / n)
    inner *= fine**-3 - size**-3
    # transition: r = radius + 2 (h - fine), h from fine to size; log-spaced in h
    t = (np.arange(n) + 0.5) / n
    h = fine * (size / fine) ** t
    dh = h * math.log(size / fine) / n
    r = radius + 2 * (h - fine)
    outer = float(np.sum(4 * math.pi * r**2 * shell_fraction(r) * (h**-3 - size**-3) * 2 * dh))
    return inner + outer


def check_shape(shape: str, params: dict, size, refine=None,
                max_elements: float | None = DEFAULT_MAX_ELEMENTS,
                surface_only: bool = False) -> ShapeEstimate:
    """Check a shape's parameters and estimate its element count before meshing.

    Args:
        shape: ``"sphere"``, ``"hemisphere"``, ``"box"`` or ``"cylinder"``.
        params: The generator's geometric keywords (``center``, ``radius`` [m], ...).
        size: Global element size [m].
        refine: ``None`` or ``(point (3,) [m], radius [m], size [m])``.
        max_elements: Refuse above this estimated count (``None``: no limit).
        surface_only: The mesh of a rigid body, of which only the surface is used: a box
            may then be thinner than the element size (``generate_box`` gives it one
            structured element layer across).

    Returns:
        ShapeEstimate.

    Raises:
        MeshParamError: naming the parameter (a non-finite or non-positive value, a
            dimension outside ``MIN_EXTENT..MAX_EXTENT``, an element size not smaller than
            the body's thinnest dimension, an estimate above ``max_elements``).

    A size equal to the thinnest dimension is accepted (Gmsh makes one layer); above it
    Gmsh fails ("Invalid boundary mesh") or crashes (a sphere at 1.5 times its diameter).
    """
    volume, thin, inside = _shape_geometry(shape, params)
    size = as_length(size, "size")
    ((thin_what, thin_value),) = thin.values()
    one_layer = surface_only and shape == "box"
    if size > thin_value and not one_layer:  # Gmsh then fails, crashes, or makes slivers
        raise MeshParamError(
            f"element size {size:g} m exceeds the {shape}'s {thin_what} {thin_value:g} m; "
            f"Gmsh cannot fit tetrahedra across it (a size of at most {thin_value / 3:.3g} m "
            "gives three elements across; a rigid box may be thinner than its size)", "size")
    with np.errstate(over="ignore", divide="ignore"):
        count = float(volume / np.float64(size) ** 3)
    if refine is not None:
        point, radius, fine = refine
        point = _vec(point, "refine.point")
        radius = as_length(radius, "refine.radius")
        fine = as_length(fine, "refine.size")
        if radius > MAX_EXTENT:
            _in_range(radius, "refine.radius", "refine.radius")
        if fine < size:
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                count += _refined_integral(inside, point, radius, np.float64(fine), size)
    estimate = TETS_PER_SIZE_CUBED * count
    if max_elements is not None and not estimate <= max_elements:
        where = "refine.size" if refine is not None and refine[2] < size else "size"
        raise MeshParamError(
            f"this {shape} would need about {format_count(estimate)} tetrahedra (estimated "
            f"from its volume {volume:.3g} m^3 and the element size), above the limit of "
            f"{format_count(max_elements)}; choose a larger element size, or raise the limit "
            "(run.max_elements in a scenario, --force on the command line)", where)
    return ShapeEstimate(volume=volume, min_extent=thin_value, elements=estimate)
