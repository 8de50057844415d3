"""Autopilot: control laws stepped with plain floats (the discrete PID) and, later, the loops
designed with python-control from the linearized P 200."""

from sna.autopilot.pid import AntiWindup, DerivativeMethod, Pid, PidGains, PidLimits

__all__ = ["AntiWindup", "DerivativeMethod", "Pid", "PidGains", "PidLimits"]
