"""Table 2 of the paper as a frozen configuration, plus the advisory vocabulary (section IV.A).

Table 2 (distance ``D`` to the sensed obstacle → manoeuvre category and drift angle dθ):

=========  =======================  =====
category   distance                 dθ
=========  =======================  =====
I          D < 150 m                15°
II         150 m <= D < 300 m       10°
III        300 m <= D               5°
=========  =======================  =====

The boundaries belong to the farther category: ``D = 150 m`` is II, ``D = 300 m`` is III.

Moving obstacles (section IV.A's TCAS analogy) are also classified by their time to go
``tau = D / closing speed``: TCAS issues a traffic advisory (TA) around tau = 20 s and a resolution
advisory (RA) around tau = 10 s (../shared/NOTES.md; the paper's 300 m and 150 m at 15.3 m/s are
tau = 19.6 s and 9.8 s). Here those two times are the tau boundaries of the categories:
``tau <= ra_time_to_go_s`` → I, ``tau <= ta_time_to_go_s`` → II, else III; a moving obstacle gets
the more severe of its distance and its tau category (:meth:`CategoryTable.classify_moving`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from sna.errors import InputError

__all__ = [
    "AdvisoryLevel",
    "Category",
    "CategoryTable",
    "Direction",
    "more_severe",
]


class Category(StrEnum):
    """Manoeuvre category of Table 2; I is the most severe (closest)."""

    I = "I"  # noqa: E741 (the paper's Roman numeral)
    II = "II"
    III = "III"

    @property
    def severity(self) -> int:
        """3 for I, 2 for II, 1 for III: larger is more severe."""
        return _SEVERITY[self]


_SEVERITY = {Category.I: 3, Category.II: 2, Category.III: 1}


def more_severe(a: Category, b: Category) -> Category:
    """The more severe of two categories (I beats II beats III)."""
    return a if a.severity >= b.severity else b


class Direction(StrEnum):
    """Side of an avoidance manoeuvre: a lateral drift left/right, or a climb (up)."""

    LEFT = "left"
    RIGHT = "right"
    UP = "up"


class AdvisoryLevel(StrEnum):
    """TCAS/GPWS-style advisories (section IV.A)."""

    TA = "TA"
    """Traffic advisory: an obstacle is detected ahead."""
    RA = "RA"
    """Resolution advisory: a lateral manoeuvre starts (or escalates to a larger angle)."""
    PULL_UP = "PULL_UP"
    """GPWS-style warning: terrain or ground ahead within the time-to-impact threshold; climb."""


@dataclass(frozen=True, slots=True)
class CategoryTable:
    """Table 2 with configurable thresholds and drift angles (SI: metres, radians, seconds).

    Defaults are the paper's: 150 m / 300 m and 15° / 10° / 5°; the time-to-go boundaries for
    moving obstacles default to TCAS's 10 s (RA) and 20 s (TA).
    """

    near_m: float = 150.0
    """Below this distance: category I."""
    far_m: float = 300.0
    """At or above this distance: category III (between near and far: II)."""
    drift_i_rad: float = math.radians(15.0)
    drift_ii_rad: float = math.radians(10.0)
    drift_iii_rad: float = math.radians(5.0)
    ra_time_to_go_s: float = 10.0
    """Moving obstacle: tau at or below this → category I (TCAS RA-like)."""
    ta_time_to_go_s: float = 20.0
    """Moving obstacle: tau at or below this → at least category II (TCAS TA-like)."""

    def __post_init__(self) -> None:
        for name in (
            "near_m",
            "far_m",
            "drift_i_rad",
            "drift_ii_rad",
            "drift_iii_rad",
            "ra_time_to_go_s",
            "ta_time_to_go_s",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"{name}: must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name}: must be > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not self.near_m < self.far_m:
            raise InputError(f"near_m: must be < far_m ({self.far_m:g}), got {self.near_m:g}")
        if not self.ra_time_to_go_s < self.ta_time_to_go_s:
            raise InputError(
                f"ra_time_to_go_s: must be < ta_time_to_go_s ({self.ta_time_to_go_s:g}), "
                f"got {self.ra_time_to_go_s:g}"
            )
        if not self.drift_iii_rad <= self.drift_ii_rad <= self.drift_i_rad < math.pi / 2.0:
            raise InputError(
                "drift angles: need drift_iii_rad <= drift_ii_rad <= drift_i_rad < 90°, got "
                f"{self.drift_iii_rad:g}, {self.drift_ii_rad:g}, {self.drift_i_rad:g} rad"
            )

    @classmethod
    def from_degrees(
        cls,
        *,
        near_m: float = 150.0,
        far_m: float = 300.0,
        drift_i_deg: float = 15.0,
        drift_ii_deg: float = 10.0,
        drift_iii_deg: float = 5.0,
        ra_time_to_go_s: float = 10.0,
        ta_time_to_go_s: float = 20.0,
    ) -> CategoryTable:
        """The table with its drift angles in degrees (as a scenario file states them)."""
        return cls(
            near_m,
            far_m,
            math.radians(drift_i_deg),
            math.radians(drift_ii_deg),
            math.radians(drift_iii_deg),
            ra_time_to_go_s,
            ta_time_to_go_s,
        )

    def classify(self, distance_m: float) -> Category:
        """Table 2: the category for the distance ``D`` (metres) to the obstacle."""
        if not math.isfinite(distance_m) or distance_m < 0.0:
            raise ValueError(f"distance_m must be finite and >= 0, got {distance_m!r}")
        if distance_m < self.near_m:
            return Category.I
        if distance_m < self.far_m:
            return Category.II
        return Category.III

    def classify_time_to_go(self, time_to_go_s: float) -> Category:
        """The category for a time to go ``tau`` (s); ``inf`` (not closing) is III."""
        if math.isnan(time_to_go_s) or time_to_go_s < 0.0:
            raise ValueError(f"time_to_go_s must be >= 0, got {time_to_go_s!r}")
        if time_to_go_s <= self.ra_time_to_go_s:
            return Category.I
        if time_to_go_s <= self.ta_time_to_go_s:
            return Category.II
        return Category.III

    def classify_moving(self, distance_m: float, time_to_go_s: float) -> Category:
        """A moving obstacle: the more severe of the distance and the time-to-go category."""
        return more_severe(self.classify(distance_m), self.classify_time_to_go(time_to_go_s))

    def drift_rad(self, category: Category) -> float:
        """The drift angle dθ (radians) of ``category``."""
        if category is Category.I:
            return self.drift_i_rad
        if category is Category.II:
            return self.drift_ii_rad
        return self.drift_iii_rad
