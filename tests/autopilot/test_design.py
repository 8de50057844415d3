"""The stored autopilot gains against the live linearized P 200: margins, stability, rerun."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from sna.autopilot.design import LOOPS, is_stable, loop_margins, plant
from sna.autopilot.gains import default_gains_path, load_gains, load_kinematic_twin
from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM
from sna.errors import AircraftFileError

REPO = Path(__file__).resolve().parents[2]
SPEEDS_MPS = (15.3, 20.0)


@pytest.fixture(scope="module")
def plants() -> dict[float, object]:
    gains = load_gains()
    out = {}
    for airspeed in SPEEDS_MPS:
        with JSBSimFDM(FdmConfig(payload_kg=1.0, origin_alt_msl_m=0.0)) as fdm:
            fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=airspeed)
            out[airspeed] = plant(fdm.linearize(), 1.0 / gains.control_rate_hz)
    return out


@pytest.mark.parametrize("airspeed_mps", SPEEDS_MPS)
@pytest.mark.parametrize("loop", LOOPS)
def test_every_loop_has_45_deg_and_6_db_at_both_trim_speeds(
    plants: dict[float, object], loop: str, airspeed_mps: float
) -> None:
    margins = loop_margins(plants[airspeed_mps], load_gains(), loop, airspeed_mps)
    assert margins.stable
    assert margins.phase_margin_deg >= 45.0
    assert margins.gain_margin_db >= 6.0


@pytest.mark.parametrize("airspeed_mps", SPEEDS_MPS)
def test_the_complete_autopilot_is_stable(plants: dict[float, object], airspeed_mps: float) -> None:
    assert is_stable(plants[airspeed_mps], load_gains())


def test_attitude_loops_are_faster_than_the_guidance_loops(plants: dict[float, object]) -> None:
    gains = load_gains()
    for airspeed, p200 in plants.items():
        wc = {loop: loop_margins(p200, gains, loop, airspeed).crossover_radps for loop in LOOPS}
        assert wc["roll"] > 5.0 * wc["course"] > 0.0
        assert wc["pitch"] > 5.0 * wc["altitude"] > 0.0


def test_the_kinematic_twin_parameters_are_recorded() -> None:
    twin = load_kinematic_twin()
    assert 0.05 < twin["bank_tau_s"] < 1.0  # roll time constant <= 1 s
    assert 100.0 < twin["power_w"] < 250.0  # cruise at 20 m/s: 120-200 W
    assert 1.0 < twin["climb_max_mps"] < 8.0


def test_a_broken_gains_file_is_a_one_line_aircraft_file_error(tmp_path: Path) -> None:
    bad = tmp_path / "gains.json"
    bad.write_text("{not json")
    with pytest.raises(AircraftFileError, match=r"gains\.json: not a valid gains file"):
        load_gains(bad)
    data = json.loads(default_gains_path().read_text())
    data["roll"]["kp"] = math.inf
    bad.write_text(json.dumps(data))
    with pytest.raises(AircraftFileError):
        load_gains(bad)
    with pytest.raises(AircraftFileError, match="no such file"):
        load_gains(tmp_path / "missing.json")


@pytest.mark.slow
def test_rerunning_the_design_reproduces_the_gains_file() -> None:
    done = subprocess.run(
        [sys.executable, str(REPO / "aircraft" / "p200" / "design_autopilot.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "up to date" in done.stdout
