"""Flight dynamics backends behind one interface: commands in, SI/ENU aircraft state out."""

from sna.dynamics.interface import AircraftState, SurfaceCommand

__all__ = ["AircraftState", "SurfaceCommand"]
