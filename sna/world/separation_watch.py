"""The truth separation of a moving aircraft, computed only where it can matter (issue 16).

The loop needs the aircraft's separation from the obstacles (:meth:`Separation.min_separation`)
for two things only: whether it touches one (the separation at most a radius) and the smallest
separation of the run. Both need the exact value only when it is small. The separation is
1-Lipschitz in the point and in the obstacles' displacement (the distance to a set is), so from
the value ``s0`` computed at point ``p0`` and time ``t0``, the value at ``p`` and ``t`` is at least

    floor = s0 - |p - p0| - v_max |t - t0| - margin

with ``v_max`` the fastest obstacle's speed (a constant velocity's norm, a waypoint track's
fastest leg) and a margin far above the rounding error of the kernel's distances. A caller that
compares the separation with a level compares the floor first and asks for the exact value
(:meth:`SeparationWatch.exact_m`, which moves the reference) only when the floor is not above
it: the decisions and the minimum are the same as if every step were computed.
"""

from __future__ import annotations

import math

from sna.world.separation import Separation
from sna.world.shapes import ConstantVelocity, Static, WaypointTrack, World

__all__ = ["SeparationWatch", "fastest_obstacle_mps"]

_MARGIN = 1e-6
"""The floor's margin relative to the magnitude of the reference (m, plus 1 m): a computed
separation errs by about 1e-15 of it."""


def fastest_obstacle_mps(world: World) -> float:
    """The largest speed of any obstacle of ``world`` at any time (m/s; 0 when all stand)."""
    fastest = 0.0
    for obstacle in world.obstacles:
        motion = obstacle.motion
        if isinstance(motion, ConstantVelocity):
            fastest = max(fastest, math.hypot(*motion.vel_enu_mps))
        elif isinstance(motion, WaypointTrack):
            legs = zip(motion.times_s, motion.times_s[1:], strict=False)
            for k, (t0, t1) in enumerate(legs):
                a, b = motion.offsets_enu_m[k], motion.offsets_enu_m[k + 1]
                fastest = max(fastest, math.dist(a, b) / (t1 - t0))
        elif not isinstance(motion, Static):
            return math.inf  # no bound: every query is computed
    return fastest


class SeparationWatch:
    """The separation of one aircraft against one world's obstacles, as a floor per query and
    an exact value on demand (module docstring)."""

    __slots__ = ("_margin", "_query", "_ref", "_speed_mps")

    def __init__(self, separation: Separation) -> None:
        self._query = separation.min_separation
        self._speed_mps = fastest_obstacle_mps(separation.world)
        self._ref = (0.0, 0.0, 0.0, 0.0, -math.inf)  # x, y, z, t, separation: no floor yet
        self._margin = 0.0

    def floor_m(self, x: float, y: float, z: float, t_s: float) -> float:
        """A lower bound of the separation (m) at ENU point (``x``, ``y``, ``z``) and time
        ``t_s``: -inf before the first exact value, or NaN for a non-finite point."""
        x0, y0, z0, t0, s0 = self._ref
        return (
            s0 - math.hypot(x - x0, y - y0, z - z0) - self._speed_mps * abs(t_s - t0) - self._margin
        )

    def exact_m(self, x: float, y: float, z: float, t_s: float) -> float:
        """The separation (m) at that point and time (:meth:`Separation.min_separation`), kept
        as the reference of the next floors."""
        s = self._query((x, y, z), t_s)[0]
        if math.isfinite(s) and math.isfinite(x + y + z + t_s):
            self._ref = (x, y, z, t_s, s)
            self._margin = _MARGIN * (1.0 + abs(x) + abs(y) + abs(z) + abs(s))
        return s
