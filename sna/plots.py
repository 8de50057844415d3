"""Pictures: a scenario drawn from above (the paper's Fig. 3 and Fig. 4 style) and a flown run
(Fig. 7 style top view and time histories, read back from its MCAP log).

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no global state). PNGs are
deterministic: fixed size and dpi, and no ``Software`` or time stamps in the metadata, so the
same inputs give the same bytes.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from sna.paths.bezier import BezierPath

__all__ = [
    "RunTrack",
    "mover_trajectories",
    "obstacle_outline",
    "plot_path",
    "plot_run",
    "read_run_track",
]

_PNG_METADATA: dict[str, Any] = {"Software": None}


def obstacle_outline(obstacle: Any) -> tuple[str, np.ndarray | tuple[float, float, float]]:
    """Top-view outline of an obstacle, duck-typed.

    Returns ``("circle", (east_m, north_m, radius_m))`` for a ``(east, north, radius)`` tuple
    or an object with ``radius_m`` and ``centre_en_m``/``centre_enu_m`` (cylinder, sphere), and
    ``("polygon", corners (4, 2))`` for an object with ``centre_enu_m``, ``size_m`` and
    ``yaw_rad`` (box, yaw counter-clockwise from east). Anything else with
    ``xy_bounds_m()`` becomes its bounding rectangle.
    """
    if isinstance(obstacle, Sequence) and len(obstacle) == 3:
        east, north, radius = (float(v) for v in obstacle)
        return "circle", (east, north, radius)
    centre = getattr(obstacle, "centre_en_m", None) or getattr(obstacle, "centre_enu_m", None)
    if centre is not None and hasattr(obstacle, "radius_m"):
        return "circle", (float(centre[0]), float(centre[1]), float(obstacle.radius_m))
    if centre is not None and hasattr(obstacle, "size_m"):
        half_x, half_y = 0.5 * float(obstacle.size_m[0]), 0.5 * float(obstacle.size_m[1])
        yaw = float(getattr(obstacle, "yaw_rad", 0.0))
        c, s = math.cos(yaw), math.sin(yaw)
        local = np.array(
            ((-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y))
        )
        rot = np.array(((c, -s), (s, c)))
        return "polygon", local @ rot.T + np.array((float(centre[0]), float(centre[1])))
    if hasattr(obstacle, "xy_bounds_m"):
        x0, y0, x1, y1 = (float(v) for v in obstacle.xy_bounds_m(0.0))
        return "polygon", np.array(((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
    raise TypeError(f"cannot draw obstacle {obstacle!r}")


def world_obstacles(loaded: Any, seed: int | None = None) -> tuple[Any, ...]:
    """The scenario's obstacles as the run saw them, generated ``[forest]`` trees included
    (the scenario's own ``[[obstacles]]`` when the world cannot be built, e.g. a terrain file
    that is not next to a run's log)."""
    from sna.errors import InputError
    from sna.world.build import build_world

    try:
        return build_world(loaded, seed).obstacles
    except InputError:
        return tuple(loaded.scenario.obstacles)


def _draw_obstacles(ax: Any, obstacles: Iterable[Any]) -> None:
    """Obstacles as grey shapes (their position at t = 0)."""
    for obstacle in obstacles:
        kind, shape = obstacle_outline(obstacle)
        if kind == "circle":
            east, north, radius = shape
            patch: Circle | Polygon = Circle(
                (east, north), radius, facecolor="0.6", edgecolor="0.3", zorder=1
            )
        else:
            patch = Polygon(np.asarray(shape), closed=True, facecolor="0.6", edgecolor="0.3")
            patch.set_zorder(1)
        ax.add_patch(patch)


def mover_trajectories(
    obstacles: Iterable[Any], times_s: np.ndarray
) -> list[tuple[int, np.ndarray]]:
    """(id, positions) of every moving obstacle: its reference point (ENU, m) at each of
    ``times_s``, shape (len(times_s), 3); static obstacles are left out."""
    from sna.world.shapes import Static

    movers = []
    for obstacle in obstacles:
        motion = getattr(obstacle, "motion", None)
        if motion is None or isinstance(motion, Static):
            continue
        base = np.asarray(obstacle.reference_enu_m, dtype=float)
        moved = [motion.displacement_enu_m(float(t)) for t in times_s]
        movers.append((obstacle.id, base + np.asarray(moved, dtype=float).reshape(-1, 3)))
    return movers


def _draw_movers(ax: Any, movers: list[tuple[int, np.ndarray]], track: RunTrack) -> None:
    """Each mover's trajectory over the run (thin red line, its start as an open circle, its
    end as a filled one) and the horizontal closest point of approach to the flown track: a
    dotted line between the two positions at that time, labelled with the distance and time."""
    for k, (oid, xyz) in enumerate(movers):
        label = "intruders" if k == 0 else None
        ax.plot(xyz[:, 0], xyz[:, 1], "-", color="tab:red", linewidth=1.0, label=label)
        ax.plot(xyz[0, 0], xyz[0, 1], "o", mfc="none", mec="tab:red", markersize=6)
        ax.plot(xyz[-1, 0], xyz[-1, 1], "o", color="tab:red", markersize=4)
        if not track.t_s.size:
            continue
        d = np.hypot(xyz[:, 0] - track.east_m, xyz[:, 1] - track.north_m)
        i = int(np.argmin(d))
        own = (track.east_m[i], track.north_m[i])
        ax.plot([own[0], xyz[i, 0]], [own[1], xyz[i, 1]], ":", color="tab:red", linewidth=0.9)
        ax.annotate(
            f"{oid}: CPA {d[i]:.0f} m at {track.t_s[i]:.0f} s",
            (xyz[i, 0], xyz[i, 1]),
            textcoords="offset points",
            xytext=(4, 4 + 10 * k),  # stacked: movers often meet the track near each other
            fontsize=7,
            color="tab:red",
        )


def plot_path(
    path: BezierPath,
    waypoints: Iterable[Sequence[float]],
    out_png: str | Path,
    *,
    obstacles: Iterable[Any] = (),
    title: str | None = None,
    flown_enu_m: np.ndarray | None = None,
    proposals: Sequence[tuple[str, np.ndarray]] = (),
    size_in: tuple[float, float] = (8.0, 6.0),
    dpi: int = 120,
) -> Path:
    """Draw a path from above into ``out_png`` and return its path.

    Waypoints (the user's points d_k) as open circles, the Bézier control points b_i (eq. (2))
    as filled markers joined by a thin control polygon, the path as a solid line, obstacles as
    grey shapes (see :func:`obstacle_outline`), optionally a flown track ``flown_enu_m``
    (n, >= 2: east, north) dashed. Axes in metres (east, north), equal scale.
    """
    out = Path(out_png)
    points = np.asarray(list(waypoints), dtype=float).reshape(-1, 2)
    fig = Figure(figsize=size_in, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    _draw_obstacles(ax, obstacles)
    b = path.control_points
    ax.plot(b[:, 0], b[:, 1], color="0.55", linewidth=0.6, zorder=2)
    ax.plot(b[:, 0], b[:, 1], "s", color="black", markersize=4, label="control points b", zorder=4)
    track = path.polyline(step_m=max(path.length_m / 2000.0, 0.05))
    ax.plot(track[:, 0], track[:, 1], "-", color="tab:blue", linewidth=1.8, label="path", zorder=3)
    if flown_enu_m is not None:
        flown = np.asarray(flown_enu_m, dtype=float)
        ax.plot(flown[:, 0], flown[:, 1], "--", color="tab:red", linewidth=1.2, label="flown")
    for label, curve in proposals:
        colour = _CATEGORY_COLOURS.get(label.split()[0], "tab:purple")
        ax.plot(curve[:, 0], curve[:, 1], "-.", color=colour, linewidth=1.4)
        ax.annotate(label, tuple(curve[-1]), fontsize=8, color="black")
    if points.size:
        ax.plot(
            points[:, 0],
            points[:, 1],
            "o",
            markerfacecolor="none",
            markeredgecolor="tab:orange",
            markersize=9,
            markeredgewidth=1.5,
            label="waypoints d",
            zorder=5,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    _save_png(fig, out)
    return out


@dataclass(frozen=True, slots=True)
class RunTrack:
    """What a run's log holds for plotting: time series (SI) and the scenario it flew."""

    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    alt_msl_m: np.ndarray
    cmd_alt_msl_m: np.ndarray
    airspeed_mps: np.ndarray
    cmd_airspeed_mps: np.ndarray
    roll_rad: np.ndarray
    cmd_roll_rad: np.ndarray
    cross_track_m: np.ndarray
    laser_t_s: np.ndarray
    laser_range_m: np.ndarray
    scenario_text: str
    outcome: str
    seed: int | None = None
    scenario_overrides: tuple[tuple[str, Any], ...] = ()


def read_run_track(log_path: str | Path) -> RunTrack:
    """Read the aircraft state, laser range and scenario from a run log (``run.mcap``)."""
    from sna.telemetry.mcap_log import read_messages, scan_log

    scan = scan_log(log_path)
    metadata = {name: dict(fields) for name, fields in scan.metadata}
    names = (
        "t_s east_m north_m alt_msl_m cmd_alt_msl_m airspeed_mps cmd_airspeed_mps roll_rad "
        "cmd_roll_rad cross_track_m"
    ).split()
    rows = [
        [getattr(m.decoded, n) for n in names] for m in read_messages(log_path, ["/aircraft/state"])
    ]
    states = np.array(rows, dtype=float).reshape(-1, len(names))
    laser = np.array(
        [
            (m.decoded.t_s, m.decoded.range_m if m.decoded.has_return else math.nan)
            for m in read_messages(log_path, ["/laser/range"])
        ],
        dtype=float,
    ).reshape(-1, 2)
    make: Any = RunTrack  # its leading fields are the state columns, in order
    return make(
        *(states[:, i] for i in range(len(names))),
        laser_t_s=laser[:, 0],
        laser_range_m=laser[:, 1],
        scenario_text=metadata.get("sna.run", {}).get("scenario_text", ""),
        outcome=metadata.get("sna.outcome", {}).get("outcome", "unfinished"),
        seed=int(metadata["sna.run"]["seed"]) if "seed" in metadata.get("sna.run", {}) else None,
        scenario_overrides=tuple(
            sorted(json.loads(metadata.get("sna.run", {}).get("scenario_overrides", "{}")).items())
        ),
    )


_CATEGORY_COLOURS = {"I": "tab:red", "II": "tab:orange", "III": "gold"}


def _draw_detections(ax: Any, result_json: Path) -> None:
    """Detections from the run's result.json: the aircraft's position (triangle, coloured by
    Table 2 category and labelled with category, D and side) joined to the return's hit point."""
    if not result_json.exists():
        return
    import json

    detections = json.loads(result_json.read_text(encoding="utf-8")).get("detections") or []
    labelled: set[str] = set()
    for d in detections:
        (ax_e, ax_n, _), (hit_e, hit_n, _) = d["position_enu_m"], d["hit_enu_m"]
        colour = _CATEGORY_COLOURS.get(d["category"], "black")
        label = f"detection {d['category']}" if d["category"] not in labelled else None
        labelled.add(d["category"])
        ax.plot([ax_e, hit_e], [ax_n, hit_n], ":", color=colour, linewidth=0.9)
        ax.plot(ax_e, ax_n, "^", color=colour, markeredgecolor="black", markersize=8, label=label)
        ax.plot(hit_e, hit_n, "x", color=colour, markersize=7)
        ax.annotate(
            f"{d['category']} {d['range_m']:.0f} m {d['direction']}",
            (ax_e, ax_n),
            textcoords="offset points",
            xytext=(4, -12),
            fontsize=7,
        )


def proposed_curves(scenario: Any, ahead_m: float = 360.0) -> list[tuple[str, np.ndarray]]:
    """The paper's Fig. 5: the adapted curve Table 2 proposes for each obstacle as if it alone
    were sensed from the initial position (category by its distance D, side by the planned
    path's curvature there), for obstacles within the laser's range ahead (±45°)."""
    from sna.avoidance.adapted_path import drift_course_rad, drift_path, side_from_curvature
    from sna.sim import adapted_path_config

    config = adapted_path_config(scenario)
    table = config.table
    path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
    start = scenario.initial.position_m
    heading = scenario.initial.heading_rad
    kappa = float(path.curvature(path.closest_point(start).s_m))
    side = side_from_curvature(kappa, config)
    curves = []
    for obstacle in scenario.obstacles:
        centre = getattr(obstacle, "centre_en_m", None) or obstacle.centre_enu_m[:2]
        d_e, d_n = centre[0] - start[0], centre[1] - start[1]
        distance = math.hypot(d_e, d_n) - getattr(obstacle, "radius_m", 0.0)
        bearing = math.remainder(math.atan2(d_e, d_n) - heading, 2 * math.pi)
        if distance > ahead_m or abs(bearing) > math.pi / 4:
            continue
        category = table.classify(distance)
        target = drift_course_rad(heading, side, table.drift_rad(category))
        curve = drift_path(start, heading, target, distance + 100.0, config)
        label = f"{category.value} (D {distance:.0f} m, {side.value})"
        curves.append((label, curve.polyline(step_m=5.0)))
    return curves


def _save_png(fig: Figure, out: Path) -> None:
    """Write the figure through sna.outputs.write_atomic: exclusive, no link in the folder
    followed, one rename; an unwritable folder is one line (exit 2)."""
    from sna.outputs import write_atomic

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", metadata=_PNG_METADATA)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from sna.errors import OutputError

        raise OutputError(f"{out.parent}: cannot create the folder: {exc.strerror}") from None
    write_atomic(out, buffer.getvalue())


def plot_run(log_path: str | Path, out_png: str | Path, *, dpi: int = 110) -> Path:
    """A flown run: top view (planned path dashed, flown track solid, obstacles, the paper's
    Fig. 7 style) beside time histories of altitude, airspeed, bank, cross-track error and
    laser range."""
    from sna.scenario import LoadedScenario, parse_scenario

    track = read_run_track(log_path)
    overrides = dict(track.scenario_overrides)  # a campaign run's sampled values
    scenario = parse_scenario(track.scenario_text, source=str(log_path), overrides=overrides)
    path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
    fig = Figure(figsize=(13.0, 7.5), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(5, 2, width_ratios=(1.25, 1.0))
    top = fig.add_subplot(grid[:, 0])
    loaded = LoadedScenario(
        scenario, Path(log_path).with_name("scenario.toml"), track.scenario_text
    )
    obstacles = world_obstacles(loaded, track.seed)
    _draw_obstacles(top, obstacles)
    _draw_movers(top, mover_trajectories(obstacles, track.t_s), track)
    planned = path.polyline(step_m=max(path.length_m / 2000.0, 0.05))
    top.plot(planned[:, 0], planned[:, 1], "--", color="0.35", linewidth=1.2, label="planned")
    top.plot(track.east_m, track.north_m, "-", color="tab:blue", linewidth=1.6, label="flown")
    waypoints = np.asarray(scenario.path.waypoints_m, dtype=float)
    top.plot(waypoints[:, 0], waypoints[:, 1], "o", mfc="none", mec="tab:orange", label="d_k")
    _draw_detections(top, Path(log_path).with_name("result.json"))
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("east x [m]")
    top.set_ylabel("north y [m]")
    top.grid(True, linewidth=0.3)
    top.legend(loc="best", fontsize=8)
    top.set_title(f"{scenario.name}: {track.outcome}")
    panels = (
        ("altitude [m MSL]", track.alt_msl_m, track.cmd_alt_msl_m),
        ("airspeed [m/s]", track.airspeed_mps, track.cmd_airspeed_mps),
        ("bank [deg]", np.degrees(track.roll_rad), np.degrees(track.cmd_roll_rad)),
        ("cross-track [m]", track.cross_track_m, None),
    )
    axes: list[Any] = []
    for row, (label, value, command) in enumerate(panels):
        ax = fig.add_subplot(grid[row, 1], sharex=axes[0] if axes else None)
        ax.plot(track.t_s, value, color="tab:blue", linewidth=1.0)
        if command is not None:
            ax.plot(track.t_s, command, "--", color="tab:red", linewidth=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(True, linewidth=0.3)
        axes.append(ax)
    ax = fig.add_subplot(grid[4, 1], sharex=axes[0])
    if track.laser_t_s.size:
        ax.plot(track.laser_t_s, track.laser_range_m, ".", markersize=2, color="tab:green")
    else:
        ax.text(0.5, 0.5, "no laser in this run", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel("laser range [m]", fontsize=8)
    ax.set_xlabel("sim time [s]")
    ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    out = Path(out_png)
    _save_png(fig, out)
    return out
