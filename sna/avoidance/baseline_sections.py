"""The scenario sections of the outside baselines (issue 19): ``[mvp]``, ``[bands]``, ``[vfh]``.

Each is a strict frozen config model (:class:`~sna.config.ConfigModel`) read by its strategy's
factory: :mod:`sna.avoidance.mvp`, :mod:`sna.avoidance.bands`, :mod:`sna.avoidance.vfh`. Degrees
appear only here (``_deg``); the strategies take radians. They live apart from the strategies so
that loading a scenario imports no kernel. A section is optional (its defaults apply) and is
read only when its strategy flies. The defaults and their sources are in the README's
*Baselines from outside the paper*.
"""

from __future__ import annotations

import math

import pydantic
from pydantic import Field

from sna.config import ConfigModel

__all__ = ["BandsSection", "HeadingCommandFields", "MvpSection", "VfhSection"]


class HeadingCommandFields(ConfigModel):
    """How a commanded course reaches the path follower (shared by the three baselines)."""

    rebuild_deg: float = Field(
        5.0, gt=0.0, le=45.0, description="a new heading path when the wanted course moves more"
    )
    min_turn_radius_m: float = Field(
        60.0, gt=0.0, le=2000.0, description="tightest turn of a heading path and of the rejoin"
    )
    rejoin_ahead_m: float = Field(
        150.0, gt=0.0, le=5000.0, description="rejoin the planned path at least this far ahead"
    )

    @property
    def rebuild_rad(self) -> float:
        return math.radians(self.rebuild_deg)


class MvpSection(HeadingCommandFields):
    """Modified Voltage Potential (Hoekstra et al. 2002; BlueSky's ``MVP`` resolver)."""

    pz_radius_m: float = Field(
        30.0, gt=0.0, le=20000.0, description="horizontal protected zone radius"
    )
    pz_half_height_m: float = Field(
        15.0, gt=0.0, le=2000.0, description="vertical protected zone half height"
    )
    lookahead_s: float = Field(20.0, gt=0.0, le=600.0, description="conflict look-ahead time")
    resolution_factor: float = Field(
        1.05, ge=1.0, le=3.0, description="BlueSky's resofach: the zone resolved to, x radius"
    )
    vertical: bool = Field(
        False, description="also fly MVP's vertical resolution (climbs only: an altitude offset)"
    )
    max_altitude_offset_m: float = Field(
        60.0, ge=0.0, le=500.0, description="bound of the vertical resolution's climb"
    )
    climb_rate_mps: float = Field(3.0, gt=0.0, le=10.0, description="rate of that climb")
    memory_s: float = Field(
        10.0, gt=0.0, le=120.0, description="a track unseen for this long is no intruder"
    )


class BandsSection(HeadingCommandFields):
    """DAIDALUS-style heading and altitude bands (Muñoz et al. 2015, NASA/TM-2015-218804)."""

    dthr_m: float = Field(
        50.0, gt=0.0, le=20000.0, description="well-clear horizontal distance threshold"
    )
    zthr_m: float = Field(
        15.0, gt=0.0, le=2000.0, description="well-clear vertical distance threshold"
    )
    lookahead_s: float = Field(25.0, gt=0.0, le=600.0, description="bands look-ahead time")
    step_deg: float = Field(1.0, gt=0.0, le=15.0, description="heading resolution of the bands")
    max_turn_deg: float = Field(
        90.0, gt=0.0, le=180.0, description="headings searched on either side of the path course"
    )
    hysteresis_deg: float = Field(
        10.0, ge=0.0, le=90.0, description="keep the chosen side unless the other is this nearer"
    )
    persistence_s: float = Field(
        3.0, ge=0.0, le=60.0, description="the path course stays clear this long before rejoin"
    )
    vertical: bool = Field(
        False, description="when no heading is free, climb to the lowest free altitude band"
    )
    max_altitude_offset_m: float = Field(60.0, ge=0.0, le=500.0, description="altitude bands' top")
    altitude_step_m: float = Field(5.0, gt=0.0, le=100.0, description="altitude bands' step")
    climb_rate_mps: float = Field(3.0, gt=0.0, le=10.0, description="rate of that climb")
    memory_s: float = Field(
        10.0, gt=0.0, le=120.0, description="a track unseen for this long is no intruder"
    )

    @property
    def step_rad(self) -> float:
        return math.radians(self.step_deg)

    @property
    def max_turn_rad(self) -> float:
        return math.radians(self.max_turn_deg)

    @property
    def hysteresis_rad(self) -> float:
        return math.radians(self.hysteresis_deg)


class VfhSection(HeadingCommandFields):
    """VFH+ (Ulrich & Borenstein 1998) over the occupancy map of the range returns."""

    sector_deg: float = Field(
        5.0, ge=0.5, le=30.0, description="angular resolution alpha (at most 720 sectors)"
    )
    window_m: float = Field(
        200.0, gt=0.0, le=2000.0, description="radius of the active window around the aircraft"
    )
    safety_m: float = Field(
        20.0, ge=0.0, le=500.0, description="r_r+s: aircraft radius plus safety distance"
    )
    tau_low: float = Field(
        0.5, ge=0.0, description="binary histogram: free below this (hysteresis low)"
    )
    tau_high: float = Field(
        1.0, gt=0.0, description="binary histogram: blocked above this (hysteresis high)"
    )
    wide_sectors: int = Field(
        16, ge=2, le=72, description="s_max: an opening of more sectors is wide"
    )
    mu_target: float = Field(5.0, ge=0.0, description="cost weight of the goal direction (mu1)")
    mu_heading: float = Field(2.0, ge=0.0, description="cost weight of the heading (mu2)")
    mu_previous: float = Field(2.0, ge=0.0, description="cost weight of the last choice (mu3)")
    lookahead_m: float = Field(
        150.0, gt=0.0, le=2000.0, description="goal direction: the planned path this far ahead"
    )
    cell_m: float = Field(2.0, ge=0.1, le=20.0, description="occupancy grid cell size")
    margin_m: float = Field(400.0, ge=0.0, le=5000.0, description="the grid: path box grown")

    @pydantic.model_validator(mode="after")
    def _ordered(self) -> VfhSection:
        if not self.tau_low < self.tau_high:
            raise ValueError(f"tau_low ({self.tau_low}) must be < tau_high ({self.tau_high})")
        sectors = 360.0 / self.sector_deg
        if abs(sectors - round(sectors)) > 1e-6:
            raise ValueError(f"sector_deg ({self.sector_deg:g}) must divide 360")
        return self

    @property
    def sector_rad(self) -> float:
        return math.radians(self.sector_deg)
