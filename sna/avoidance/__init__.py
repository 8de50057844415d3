"""Avoidance: the paper's adapted flight path (section IV.A) and planning on the map (IV.B)."""
