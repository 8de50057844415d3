"""Starts that cannot be (issue 14, item 8): an initial position below the ground or the
terrain, or inside an obstacle, is refused by ``sna validate`` and recorded as outcome
``invalid_start`` (not flown) by a campaign draw that samples an obstacle onto it."""

from __future__ import annotations

from sna.world.separation import Separation
from sna.world.shapes import World

__all__ = ["start_problem"]


def start_problem(
    world: World,
    position_enu_m: tuple[float, float, float],
    *,
    contact_height_m: float,
    radius_m: float,
) -> str | None:
    """Why an aircraft cannot start at ``position_enu_m`` (ENU m about the origin) in
    ``world``: ``"<field>: <reason>"`` naming the scenario field to change, or None.

    Below the ground: the height above the ground plane and the terrain under the point is
    at most ``contact_height_m`` (the loop would end at once with ``ground_impact``). Inside an
    obstacle: an obstacle surface (at t = 0) within ``radius_m`` (the loop's ``collision``)."""
    separation = Separation(world)
    height_m = separation.height_above_ground_m(position_enu_m)
    if height_m <= contact_height_m:
        return (
            f"initial.alt_msl_m: the start is {height_m:.1f} m above the ground or terrain "
            f"under ({position_enu_m[0]:g}, {position_enu_m[1]:g}) (needs > {contact_height_m:g} m)"
        )
    if world.obstacles:
        distance_m, obstacle_id = separation.min_separation(position_enu_m, 0.0)
        if distance_m <= radius_m:
            return (
                f"initial.position_m: the start ({position_enu_m[0]:g}, {position_enu_m[1]:g}) "
                f"is {'inside' if distance_m < 0.0 else 'touching'} obstacle {obstacle_id} "
                f"({distance_m:.1f} m from its surface, needs > {radius_m:g} m)"
            )
    return None
