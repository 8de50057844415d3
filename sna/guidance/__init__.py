"""Guidance: following the planned (or replanned) path."""

from sna.guidance.path_follower import (
    FollowerParams,
    FollowerState,
    GuidanceCommand,
    PathFollower,
    bank_from_course,
    follower_start,
    follower_step,
    swap_path,
    wrap_angle,
)

__all__ = [
    "FollowerParams",
    "FollowerState",
    "GuidanceCommand",
    "PathFollower",
    "bank_from_course",
    "follower_start",
    "follower_step",
    "swap_path",
    "wrap_angle",
]
