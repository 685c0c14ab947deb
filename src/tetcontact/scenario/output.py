"""``[output]``: what the figures show."""

from __future__ import annotations

import math

from pydantic import model_validator

from tetcontact.scenario.fields import NonZero, Table, Vec3
from tetcontact.scenario.messages import KeyedError

__all__ = ["Output", "Section"]



class Section(Table):
    point: Vec3
    normal: NonZero

    @model_validator(mode="after")
    def _finite(self) -> Section:
        length = math.sqrt(sum(c * c for c in self.normal))
        if not length > 0 or not math.isfinite(length):
            raise KeyedError("must be a vector of finite, non-zero length", ("normal",))
        return self


class Output(Table):
    """``[output]``: what the figures show."""

    section: Section | None = None
