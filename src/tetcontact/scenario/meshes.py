"""A body's ``mesh`` table: a file or a generated shape (one model per shape, from
``mesh.generate.SHAPES``) and its placement."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from pydantic import create_model, model_validator

from tetcontact.scenario.fields import (
    SHAPES,
    Direction,
    NonZero,
    Number,
    Positive,
    Str,
    Table,
    Vec3,
    tagged_union,
)
from tetcontact.scenario.messages import KeyedError

__all__ = ["FileMesh", "Mesh", "Refinement", "Rotate", "SHAPE_MODELS", "Shaped"]



class Rotate(Table):
    axis: Direction
    angle: Number  # degrees


class Refinement(Table):
    point: Vec3
    radius: Positive
    size: Positive


#: Applied in the order scale (about the origin), rotate (about the origin), translate.
_PLACEMENT: dict[str, Any] = {"translate": (Vec3 | None, None), "rotate": (Rotate | None, None),
                              "scale": (Positive | None, None)}
FileMesh = create_model("FileMesh", __base__=Table, __doc__="A mesh file (.msh), placed.",
                        file=(Str, ...), **_PLACEMENT)


class Shaped(Table):
    """A generated Gmsh shape: ``shape``, its generator's keywords ``params`` (in order),
    ``refine``, then the placement (the models are made by ``_shape_model``)."""

    params: ClassVar[tuple[str, ...]] = ()

    @model_validator(mode="after")
    def _ordered_corners(self) -> Shaped:
        lower, upper = getattr(self, "lower", None), getattr(self, "upper", None)
        if lower is not None and any(h <= lo for lo, h in zip(lower, upper, strict=True)):
            raise KeyedError(f"upper {list(upper)} must exceed lower {list(lower)} in every "
                             "component", ("upper",))
        return self


def _shape_model(name: str, keys: dict[str, Any]) -> type[Shaped]:
    model = create_model(f"{name.capitalize()}Mesh", __base__=Shaped, shape=(Str, ...), **keys,
                         refine=(Refinement | None, None), **_PLACEMENT)
    model.params = tuple(keys)
    return model


_SIZE = {"size": (Positive, ...)}  # the element size [m] given to Gmsh
#: Each generator's keys (``mesh.generate.SHAPES``), in its keywords' order.
SHAPE_MODELS: dict[str, type[Shaped]] = {
    "sphere": _shape_model("sphere", {"center": (Vec3, ...), "radius": (Positive, ...),
                                      **_SIZE}),
    "hemisphere": _shape_model("hemisphere", {"center": (Vec3, ...), "radius": (Positive, ...),
                                              **_SIZE, "axis": (NonZero, (0.0, 0.0, 1.0))}),
    "box": _shape_model("box", {"lower": (Vec3, ...), "upper": (Vec3, ...), **_SIZE}),
    "cylinder": _shape_model("cylinder", {"base": (Vec3, ...), "axis": (NonZero, ...),
                                          "radius": (Positive, ...), **_SIZE}),
}
assert set(SHAPE_MODELS) == set(SHAPES), "a generator without its scenario keys"


def _mesh_tag(table: Any) -> str | None:
    if not isinstance(table, Mapping):
        return None
    if "file" in table:
        return "mesh:file"
    shape = table.get("shape")
    return f"shape:{shape}" if isinstance(shape, str) and shape in SHAPE_MODELS else None


Mesh = tagged_union({"mesh:file": FileMesh, **{f"shape:{n}": m for n, m in SHAPE_MODELS.items()}},
              "shape", SHAPES, _mesh_tag, " (or 'file')")
