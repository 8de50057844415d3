"""Benchmark: one JSBSim adapter step (FDM step + the SI/ENU state) against one bare
``FGFDMExec.run()`` of the same P 200 model, same process, 120 Hz. Goal: ratio <= 1.5.

Both are timed on the same FDM, trimmed at 20 m/s, 100 m MSL, MTOW, calm air (re-trimmed
every few blocks; with the trimmed controls held the flight stays trimmed). Short blocks
alternate (adapter, bare, adapter held, bare, ...) so that load from other processes hits both
alike, and the best block of each counts: on a shared 2-core machine a block that no other
process interrupted is the honest cost. ``value`` is the ratio with
a new command every step (the loop's worst case); ``ratio_held_command`` holds the command
(what a 120 Hz FDM sees between slower autopilot updates).

Prints one JSON line last.
"""

from __future__ import annotations

import json
import time

from sna.dynamics.interface import SurfaceCommand
from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM

N_STEPS = 200
REPEATS = 300
RETRIM_EVERY = 25
GOAL = 1.5


def main() -> int:
    fdm = JSBSimFDM(FdmConfig(payload_kg=1.0, rate_hz=120.0, origin_alt_msl_m=0.0))

    def trimmed() -> tuple[SurfaceCommand, SurfaceCommand]:
        tp = fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
        held = SurfaceCommand(tp.aileron_norm, tp.elevator_norm, tp.rudder_norm, tp.throttle_norm)
        nudged = held._replace(elevator_norm=tp.elevator_norm + 1e-9)
        return held, nudged

    held, nudged = trimmed()

    def adapter(vary: bool) -> float:
        step = fdm.step
        commands = (held, nudged) * (N_STEPS // 2) if vary else (held,) * N_STEPS
        t0 = time.perf_counter()
        for cmd in commands:
            step(cmd)
        return (time.perf_counter() - t0) / N_STEPS

    def bare() -> float:
        run = fdm._fdm.run  # the baseline: JSBSim alone
        t0 = time.perf_counter()
        for _ in range(N_STEPS):
            run()
        return (time.perf_counter() - t0) / N_STEPS

    adapter(True), bare()  # warm-up
    best = {"vary": float("inf"), "held": float("inf"), "bare": float("inf")}
    for i in range(REPEATS):
        if i % RETRIM_EVERY == 0:
            held, nudged = trimmed()
        best["vary"] = min(best["vary"], adapter(True))
        best["bare"] = min(best["bare"], bare())
        best["held"] = min(best["held"], adapter(False))
        best["bare"] = min(best["bare"], bare())
    fdm.close()
    ratio = best["vary"] / best["bare"]
    print(
        json.dumps(
            {
                "benchmark": "fdm_adapter",
                "value": round(ratio, 3),
                "unit": "adapter step / bare fdm.run()",
                "goal": GOAL,
                "meets": ratio <= GOAL,
                "ratio_held_command": round(best["held"] / best["bare"], 3),
                "bare_step_us": round(best["bare"] * 1e6, 3),
                "adapter_step_us": round(best["vary"] * 1e6, 3),
                "rate_hz": 120.0,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
