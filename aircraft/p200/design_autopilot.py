"""Design the P 200 autopilot and write aircraft/p200/autopilot_gains.json.

    .venv/bin/python aircraft/p200/design_autopilot.py [--check]

Trims the JSBSim model at the design speeds (15.3 m/s, the P 200's average speed of about
55 km/h, and 20 m/s, the paper's simulation speed) at 100 m MSL with the maximum take-off mass,
linearizes it there, and designs every loop with python-control (method:
:mod:`sna.autopilot.design`). The gains and the margins achieved at both speeds are written to
the gains file the autopilot loads. ``--check`` recomputes and compares instead of writing
(exit 1 on a difference). Deterministic: rerunning reproduces the file byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from sna.autopilot.design import design_autopilot, kinematic_twin_response, plant
from sna.autopilot.gains import save_gains
from sna.autopilot.tecs import TecsLimits
from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM
from sna.errors import TrimError

DESIGN_AIRSPEEDS_MPS = (15.3, 20.0)
DESIGN_ALT_MSL_M = 100.0
CONTROL_RATE_HZ = 60.0
GAINS_FILE = Path(__file__).resolve().parent / "autopilot_gains.json"


TWIN_AIRSPEED_MPS = 20.0  # the kinematic twin copies the P 200 at the paper's speed


def _twin_performance(fdm: JSBSimFDM, model: object) -> dict[str, float]:
    """Cruise power, the largest steady climb rate (bisection on the trimmed flight-path angle
    with throttle <= 1) and the steady full-aileron roll rate at the twin's speed."""
    cruise = fdm.trim(alt_msl_m=DESIGN_ALT_MSL_M, heading_rad=0.0, airspeed_mps=TWIN_AIRSPEED_MPS)
    low, high = 0.0, 0.5
    for _ in range(20):
        gamma = 0.5 * (low + high)
        try:
            ok = (
                fdm.trim(
                    alt_msl_m=DESIGN_ALT_MSL_M,
                    heading_rad=0.0,
                    airspeed_mps=TWIN_AIRSPEED_MPS,
                    flight_path_rad=gamma,
                ).throttle_norm
                <= 1.0
            )
        except TrimError:
            ok = False
        low, high = (gamma, high) if ok else (low, gamma)
    p = model.state_names.index("p_radps")  # type: ignore[attr-defined]
    a = model.input_names.index("aileron_norm")  # type: ignore[attr-defined]
    roll_rate = -model.B[p, a] / model.A[p, p]  # type: ignore[attr-defined]
    return {
        "power_w": round(cruise.battery_power_w, 2),
        "climb_max_mps": round(TWIN_AIRSPEED_MPS * math.sin(low), 3),
        "bank_rate_max_radps": round(float(roll_rate), 4),
    }


CLIMB_GAMMA_RAD = 0.1  # the climb at which the TECS throttle feed-forward is taken


def _throttle_per_gamma(fdm: JSBSimFDM, airspeed_mps: float) -> float:
    """Throttle per rad of flight-path angle: trims level and at ``CLIMB_GAMMA_RAD``."""
    kw = dict(alt_msl_m=DESIGN_ALT_MSL_M, heading_rad=0.0, airspeed_mps=airspeed_mps)
    climb = fdm.trim(**kw, flight_path_rad=CLIMB_GAMMA_RAD).throttle_norm
    return (climb - fdm.trim(**kw).throttle_norm) / CLIMB_GAMMA_RAD


def design_text() -> str:
    """The gains file's text, computed from the model."""
    models = {}
    performance: dict[str, float] = {}
    per_gamma = []
    for airspeed in DESIGN_AIRSPEEDS_MPS:
        config = FdmConfig(payload_kg=1.0, origin_alt_msl_m=0.0)
        with JSBSimFDM(config) as fdm:
            per_gamma.append(_throttle_per_gamma(fdm, airspeed))
            fdm.trim(alt_msl_m=DESIGN_ALT_MSL_M, heading_rad=0.0, airspeed_mps=airspeed)
            models[airspeed] = fdm.linearize()
            if airspeed == TWIN_AIRSPEED_MPS:
                performance = _twin_performance(fdm, models[airspeed])
    ff = sum(per_gamma) / len(per_gamma)
    gains, margins = design_autopilot(models, CONTROL_RATE_HZ, ff)
    twin = kinematic_twin_response(plant(models[TWIN_AIRSPEED_MPS], 1.0 / CONTROL_RATE_HZ), gains)
    twin.update(performance)
    # the twin climbs as the autopilot lets the aircraft climb: the TECS's climb-rate limit
    # caps the steady climb performance
    twin["climb_max_mps"] = min(twin["climb_max_mps"], TecsLimits().climb_max_mps)
    record = [
        {
            "loop": m.loop,
            "airspeed_mps": m.airspeed_mps,
            "gain_margin_db": round(m.gain_margin_db, 2)
            if math.isfinite(m.gain_margin_db)
            else None,
            "phase_margin_deg": round(m.phase_margin_deg, 2)
            if math.isfinite(m.phase_margin_deg)
            else None,
            "crossover_radps": round(m.crossover_radps, 3),
        }
        for m in margins
    ]
    tmp = GAINS_FILE.with_suffix(".tmp")
    save_gains(
        gains,
        tmp,
        extra={"design_margins": record, "kinematic_twin": dict(sorted(twin.items()))},
    )
    text = tmp.read_text(encoding="utf-8")
    tmp.unlink()
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    args = parser.parse_args()
    text = design_text()
    if args.check:
        same = GAINS_FILE.exists() and GAINS_FILE.read_text(encoding="utf-8") == text
        print(f"{GAINS_FILE}: {'up to date' if same else 'DIFFERS from the design'}")
        return 0 if same else 1
    GAINS_FILE.write_text(text, encoding="utf-8")
    margins = json.loads(text)["design_margins"]
    for m in margins:
        print(
            f"{m['loop']:<11} {m['airspeed_mps']:5.1f} m/s  GM {m['gain_margin_db']} dB  "
            f"PM {m['phase_margin_deg']} deg  wc {m['crossover_radps']} rad/s"
        )
    print("kinematic twin:", json.loads(text)["kinematic_twin"])
    print(f"wrote {GAINS_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
