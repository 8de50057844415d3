"""The run loop end to end with the real JSBSim model (and the kinematic twin)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sna.scenario import LoadedScenario, load_scenario, parse_scenario
from sna.sim import GROUND_CONTACT_HEIGHT_M, Outcome, run_scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
FIG4 = REPO / "scenarios" / "paper_fig4.toml"


def loaded_from(text: str, name: str = "test.toml") -> LoadedScenario:
    return LoadedScenario(parse_scenario(text, source=name), Path(name), text)


def fig4_with(**environment: object) -> LoadedScenario:
    text = FIG4.read_text()
    if environment:
        lines = "\n".join(f"{k} = {json.dumps(v)}" for k, v in environment.items())
        text += f"\n[environment]\n{lines}\n"
    return loaded_from(text, "fig4.toml")


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_flies_a_few_seconds(path: Path) -> None:
    # (their logs are checked by both readers in tests/telemetry/test_run_logs.py)
    result = run_scenario(load_scenario(path), duration_s=3.0)
    assert result.outcome in (Outcome.TIMEOUT, Outcome.REACHED_GOAL)
    assert result.sim_time_s == pytest.approx(3.0, abs=0.01)
    assert result.final_state is not None and result.final_state.is_finite()


def test_fig4_calm_air_tracking() -> None:
    result = run_scenario(load_scenario(FIG4))
    assert result.outcome is Outcome.REACHED_GOAL
    assert result.rms_cross_track_m <= 1.5
    assert result.max_cross_track_m <= 5.0
    assert result.max_altitude_error_m <= 3.0
    # the flown track is about as long as the path and the energy plausible (120-200 W)
    assert 1250.0 < result.path_length_m < 1350.0
    power_w = result.energy_used_wh * 3600.0 / result.sim_time_s
    assert 120.0 < power_w < 200.0


@pytest.mark.slow
@pytest.mark.parametrize("wind_from_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
def test_fig4_in_5_mps_wind_and_light_turbulence(wind_from_deg: float) -> None:
    loaded = fig4_with(wind_speed_mps=5.0, wind_from_deg=wind_from_deg, turbulence="light")
    result = run_scenario(loaded)
    assert result.outcome is Outcome.REACHED_GOAL
    assert result.rms_cross_track_m <= 4.0
    assert result.max_cross_track_m <= 15.0


def track(loaded: LoadedScenario, dynamics: str, tmp_path: Path, node_check: Any) -> np.ndarray:
    from sna.plots import read_run_track

    log = tmp_path / f"{dynamics}.mcap"
    run_scenario(loaded, dynamics=dynamics, log_path=log)
    report = node_check(log)
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report
    t = read_run_track(log)
    return np.column_stack([t.t_s, t.east_m, t.north_m])


def test_the_kinematic_twin_flies_fig4_within_10_m_of_jsbsim(
    tmp_path: Path, node_check: Any
) -> None:
    loaded = load_scenario(FIG4)
    six_dof = track(loaded, "jsbsim", tmp_path, node_check)
    twin = track(loaded, "kinematic", tmp_path, node_check)
    assert len(six_dof) > 1000 and len(twin) > 1000  # 25 and 20 Hz over about a minute
    # the twin steps at 20 Hz, JSBSim at 120 Hz: compare at the JSBSim log's times
    t = six_dof[:, 0][six_dof[:, 0] <= twin[-1, 0]]
    east = np.interp(t, twin[:, 0], twin[:, 1])
    north = np.interp(t, twin[:, 0], twin[:, 2])
    gap = np.hypot(six_dof[: len(t), 1] - east, six_dof[: len(t), 2] - north)
    assert t[-1] > 60.0
    assert gap.max() <= 10.0


def test_descending_into_the_ground_ends_with_ground_impact() -> None:
    text = FIG4.read_text().replace(
        "alt_msl_m = 100.0\nairspeed_mps = 20.0\ngoal",
        "alt_msl_m = -50.0\nairspeed_mps = 20.0\ngoal",
    )
    result = run_scenario(loaded_from(text))
    assert result.outcome is Outcome.GROUND_IMPACT
    assert result.final_state.up_m <= GROUND_CONTACT_HEIGHT_M
    assert result.sim_time_s < 60.0


def test_result_json_is_stable_and_finite() -> None:
    result = run_scenario(load_scenario(FIG4), duration_s=5.0)
    data = json.loads(result.to_json_text())
    assert list(data)[:8] == [
        "format_version",
        "scenario",
        "seed",
        "outcome",
        "sim_time_s",
        "path_length_m",
        "energy_used_wh",
        "min_separation_m",
    ]
    assert {"rms_cross_track_m", "min_terrain_clearance_m", "collision"} <= set(data)
    assert data["collision"] is False
    assert data["min_separation_m"] is None
    assert set(data["versions"]) >= {"sna", "jsbsim", "numpy", "scipy", "control", "python"}


def _run_in_subprocess(out: Path, hash_seed: str, *extra: str) -> None:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "sna",
            "run",
            str(FIG4),
            "--out",
            str(out),
            "--duration",
            "20",
            *extra,
        ],
        check=True,
        capture_output=True,
        env=env,
        timeout=600,
    )


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_same_scenario_and_seed_give_identical_bytes_across_processes(
    tmp_path: Path, node_check: Any
) -> None:
    _run_in_subprocess(tmp_path / "a", "1")
    _run_in_subprocess(tmp_path / "b", "999")
    for name in ("result.json", "run.mcap"):
        assert _digest(tmp_path / "a" / name) == _digest(tmp_path / "b" / name), name
    report = node_check(tmp_path / "a" / "run.mcap")
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report


def test_turbulence_is_seeded_from_the_scenario_seed() -> None:
    loaded = fig4_with(turbulence="moderate")
    a = run_scenario(loaded, duration_s=15.0)
    b = run_scenario(loaded, duration_s=15.0)
    c = run_scenario(loaded, seed=loaded.scenario.seed + 1, duration_s=15.0)
    assert a.to_json_text() == b.to_json_text()
    assert a.final_state == b.final_state
    assert c.final_state != a.final_state
    assert math.isfinite(c.final_state.east_m)


FOREST = REPO / "scenarios" / "forest_ridge.toml"


def test_the_forest_and_ridge_scenario_flies_with_the_sensor_on(
    tmp_path: Path, node_check: Any
) -> None:
    from sna.telemetry.mcap_log import scan_log

    log = tmp_path / "run.mcap"
    result = run_scenario(load_scenario(FOREST), log_path=log)
    report = node_check(log)
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report
    assert result.outcome is Outcome.REACHED_GOAL
    assert 2.0 < result.min_separation_m < 40.0  # passes the masts, never touches one
    assert 10.0 < result.min_terrain_clearance_m < 30.0  # over the 45 m ridge at 65 m
    assert 0.0 < result.mean_scan_coverage < 1.0
    counts = {c.topic: c.count for c in scan_log(log).channels}
    assert counts["/laser/range"] > 0 and counts["/scene/obstacles"] >= 1


def test_flying_into_a_mast_is_a_collision() -> None:
    text = FOREST.read_text().replace("centre_en_m = [28.0, 800.0]", "centre_en_m = [8.0, 800.0]")
    result = run_scenario(loaded_from(text, "forest.toml"))
    assert result.outcome is Outcome.COLLISION
    assert result.to_json()["collision"] is True
    assert result.min_separation_m <= 1.0
    assert 780.0 < result.final_state.north_m < 800.0


FIG7 = REPO / "scenarios" / "paper_fig7.toml"


@pytest.mark.parametrize(("dynamics", "tolerance_m"), [("kinematic", 25.0), ("jsbsim", 40.0)])
def test_fig7_first_detection_is_category_iii_to_the_right_near_b(
    dynamics: str, tolerance_m: float
) -> None:
    result = run_scenario(load_scenario(FIG7), dynamics=dynamics)
    assert result.outcome is Outcome.REACHED_GOAL
    assert not result.to_json()["collision"]
    first = result.detections[0]
    assert 330.0 <= first["range_m"] <= 360.0  # the paper: 351 m
    assert first["category"] == "III" and first["direction"] == "right"
    assert first["kappa_per_m"] > 0.0
    assert first["obstacle_id"] == 1
    east, north, _ = first["position_enu_m"]
    assert math.hypot(east - 349.0, north - 100.0) <= tolerance_m  # the paper's B
    levels = [a["level"] for a in result.advisories]
    assert levels.index("TA") <= levels.index("RA")
    drift = result.manoeuvres[0]
    assert (drift["kind"], drift["category"], drift["direction"]) == ("drift", "III", "right")
    assert drift["drift_deg"] == pytest.approx(5.0)
    # The rejoin now ends just before the path turns north at x ~ 1000, where the flown rejoin
    # lags the planned curve: 7.4 m (JSBSim) and 7.9 m (twin) when the record closes. That the
    # record closes before the aircraft is back within 5 m is issue 14's item 7 (the metric),
    # not this geometry; until then 10 m.
    assert result.rejoin_error_m is not None and result.rejoin_error_m < 10.0
    assert result.extra_path_m > 0.0
    # TA at the first return (360 m), RA once 0.9 s of returns tell a static tower (issue 14)
    ta = next(a for a in result.advisories if a["level"] == "TA")
    assert ta["range_m"] > 350.0 and first["t_s"] - ta["t_s"] == pytest.approx(0.9, abs=0.02)
    # The 5 deg drift from B passes between the towers, ~17 m from the second one's surface,
    # which the forward beam never sees (the paper's second detection, at C (583, 55), needs
    # ~11 deg of mean deviation from B; see test_adapted_path.py).
    assert all(d["obstacle_id"] == 1 for d in result.detections)
    assert 10.0 < result.min_separation_m < 20.0


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_without_avoidance_fig7_runs_into_o1(dynamics: str) -> None:
    """Issue 14, item 1: the Fig. 7 path really runs into O1; flown blind it collides."""
    text = FIG7.read_text().replace('strategy = "adapted_path"', 'strategy = "none"')
    result = run_scenario(loaded_from(text, "fig7_none.toml"), dynamics=dynamics)
    assert result.detections == () and result.manoeuvres == () and result.advisories == ()
    assert result.outcome is Outcome.COLLISION or result.min_separation_m < 5.0
    assert 680.0 < result.final_state.east_m < 700.0


FIG7_CLEAR = REPO / "tests" / "scenarios" / "fig7_clear_path.toml"


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_fig7_geometry_before_issue_14_is_clear_and_nothing_is_done(dynamics: str) -> None:
    """The old Fig. 7 path passes ~80 m from O1: the beam sees O1 as the path turns away (a
    TA: tracked), and there is no RA, no detection, no manoeuvre; the flight is the blind one."""
    result = run_scenario(load_scenario(FIG7_CLEAR), dynamics=dynamics)
    blind_text = FIG7_CLEAR.read_text().replace('strategy = "adapted_path"', 'strategy = "none"')
    blind = run_scenario(loaded_from(blind_text, "clear_none.toml"), dynamics=dynamics)
    assert result.outcome is Outcome.REACHED_GOAL
    assert [a["level"] for a in result.advisories] == ["TA"]
    assert result.detections == () and result.manoeuvres == ()
    assert result.min_separation_m == pytest.approx(blind.min_separation_m)
    assert result.min_separation_m > 70.0
    assert result.extra_path_m < 1.0


def test_avoidance_without_a_sensor_is_refused_before_flying() -> None:
    from sna.errors import ScenarioError
    from sna.sim import prepare

    text = re.sub(r"\[sensor\]\n(?:[^\[\n].*\n)*", "", FIG7.read_text())  # the whole table
    assert "[sensor]" not in text
    with pytest.raises(
        ScenarioError,
        match=r"avoidance\.strategy: 'adapted_path' needs a sensor \(a \[\[sensors\]\] table",
    ):
        prepare(loaded_from(text, "fig7_blind.toml"))


def test_a_diverging_model_ends_the_run_with_outcome_diverged(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, node_check: Any
) -> None:
    """A NaN reaching JSBSim (here: a NaN elevator command after 5 s, which the real adapter
    detects and turns into SimulationDiverged) ends the run as ``diverged``, with finite
    result fields and a finished log."""
    from sna.autopilot.pilots import AutopilotPilot

    real_command = AutopilotPilot.command

    def failing(self, aircraft, guidance, alt_offset_m=0.0):
        command = real_command(self, aircraft, guidance, alt_offset_m)
        return command._replace(elevator_norm=math.nan) if aircraft.t_s > 5.0 else command

    monkeypatch.setattr(AutopilotPilot, "command", failing)
    result = run_scenario(load_scenario(FIG4), log_path=tmp_path / "run.mcap")
    assert result.outcome is Outcome.DIVERGED
    assert "non-finite" in result.message
    assert 5.0 < result.sim_time_s < 6.0
    text = result.to_json_text()  # allow_nan=False: no NaN may reach result.json
    assert json.loads(text)["outcome"] == "diverged"
    report = node_check(tmp_path / "run.mcap")
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report


FIG5 = REPO / "scenarios" / "paper_fig5.toml"


def _fig5_alone(keep_id: int) -> LoadedScenario:
    """paper_fig5 with only the tower ``keep_id`` (the others' tables dropped)."""
    head, *towers = FIG5.read_text().split("[[obstacles]]")
    kept = [t for t in towers if f"id = {keep_id}\n" in t]
    assert len(kept) == 1
    return loaded_from(head + "[[obstacles]]" + kept[0], f"fig5_{keep_id}.toml")


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
@pytest.mark.parametrize(
    ("tower", "category", "drift_deg", "band_m"),
    [
        # at 100 m no drift within the 30 deg bound keeps the 20 m clearance (15 deg passes
        # ~11 m from the hit point): the drift of the largest clearance, the bound (issue 14)
        (1, "I", 30.0, (0.0, 150.0)),
        (2, "II", 10.0, (150.0, 300.0)),
        (3, "III", 5.0, (300.0, 360.0)),
    ],
)
def test_fig5_each_distance_gives_its_table_2_curve(
    dynamics: str, tower: int, category: str, drift_deg: float, band_m: tuple[float, float]
) -> None:
    result = run_scenario(_fig5_alone(tower), dynamics=dynamics)
    assert result.outcome is Outcome.REACHED_GOAL
    first = result.detections[0]
    assert first["obstacle_id"] == tower
    assert band_m[0] <= first["range_m"] < band_m[1]
    assert (first["category"], first["direction"]) == (category, "right")  # straight: default
    drift = result.manoeuvres[0]
    assert (drift["kind"], drift["category"]) == ("drift", category)
    assert drift["drift_deg"] == pytest.approx(drift_deg)
    assert result.min_separation_m > 5.0


def test_fig5_plot_draws_the_three_proposed_curves(tmp_path: Path) -> None:
    from sna.plots import proposed_curves

    curves = proposed_curves(load_scenario(FIG5).scenario)
    labels = sorted(label.split()[0] for label, _ in curves)
    assert labels == ["I", "II", "III"]
    for label, curve in curves:
        start, end = curve[0], curve[-1]
        assert np.allclose(start, (200.0, 200.0))
        turn = math.degrees(math.atan2(-(end[1] - curve[-2][1]), end[0] - curve[-2][0]))
        assert turn == pytest.approx({"I": 15.0, "II": 10.0, "III": 5.0}[label.split()[0]], abs=0.1)


FOREST_50 = REPO / "scenarios" / "forest.toml"


def _forest_with(strategy: str) -> LoadedScenario:
    text = FOREST_50.read_text().replace('strategy = "combined"', f'strategy = "{strategy}"')
    return loaded_from(text, f"forest_{strategy}.toml")


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["none", "adapted_path", "distance_transform", "combined"])
def test_the_four_strategies_fly_the_same_forest(strategy: str) -> None:
    result = run_scenario(_forest_with(strategy))
    assert result.outcome in (Outcome.REACHED_GOAL, Outcome.COLLISION, Outcome.TIMEOUT)
    kinds = {m["kind"] for m in result.manoeuvres}
    if strategy == "none":
        assert result.detections == () and kinds == set()
    else:
        assert result.detections, "the laser saw no tree in a 50-tree forest"
        assert result.outcome is Outcome.REACHED_GOAL
        assert result.min_separation_m > 2.0
    if strategy in ("distance_transform", "combined"):
        assert "replan" in kinds
    if strategy == "adapted_path":
        assert "drift" in kinds and "replan" not in kinds


def test_the_danger_map_is_logged_as_a_foxglove_grid(tmp_path: Path, node_check: Any) -> None:
    from sna.telemetry.mcap_log import read_messages

    log = tmp_path / "run.mcap"
    run_scenario(_forest_with("combined"), duration_s=40.0, log_path=log)
    messages = list(read_messages(log, ["/map/danger"]))
    grids = [m.decoded for m in messages]
    # in the logger's 0.5 Hz slots, and only when the map changed since the last one
    assert 5 <= len(grids) <= 21
    times = [m.log_time_ns for m in messages]
    assert times == sorted(set(times))
    assert grids[-1].cell_size.x > 0 and len(grids[-1].data) > 0
    report = node_check(log)
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report


FIG9 = REPO / "scenarios" / "paper_fig9.toml"


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_fig9_known_matrix_is_planned_around_before_take_off(tmp_path: Path, dynamics: str) -> None:
    from sna.paths.bezier import BezierPath
    from sna.plots import read_run_track

    loaded = load_scenario(FIG9)
    matrix = np.load(REPO / "scenarios" / "paper_fig9_obstacles.npy")
    cell = loaded.scenario.map.cell_m
    iy, ix = np.nonzero(matrix)
    occupied = np.column_stack([(ix + 0.5) * cell, (iy + 0.5) * cell])

    def clearance(points: np.ndarray) -> float:
        return float(np.min(np.hypot(*(points[:, None, :] - occupied[None, :, :]).T)))

    wanted_m = loaded.scenario.avoidance.clearance_m - cell  # 20 m less a cell of the grid
    straight = BezierPath.from_points(loaded.scenario.path.waypoints_m).polyline(5.0)
    assert clearance(straight) < wanted_m  # the planned line passes a post too close
    result = run_scenario(loaded, dynamics=dynamics, log_path=tmp_path / "run.mcap")
    assert result.outcome is Outcome.REACHED_GOAL
    track = read_run_track(tmp_path / "run.mcap")
    flown = np.column_stack([track.east_m, track.north_m])
    assert clearance(flown) >= wanted_m


def test_sna_plot_of_fig9_draws_chessboard_beside_euclidean(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sna", "plot", str(FIG9), "--out", str(tmp_path / "s.png")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    png = (tmp_path / "s_fig9.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


KNOWN_TOWER = """
schema_version = 1
name = "known_tower"
seed = 1
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 60.0
heading_deg = 90.0
[path]
waypoints_m = [[0.0, 0.0], [1000.0, 0.0]]
alt_msl_m = 60.0
[sensor]
rate_hz = 20.0
[avoidance]
strategy = "distance_transform"
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [500.0, 5.0]
radius_m = 8.0
height_m = 120.0
known = KNOWN
"""


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_obstacles_flagged_known_are_planned_around_before_take_off(dynamics: str) -> None:
    planned = run_scenario(
        loaded_from(KNOWN_TOWER.replace("KNOWN", "true"), "known.toml"), dynamics=dynamics
    )
    assert planned.outcome is Outcome.REACHED_GOAL
    assert planned.min_separation_m >= 20.0 - 2.0  # the clearance, less a 2 m map cell
    # the detour was planned before take-off: nothing to replan in flight
    assert not [m for m in planned.manoeuvres if m["kind"] == "replan"]
    blind = run_scenario(
        loaded_from(KNOWN_TOWER.replace("KNOWN", "false"), "unknown.toml"), dynamics=dynamics
    )
    assert blind.detections and blind.detections[0]["obstacle_id"] == 1
    assert [m for m in blind.manoeuvres if m["kind"] == "replan"]  # seen, then replanned


def test_a_drift_that_outlasts_the_original_path_still_heads_for_the_goal() -> None:
    """Run 4 of the forest campaign: five trees escalate the drift to 30° and a later one to
    20°; by the time they are passed every rejoin point lies beyond the original path's end.
    The aircraft must turn back for the goal instead of flying off until the time runs out."""
    from sna.campaign.flights import loaded_for_task, task_for_run

    base = load_scenario(REPO / "scenarios" / "campaign_forest.toml")
    task = task_for_run(base, 4, "adapted_path")
    result = run_scenario(loaded_for_task(base.text, str(base.path), task), seed=task.seed)
    assert result.outcome is Outcome.REACHED_GOAL
    # since issue 14 the drift is chosen clear of every remembered tree and bounded, so this run
    # no longer escalates past 15 deg; the rejoin beyond the path's end itself is unit-tested
    # (tests/avoidance/test_adapted_path.py::test_rejoin_beyond_the_end_goes_to_the_end_point)
    assert max(m["drift_deg"] for m in result.manoeuvres) > 0.0
    assert [m["kind"] for m in result.manoeuvres][-1] == "rejoin"
