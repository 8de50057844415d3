"""sna: a sense-and-avoid testbed for small fixed-wing UAVs.

Implements the system of Park & Vörsmann, "Strategies for the Implementation of a Sense and
Avoid System for Unmanned Aerial Vehicles" (TU Braunschweig): the P 200 UAV flown in JSBSim,
a single laser range finder along its longitudinal axis, Bézier avoidance paths and occupancy
maps built with distance transforms.
"""

from typing import Any

__version__ = "0.1.0"

__all__ = ["__version__", "load", "run"]


def __getattr__(name: str) -> Any:
    """``sna.load`` and ``sna.run`` (:mod:`sna.api`), imported on first use so that
    ``import sna`` stays light."""
    if name in ("load", "run"):
        from sna import api

        return getattr(api, name)
    raise AttributeError(f"module 'sna' has no attribute {name!r}")
