"""The base of every component's config model (a section of the scenario schema).

Each part of a run owns its config: a frozen, strict pydantic model defined next to the part
(the laser's :class:`~sna.sensing.laser.LaserSpec`, the scenario sections in
:mod:`sna.scenario`), with its bounds declared once, on its fields. The scenario schema is the
composition of these models; the builder hands each part its own model (Drake's hardware_sim
pattern). Unknown keys, wrong types, NaN/inf and out-of-range values are errors.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from sna.limits import MAX_COORD_M

__all__ = ["ConfigModel", "Coord", "Vec2", "Vec3", "as_tuple"]


def as_tuple(value: Any) -> Any:
    """TOML arrays arrive as lists; fixed-size vectors are tuples in the schema."""
    return tuple(value) if isinstance(value, list) else value


Coord = Annotated[float, Field(ge=-MAX_COORD_M, le=MAX_COORD_M)]
"""A coordinate or offset in metres, bounded to a sane mission size (:mod:`sna.limits`)."""
Vec2 = Annotated[tuple[Coord, Coord], BeforeValidator(as_tuple)]
Vec3 = Annotated[tuple[Coord, Coord, Coord], BeforeValidator(as_tuple)]


class ConfigModel(BaseModel):
    """Strict, frozen, no unknown keys, no NaN/inf, defaults validated too."""

    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, frozen=True, validate_default=True
    )
