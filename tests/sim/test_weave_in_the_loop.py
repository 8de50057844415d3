"""The scan weave flies its command (issue 14, item 4), measured from run logs of run_scenario.

The realized heading amplitude is the weave component of the logged heading: over one weave
period, ``2 hypot(mean(d sin wt), mean(d cos wt))`` with ``d`` the heading minus its mean (the
crab and the slow path-following terms drop out). It must be within 10 % of the commanded
amplitude once the weave's amplitude loop has settled (the last two periods of a 60 s flight),
on both backends, across amplitude, period, airspeed, crosswind and seed. Before this issue the
loop flew 37-45 % of the command (2.96 deg of 8 on the twin, 3.59 on JSBSim).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sna.scenario import LoadedScenario, parse_scenario
from sna.sim import run_scenario
from sna.telemetry.mcap_log import read_messages


def weave_text(
    *,
    amplitude_deg: float,
    period_s: float,
    airspeed_mps: float = 20.0,
    wind_mps: float = 0.0,
    bank_limit_deg: float = 35.0,
    seed: int = 1,
) -> str:
    return f"""schema_version = 1
name = "weave"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = 60.0
fdm_rate_hz = 120.0
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = [[0.0, 0.0], [3000.0, 0.0]]
alt_msl_m = 100.0
airspeed_mps = {airspeed_mps}
[environment]
wind_speed_mps = {wind_mps}
wind_from_deg = 0.0
turbulence = "none"
[autopilot]
bank_limit_deg = {bank_limit_deg}
[scan]
enabled = true
amplitude_deg = {amplitude_deg}
period_s = {period_s}
"""


def realized_amplitudes_deg(log: Path, period_s: float) -> list[float]:
    """The heading's weave amplitude (deg) in each full period of the logged flight."""
    rows = [(m.decoded.t_s, m.decoded.heading_rad) for m in read_messages(log, ["/aircraft/state"])]
    t, heading = np.array(rows).T
    heading = np.unwrap(heading)
    out = []
    for k in range(1, int(t[-1] // period_s)):
        s = (t >= k * period_s) & (t < (k + 1) * period_s)
        d = heading[s] - heading[s].mean()
        phase = 2.0 * math.pi * t[s] / period_s
        out.append(
            math.degrees(2.0 * math.hypot(np.mean(d * np.sin(phase)), np.mean(d * np.cos(phase))))
        )
    return out


@pytest.mark.parametrize(
    ("dynamics", "amplitude_deg", "period_s", "airspeed_mps", "wind_mps", "seed"),
    [
        ("jsbsim", 8.0, 7.5, 20.0, 0.0, 1),  # the default weave
        ("jsbsim", 22.0, 7.5, 20.0, 5.0, 2),  # widened for a 5 m/s crosswind
        ("jsbsim", 12.0, 10.0, 24.0, 0.0, 3),
        ("jsbsim", 6.0, 5.0, 17.0, 3.0, 4),
        ("kinematic", 8.0, 7.5, 20.0, 0.0, 5),
        ("kinematic", 22.0, 7.5, 20.0, 5.0, 6),
        ("kinematic", 15.0, 14.0, 16.0, 2.0, 7),
        ("kinematic", 5.0, 5.0, 25.0, 0.0, 8),
    ],
)
def test_the_realized_heading_amplitude_is_within_10_percent_of_the_command(
    tmp_path: Path,
    dynamics: str,
    amplitude_deg: float,
    period_s: float,
    airspeed_mps: float,
    wind_mps: float,
    seed: int,
) -> None:
    text = weave_text(
        amplitude_deg=amplitude_deg,
        period_s=period_s,
        airspeed_mps=airspeed_mps,
        wind_mps=wind_mps,
        seed=seed,
    )
    loaded = LoadedScenario(parse_scenario(text, source="w.toml"), Path("w.toml"), text)
    log = tmp_path / "run.mcap"
    result = run_scenario(loaded, dynamics=dynamics, log_path=log)
    assert result.outcome.value in ("timeout", "reached_goal")
    amplitudes = realized_amplitudes_deg(log, period_s)
    assert len(amplitudes) >= 3
    for realized in amplitudes[-2:]:
        assert realized == pytest.approx(amplitude_deg, rel=0.10), amplitudes


@pytest.mark.parametrize(
    ("amplitude_deg", "period_s", "airspeed_mps", "bank_limit_deg"),
    [(22.0, 7.5, 20.0, 25.0), (15.0, 4.0, 24.0, 35.0), (30.0, 10.0, 18.0, 30.0)],
)
def test_sna_validate_refuses_a_weave_the_bank_limit_cannot_fly(
    tmp_path: Path,
    amplitude_deg: float,
    period_s: float,
    airspeed_mps: float,
    bank_limit_deg: float,
) -> None:
    path = tmp_path / "weave.toml"
    path.write_text(
        weave_text(
            amplitude_deg=amplitude_deg,
            period_s=period_s,
            airspeed_mps=airspeed_mps,
            bank_limit_deg=bank_limit_deg,
        )
    )
    done = subprocess.run(
        [sys.executable, "-m", "sna", "validate", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2, done
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1
    assert f"{path}: scan.amplitude_deg:" in message
    assert "needs" in message and "lower amplitude_deg to <=" in message
    assert "lengthen period_s to >=" in message
    # what it says it would need is flyable: the suggested amplitude passes validation
    suggested = float(message.split("lower amplitude_deg to <= ")[1].split(" ")[0])
    path.write_text(
        weave_text(
            amplitude_deg=suggested,
            period_s=period_s,
            airspeed_mps=airspeed_mps,
            bank_limit_deg=bank_limit_deg,
        )
    )
    again = subprocess.run(
        [sys.executable, "-m", "sna", "validate", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert again.returncode == 0, again
