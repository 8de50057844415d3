"""A synthetic but physically consistent flight logged through every ``RunLogger`` method.

The aircraft flies a steady coordinated turn (bank φ, turn rate ω = g tan φ / V, body rates
q = ω sin φ, r = ω cos φ) at constant altitude; the laser looks along the nose and hits
vertical cylinders where the ray meets them (range noise from a named seeded stream); the
danger map is a distance transform of the cells hit so far. Used by the tests (also as a
script in a subprocess, for the byte-identity and kill tests) and by the logging benchmark.

    python tests/telemetry/flight_log.py OUT.mcap [--duration S] [--seed N] [--kill-at S]
"""

from __future__ import annotations

import argparse
import math
import os
import signal
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy import ndimage

from sna.dynamics.interface import AircraftState
from sna.randomness import stream
from sna.telemetry import (
    EventLevel,
    GeoOrigin,
    ObstacleKind,
    PathKind,
    RunLogger,
    SceneObstacle,
)

G_MPS2 = 9.80665
AIRSPEED_MPS = 15.3
BANK_RAD = math.radians(25.0)
UP_M = 120.0
ORIGIN = GeoOrigin(lat_deg=52.3, lon_deg=10.5, alt_m=80.0)
TOWERS = (  # (id, east, north, radius, height)
    ("tower_a", 140.0, 30.0, 8.0, 160.0),
    ("tower_b", -60.0, 150.0, 12.0, 140.0),
    ("mast_c", 40.0, -120.0, 4.0, 200.0),
)
SCENARIO_TEXT = 'schema_version = 1\nname = "synthetic turn"\n'
GRID_CELL_M = 5.0
GRID_CELLS = 200
GRID_ORIGIN = (-500.0, -500.0)
LASER_MAX_M = 360.0


def turn_rate_radps(airspeed_mps: float = AIRSPEED_MPS, bank_rad: float = BANK_RAD) -> float:
    return G_MPS2 * math.tan(bank_rad) / airspeed_mps


def steady_turn(t_s: float) -> AircraftState:
    """The state at ``t_s`` of a right turn started at the origin heading north."""
    w = turn_rate_radps()
    radius_m = AIRSPEED_MPS / w
    psi = w * t_s
    alpha = 0.06
    return AircraftState(
        t_s=t_s,
        east_m=radius_m * (1.0 - math.cos(psi)),
        north_m=radius_m * math.sin(psi),
        up_m=UP_M,
        v_east_mps=AIRSPEED_MPS * math.sin(psi),
        v_north_mps=AIRSPEED_MPS * math.cos(psi),
        v_up_mps=0.0,
        roll_rad=BANK_RAD,
        pitch_rad=alpha,
        heading_rad=math.atan2(math.sin(psi), math.cos(psi)),
        p_radps=-w * math.sin(alpha),
        q_radps=w * math.sin(BANK_RAD) * math.cos(alpha),
        r_radps=w * math.cos(BANK_RAD) * math.cos(alpha),
        airspeed_mps=AIRSPEED_MPS,
        alpha_rad=alpha,
        beta_rad=0.0,
        alt_msl_m=ORIGIN.alt_m + UP_M,
        aileron_norm=0.02,
        elevator_norm=-0.08,
        rudder_norm=0.01,
        throttle_norm=0.55,
        battery_soc=1.0 - t_s / 3600.0,
        battery_power_w=240.0,
        energy_used_wh=240.0 * t_s / 3600.0,
    )


def laser_hit(state: AircraftState) -> tuple[float, str] | None:
    """Range (m) and id of the first tower the nose ray meets within the laser's range."""
    nose = np.array(
        (
            math.cos(state.pitch_rad) * math.sin(state.heading_rad),
            math.cos(state.pitch_rad) * math.cos(state.heading_rad),
            math.sin(state.pitch_rad),
        )
    )
    best: tuple[float, str] | None = None
    horizontal = math.hypot(nose[0], nose[1])
    for tower_id, e, n, radius, height in TOWERS:
        d = np.array((state.east_m - e, state.north_m - n))
        u = nose[:2] / horizontal
        b = float(d @ u)
        c = float(d @ d) - radius * radius
        disc = b * b - c
        if disc < 0.0:
            continue
        s = (-b - math.sqrt(disc)) / horizontal  # along the 3D ray
        z = state.up_m + s * nose[2]
        if 0.0 < s <= LASER_MAX_M and 0.0 <= z <= height and (best is None or s < best[0]):
            best = (s, tower_id)
    return best


def obstacles_at(t_s: float) -> list[SceneObstacle]:
    towers = [
        SceneObstacle(tid, ObstacleKind.CYLINDER, (e, n, h / 2), (2 * r, 2 * r, h))
        for tid, e, n, r, h in TOWERS
    ]
    towers.append(
        SceneObstacle("hangar", ObstacleKind.BOX, (-150.0, -80.0, 10.0), (40.0, 25.0, 20.0), 0.4)
    )
    balloon = SceneObstacle(
        "balloon",
        ObstacleKind.SPHERE,
        (-200.0 + 2.0 * t_s, 50.0, 150.0),
        (6.0, 6.0, 6.0),
        0.0,
        True,
    )
    return [*towers, balloon]


def circle_points(radius_m: float, center: tuple[float, float], n: int = 181) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n)
    return np.column_stack(
        (center[0] - radius_m * np.cos(a), center[1] + radius_m * np.sin(a), np.full(n, UP_M))
    )


def write_flight(
    path: str | os.PathLike[str],
    duration_s: float,
    *,
    seed: int = 7,
    dt_s: float = 1.0 / 120.0,
    laser_rate_hz: float = 100.0,
    control_rate_hz: float = 40.0,
    rates: Mapping[str, float] | None = None,
    kill_at_s: float | None = None,
    noise_map: bool = False,
) -> RunLogger:
    """Fly ``duration_s`` of the turn and log it all to ``path``; returns the closed logger.
    With ``kill_at_s`` the process SIGKILLs itself at that simulated time (crash test); with
    ``noise_map`` the danger map is uniform noise (incompressible: the worst case for size)."""
    rng = stream(seed, "laser_noise")
    map_rng = stream(seed, "test.map_noise")
    radius_m = AIRSPEED_MPS / turn_rate_radps()
    log = RunLogger(path, origin=ORIGIN, rates=rates, laser_max_range_m=LASER_MAX_M)
    log.open(seed=seed, scenario_name="synthetic turn", scenario_text=SCENARIO_TEXT)
    log.log_path(0.0, "planned", PathKind.PLANNED, circle_points(radius_m, (radius_m, 0.0)))
    occupied = np.zeros((GRID_CELLS, GRID_CELLS), dtype=bool)
    detected: set[str] = set()
    laser_every = round(1.0 / (laser_rate_hz * dt_s))
    control_every = round(1.0 / (control_rate_hz * dt_s))
    n_steps = round(duration_s / dt_s)
    for i in range(n_steps + 1):
        t_s = i * dt_s
        if kill_at_s is not None and t_s >= kill_at_s:
            os.kill(os.getpid(), signal.SIGKILL)
        state = steady_turn(t_s)
        if i % control_every == 0:
            log.log_state(
                state,
                cmd_roll_rad=BANK_RAD,
                cmd_alt_msl_m=ORIGIN.alt_m + UP_M,
                cmd_airspeed_mps=AIRSPEED_MPS,
                cross_track_m=0.5 * math.sin(0.3 * t_s),
                alt_error_m=0.2 * math.cos(0.2 * t_s),
                airspeed_error_mps=0.0,
            )
        if log.due("moving", t_s):
            log.log_obstacles(t_s, obstacles_at(t_s))
        if i % laser_every == 0:
            hit = laser_hit(state)
            if hit is None:
                log.log_laser(t_s, math.nan, False)
            else:
                range_m = hit[0] + float(rng.normal(0.0, 0.5))
                nose = (
                    math.cos(state.pitch_rad) * math.sin(state.heading_rad),
                    math.cos(state.pitch_rad) * math.cos(state.heading_rad),
                    math.sin(state.pitch_rad),
                )
                point = tuple(p + range_m * u for p, u in zip(state.pos_enu_m, nose, strict=True))
                log.log_laser(t_s, range_m, True, point)
                col = int((point[0] - GRID_ORIGIN[0]) // GRID_CELL_M)
                row = int((point[1] - GRID_ORIGIN[1]) // GRID_CELL_M)
                if 0 <= row < GRID_CELLS and 0 <= col < GRID_CELLS:
                    occupied[row, col] = True
                if hit[1] not in detected:
                    detected.add(hit[1])
                    log.log_detection(
                        t_s,
                        "I" if range_m < 150.0 else "II" if range_m < 300.0 else "III",
                        range_m,
                        direction="right",
                        heading_change_rad=math.radians(10.0),
                        obstacle=hit[1],
                    )
        if occupied.any() and log.due("grid", t_s):
            distance_m = ndimage.distance_transform_edt(~occupied) * GRID_CELL_M
            danger = np.clip(1.0 - distance_m / 60.0, 0.0, 1.0)
            if noise_map:
                danger = map_rng.random(danger.shape)
            log.log_danger_map(t_s, danger, GRID_ORIGIN, GRID_CELL_M, UP_M)
        if i == round(5.0 / dt_s):
            log.log_manoeuvre(t_s, "start", "turn away from tower_a")
            log.log_path(
                t_s, "adapted-1", PathKind.ADAPTED, circle_points(radius_m * 1.3, (radius_m, 0.0))
            )
        if i == round(12.0 / dt_s):
            log.log_manoeuvre(t_s, "end")
            log.clear_path(t_s, "adapted-1")
            log.log_event(t_s, EventLevel.INFO, "rejoined the planned path", "manoeuvre")
    log.log_outcome(duration_s, "completed", {"detections": len(detected)})
    log.close()
    return log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--kill-at", type=float, default=None)
    args = parser.parse_args()
    write_flight(args.out, args.duration, seed=args.seed, kill_at_s=args.kill_at)


if __name__ == "__main__":
    main()
