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
