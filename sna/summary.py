"""The one-screen summary ``sna run`` prints after a flight."""

from __future__ import annotations

import math
from pathlib import Path

from sna.sim import RunResult

__all__ = ["format_run_summary"]


def format_run_summary(result: RunResult, out_dir: Path | None = None) -> str:
    """A few aligned lines: outcome, time, distance, energy, separation, where the files are."""
    rows: list[tuple[str, str]] = [
        ("scenario", result.scenario),
        ("seed", str(result.seed)),
        ("outcome", result.outcome.value + (f" ({result.message})" if result.message else "")),
        ("sim time", f"{result.sim_time_s:.2f} s"),
        ("path flown", f"{result.path_length_m:.1f} m"),
        ("energy used", f"{result.energy_used_wh:.3f} Wh"),
        (
            "min separation",
            "no obstacles"
            if result.min_separation_m is None
            else f"{result.min_separation_m:.1f} m",
        ),
    ]
    if result.rms_cross_track_m is not None:
        rows.append(
            (
                "tracking",
                f"cross-track RMS {result.rms_cross_track_m:.2f} m, "
                f"max {result.max_cross_track_m:.2f} m; altitude error max "
                f"{result.max_altitude_error_m:.2f} m (after the first 10 s)",
            )
        )
    for detection in result.detections:
        east, north, _ = detection["position_enu_m"]
        rows.append(
            (
                "detection",
                f"t {detection['t_s']:.1f} s, D {detection['range_m']:.1f} m from "
                f"({east:.0f}, {north:.0f}): category {detection['category']}, "
                f"{detection['direction']}",
            )
        )
    for manoeuvre in result.manoeuvres:
        rows.append(
            (
                "manoeuvre",
                f"{manoeuvre['kind']} {manoeuvre['direction']} {manoeuvre['drift_deg']:.0f} deg, "
                f"{manoeuvre['t_start_s']:.1f}-{manoeuvre['t_end_s']:.1f} s",
            )
        )
    state = result.final_state
    if state is not None and state.is_finite():
        rows.append(
            (
                "final state",
                f"E {state.east_m:.1f} m, N {state.north_m:.1f} m, {state.alt_msl_m:.1f} m MSL, "
                f"{state.airspeed_mps:.1f} m/s, "
                f"heading {math.degrees(state.heading_rad) % 360:.1f}°, "
                f"battery {100 * state.battery_soc:.1f} %",
            )
        )
    if out_dir is not None:
        rows.append(("result", str(out_dir / "result.json")))
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)
