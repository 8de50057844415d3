"""The house of issue 11 through its public API: registries, [[sensors]], schema 1 files, the
rate table, the aircraft manifest and ``sna.run``. Every flight here is a real run."""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import pytest
from pydantic import Field

import sna
from sna.avoidance.strategy import BaseStrategy, Decision, Strategy
from sna.config import ConfigModel
from sna.dynamics.interface import AircraftState
from sna.errors import ScenarioError
from sna.registry import SENSORS, STRATEGIES
from sna.scenario import LoadedScenario, json_schema, parse_scenario, upgrade_hint
from sna.sensing.base import SampleBatch, Sensor
from sna.sensing.laser import PerceivedSample
from sna.sim import Outcome, run_scenario
from sna.telemetry.mcap_log import read_messages

REPO = Path(__file__).resolve().parents[2]

BASE = """
schema_version = {version}
name = "house"
seed = 5
dynamics = "{dynamics}"
[sim]
duration_s = {duration}
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = 20.0
[path]
waypoints_m = [[0.0, 0.0], [1500.0, 0.0]]
alt_msl_m = 100.0
"""


def loaded_from(text: str, name: str = "house.toml") -> LoadedScenario:
    return LoadedScenario(parse_scenario(text, source=name), Path(name), text)


def base(version: int = 2, dynamics: str = "kinematic", duration: float = 20.0) -> str:
    return BASE.format(version=version, dynamics=dynamics, duration=duration)


# ------------------------------------------------------------------ a dummy strategy


class ClimbAfterSamples(BaseStrategy):
    """Counts the samples it is handed; after ``n`` of them asks for 15 m more altitude."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.samples = 0
        self.sensor_ids: set[str] = set()

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        self.samples += 1

    def update(self, aircraft: AircraftState) -> Decision:
        return Decision(None, 15.0 if self.samples >= self.n else 0.0, ())

    def finish(self, t_s: float) -> tuple[Any, ...]:
        return ()


@pytest.fixture
def climb_strategy() -> Iterator[list[ClimbAfterSamples]]:
    made: list[ClimbAfterSamples] = []

    def factory(context: Any) -> ClimbAfterSamples:
        made.append(ClimbAfterSamples(20))
        return made[-1]

    STRATEGIES.register("test_climb", factory, summary="climbs after 20 samples")
    try:
        yield made
    finally:
        STRATEGIES.unregister("test_climb")


# ------------------------------------------------------------------ a dummy sensor


class TickSpec(ConfigModel):
    kind: Literal["test_tick"] = "test_tick"
    id: str = Field("tick", min_length=1)
    rate_hz: float = Field(5.0, gt=0.0, le=100.0)


class TickSample:
    """A sample without a beam: it 'ranges' the aircraft's own altitude."""

    def __init__(self, t_s: float, up_m: float) -> None:
        self.t_s = t_s
        self.range_m = up_m
        self.truth_obstacle_id = None
        self.point_enu_m = None

    @property
    def perceived(self) -> PerceivedSample:
        return PerceivedSample(self.t_s, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), self.range_m)


class TickSensor:
    kind = "test_tick"
    mount = None

    def __init__(self, spec: TickSpec) -> None:
        self.id = spec.id
        self.period_s = 1.0 / spec.rate_hz
        self.next_s = 0.0
        self.batches = 0

    def samples_between(self, before: AircraftState, after: AircraftState) -> SampleBatch:
        samples, poses = [], []
        while self.next_s <= after.t_s + 1e-9:
            samples.append(TickSample(self.next_s, after.up_m))
            poses.append(after)
            self.next_s += self.period_s
        self.batches += bool(samples)
        return SampleBatch(self.id, samples, poses)


@pytest.fixture
def tick_sensor() -> Iterator[list[TickSensor]]:
    made: list[TickSensor] = []

    def factory(spec: TickSpec, context: Any) -> TickSensor:
        made.append(TickSensor(spec))
        return made[-1]

    SENSORS.register("test_tick", factory, config=TickSpec)
    try:
        yield made
    finally:
        SENSORS.unregister("test_tick")


def test_a_registered_strategy_and_sensor_fly_end_to_end(
    climb_strategy: list[ClimbAfterSamples], tick_sensor: list[TickSensor], tmp_path: Path
) -> None:
    text = base(duration=40.0) + (
        '[[sensors]]\nkind = "test_tick"\nid = "altimeter"\nrate_hz = 5.0\n'
        '[avoidance]\nstrategy = "test_climb"\n'
    )
    loaded = loaded_from(text)
    assert (
        "test_climb" in json_schema()["$defs"]["AvoidanceSection"]["properties"]["strategy"]["enum"]
    )
    done = sna.run(loaded, out=tmp_path / "run")
    sensor, strategy = tick_sensor[-1], climb_strategy[-1]
    assert isinstance(sensor, Sensor) and isinstance(strategy, Strategy)
    # 5 Hz for 40 s: every sample reached the strategy, which then asked for the climb
    assert strategy.samples == pytest.approx(200, abs=2)
    assert done.result.final_state is not None
    assert done.result.final_state.alt_msl_m > 110.0
    assert done.log_path is not None and done.result_path is not None
    assert json.loads(done.result_path.read_text())["outcome"] == done.result.outcome.value


def test_an_unknown_kind_names_the_known_ones() -> None:
    with pytest.raises(ScenarioError, match=r"sensors\[0\]\.kind: must be one of 'laser'"):
        loaded_from(base() + '[[sensors]]\nkind = "radar"\n')
    with pytest.raises(ScenarioError, match=r"avoidance\.strategy: must be one of 'none'"):
        loaded_from(base() + '[avoidance]\nstrategy = "magic"\n')


def test_sensor_fields_are_checked_by_their_own_model_with_their_bounds() -> None:
    with pytest.raises(ScenarioError) as caught:
        loaded_from(base() + '[[sensors]]\nkind = "laser"\nrate_hz = 500.0\nnoise = 1\n')
    problems = caught.value.problems
    assert "house.toml: sensors[0].rate_hz: must be between 10 and 200, got 500" in problems
    assert "house.toml: sensors[0].noise: unknown key" in problems
    with pytest.raises(ScenarioError, match=r"sensors\[1\]\.id: 'laser' is already sensors\[0\]"):
        loaded_from(base() + '[[sensors]]\nkind = "laser"\n[[sensors]]\nkind = "laser"\n')


# ------------------------------------------------------------------ two lasers


def two_lasers_text(dynamics: str) -> str:
    """A forward laser and one 40 degrees to the right; a tower right of the path that only the
    right one can see, and one ahead on the path's line that both see."""
    return (
        base(dynamics=dynamics, duration=30.0)
        + """
[[sensors]]
kind = "laser"
id = "laser"
rate_hz = 50.0
[[sensors]]
kind = "laser"
id = "laser_right"
rate_hz = 20.0
boresight_azimuth_deg = 40.0
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [450.0, -200.0]
radius_m = 10.0
height_m = 300.0
[[obstacles]]
kind = "cylinder"
id = 2
centre_en_m = [900.0, 60.0]
radius_m = 10.0
height_m = 300.0
"""
    )


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_two_lasers_with_different_boresights_fly_and_log_both(
    dynamics: str, tmp_path: Path, node_check: Any
) -> None:
    done = sna.run(loaded_from(two_lasers_text(dynamics)), out=tmp_path)
    assert done.log_path is not None
    report = node_check(done.log_path)
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report
    ranges: dict[str, list[float]] = {"/laser/range": [], "/laser_right/range": []}
    hits = {"/laser/hits": 0, "/laser_right/hits": 0}
    for message in read_messages(done.log_path, topics=[*ranges, *hits]):
        if message.topic in ranges:
            ranges[message.topic].append(message.decoded.range_m)
        else:
            hits[message.topic] += 1
    # each at its own rate: 25 Hz log slots of a 50 Hz laser, 20 Hz for the other
    assert len(ranges["/laser/range"]) == pytest.approx(25 * 30, rel=0.02)
    assert len(ranges["/laser_right/range"]) == pytest.approx(20 * 30, rel=0.02)
    # the right-looking laser ranges tower 1 (about 250-330 m off the nose's right); the
    # forward one, on a path 60 m beside tower 2, sees neither
    right = [r for r in ranges["/laser_right/range"] if math.isfinite(r)]
    forward = [r for r in ranges["/laser/range"] if math.isfinite(r)]
    assert len(right) >= 5 and hits["/laser_right/hits"] >= 1
    assert forward == [] and hits["/laser/hits"] == 0


def test_a_second_laser_draws_its_own_noise_stream() -> None:
    """Adding a sensor never shifts the first one's numbers (named streams)."""
    one = base(duration=25.0) + '[[sensors]]\nkind = "laser"\nrate_hz = 50.0\n'
    one += '[avoidance]\nstrategy = "adapted_path"\n'
    one += '[[obstacles]]\nkind = "cylinder"\nid = 1\ncentre_en_m = [600.0, 0.0]\n'
    one += "radius_m = 10.0\nheight_m = 300.0\n"
    two = one + '[[sensors]]\nkind = "laser"\nid = "rear"\nboresight_azimuth_deg = 90.0\n'
    first = run_scenario(loaded_from(one))
    second = run_scenario(loaded_from(two))
    assert first.detections and first.detections == second.detections


# ------------------------------------------------------------------ schema 1 files


def test_a_schema_1_file_means_the_same_run_as_its_schema_2_form() -> None:
    old = base(version=1, duration=30.0) + "[sensor]\nrate_hz = 50.0\nnoise_sigma_m = 0.8\n"
    old += '[avoidance]\nstrategy = "adapted_path"\n'
    old += '[[obstacles]]\nkind = "cylinder"\nid = 1\ncentre_en_m = [600.0, 0.0]\n'
    old += "radius_m = 10.0\nheight_m = 300.0\n"
    new = old.replace("schema_version = 1", "schema_version = 2").replace(
        "[sensor]\n", '[[sensors]]\nkind = "laser"\nid = "laser"\n'
    )
    a, b = loaded_from(old), loaded_from(new)
    assert a.scenario.sensors == b.scenario.sensors
    ra, rb = run_scenario(a).to_json(), run_scenario(b).to_json()
    assert ra.pop("run_id") != rb.pop("run_id")  # the identity hashes the file's text
    assert ra == rb and ra["detections"]
    assert "write [sensor] as [[sensors]]" in (upgrade_hint(a) or "")
    assert upgrade_hint(b) is None


def test_schema_1_campaign_paths_still_apply() -> None:
    old = base(version=1) + "[sensor]\nrate_hz = 50.0\n"
    loaded = parse_scenario(old, overrides={"sensor.noise_sigma_m": 0.9, "sensor.rate_hz": 20.0})
    assert loaded.sensors[0].noise_sigma_m == 0.9 and loaded.sensors[0].rate_hz == 20.0
    new = base(version=2) + '[[sensors]]\nkind = "laser"\n'
    assert parse_scenario(new, overrides={"sensors[0].rate_hz": 20.0}).sensors[0].rate_hz == 20.0


def test_each_form_refuses_the_other() -> None:
    with pytest.raises(ScenarioError, match=r"sensors: \[\[sensors\]\] needs schema_version = 2"):
        loaded_from(base(version=1) + '[[sensors]]\nkind = "laser"\n')
    with pytest.raises(ScenarioError, match="sensor: schema_version 2 takes"):
        loaded_from(base(version=2) + "[sensor]\nrate_hz = 50.0\n")


def test_validate_says_how_to_write_a_schema_1_file(tmp_path: Path, capsys: Any) -> None:
    from sna.cli import main

    path = tmp_path / "old.toml"
    path.write_text(base(version=1) + "[sensor]\nrate_hz = 50.0\n")
    assert main(["validate", str(path)]) == 0
    captured = capsys.readouterr()
    assert f"{path}: ok" in captured.out
    assert 'write [sensor] as [[sensors]] with kind = "laser"' in captured.err


# ------------------------------------------------------------------ the rate table


def test_the_rate_table_lists_every_part_in_order() -> None:
    from sna.sim.build import build_backend, build_sensors, new_context
    from sna.sim.loop import Flight

    text = two_lasers_text("jsbsim")
    context = new_context(loaded_from(text))
    flight = Flight(context, *build_backend(context))
    flight.start(build_sensors(context), ())
    table = flight.rate_table()
    assert table.rows() == [
        ("guidance_and_pilot", 2),  # 120 Hz dynamics, 60 Hz autopilot
        ("sensor laser", 1),
        ("sensor laser_right", 1),
        ("coverage", 1),
        ("truth", 1),
        ("observers", 1),
    ]
    assert len(table.due(1)) == 5 and len(table.due(2)) == 6


# ------------------------------------------------------------------ aircraft as a manifest


def heavy_p200(root: Path) -> Path:
    """The P 200 copied as a second airframe: 1.5 kg more empty mass and its own gains file
    whose course loop is twice as soft."""
    folder = root / "p200_heavy"
    shutil.copytree(REPO / "aircraft" / "p200", folder)
    xml = (folder / "p200.xml").read_text()
    (folder / "p200.xml").unlink()
    marker = '<emptywt unit="KG">'
    start = xml.index(marker) + len(marker)
    end = xml.index("</emptywt>", start)
    xml = xml[:start] + f"{float(xml[start:end]) + 1.5:.4f}" + xml[end:]
    (folder / "p200_heavy.xml").write_text(xml)
    gains = json.loads((folder / "autopilot_gains.json").read_text())
    gains["course"]["kp"] = gains["course"]["kp"] / 2.0
    (folder / "soft_gains.json").write_text(json.dumps(gains))
    manifest = (folder / "manifest.toml").read_text()
    manifest = manifest.replace('name = "p200"', 'name = "p200_heavy"')
    manifest = manifest.replace('jsbsim_model = "p200"', 'jsbsim_model = "p200_heavy"')
    manifest = manifest.replace(
        'gains_file = "autopilot_gains.json"', 'gains_file = "soft_gains.json"'
    )
    (folder / "manifest.toml").write_text(manifest)
    return folder


def test_a_second_airframe_is_a_folder_flown_through_its_manifest(tmp_path: Path) -> None:
    heavy_p200(tmp_path / "fleet")
    shutil.copytree(REPO / "aircraft" / "p200", tmp_path / "fleet" / "p200")
    text = base(dynamics="jsbsim", duration=30.0).replace(
        "[initial]", '[aircraft]\nroot = "fleet"\nmodel = "MODEL"\n[initial]'
    )
    path = tmp_path / "s.toml"
    results = {}
    for model in ("p200", "p200_heavy"):
        path.write_text(text.replace("MODEL", model))
        results[model] = sna.run(path).result
    light, heavy = results["p200"], results["p200_heavy"]
    assert light.outcome is heavy.outcome is Outcome.TIMEOUT
    # more mass: more power for the same speed (its own XML), and the soft course gain of its
    # own gains file joins the path more slowly
    assert heavy.energy_used_wh > 1.05 * light.energy_used_wh
    from sna.sim.build import new_context

    contexts = {}
    for model in ("p200", "p200_heavy"):
        path.write_text(text.replace("MODEL", model))
        contexts[model] = new_context(sna.load(path))
    assert contexts["p200_heavy"].gains.course.kp == pytest.approx(
        contexts["p200"].gains.course.kp / 2.0
    )
    assert contexts["p200_heavy"].aircraft.gains_path.name == "soft_gains.json"


def test_the_twin_flies_the_mass_of_the_airframe_folder(tmp_path: Path) -> None:
    """Both backends, same aircraft: the kinematic twin takes its airframe mass from the folder's
    JSBSim model (not a P 200 constant), so its trim angle of attack at the start agrees with
    JSBSim's within 0.2 deg for the P 200 and for the 1.5 kg heavier copy, whose alpha is
    clearly higher."""
    from sna.aircraft import empty_mass_kg, load_aircraft
    from sna.sim.build import build_backend, new_context

    heavy_p200(tmp_path / "fleet")
    shutil.copytree(REPO / "aircraft" / "p200", tmp_path / "fleet" / "p200")
    assert empty_mass_kg(load_aircraft("p200_heavy", tmp_path / "fleet").model_path) == (
        pytest.approx(empty_mass_kg(load_aircraft("p200").model_path) + 1.5)
    )
    path = tmp_path / "s.toml"
    alpha = {}
    for model in ("p200", "p200_heavy"):
        for dynamics in ("jsbsim", "kinematic"):
            text = base(dynamics=dynamics).replace(
                "[initial]", f'[aircraft]\nroot = "fleet"\nmodel = "{model}"\n[initial]'
            )
            path.write_text(text)
            backend, _pilot = build_backend(new_context(sna.load(path)))
            alpha[model, dynamics] = math.degrees(backend.state().alpha_rad)
            getattr(backend, "close", lambda: None)()
    for model in ("p200", "p200_heavy"):
        assert alpha[model, "kinematic"] == pytest.approx(alpha[model, "jsbsim"], abs=0.2)
    assert alpha["p200_heavy", "kinematic"] > alpha["p200", "kinematic"] + 0.8


def test_an_unknown_aircraft_names_the_known_ones(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(base().replace("[initial]", '[aircraft]\nmodel = "p300"\n[initial]'))
    with pytest.raises(
        ScenarioError, match=r"aircraft\.model: .*p300/manifest\.toml: no such .*p200"
    ):
        sna.run(path)


def test_the_payload_limit_comes_from_the_manifest(tmp_path: Path) -> None:
    folder = heavy_p200(tmp_path)
    manifest = (
        (folder / "manifest.toml")
        .read_text()
        .replace("payload_max_kg = 1.0", "payload_max_kg = 0.2")
    )
    (folder / "manifest.toml").write_text(manifest)
    path = tmp_path / "s.toml"
    path.write_text(
        base().replace(
            "[initial]",
            f'[aircraft]\nroot = "{tmp_path}"\nmodel = "p200_heavy"\npayload_kg = 0.5\n[initial]',
        )
    )
    with pytest.raises(
        ScenarioError, match=r"aircraft\.payload_kg: must be <= 0\.2 for p200_heavy"
    ):
        sna.run(path)


# ------------------------------------------------------------------ the Python API


def test_sna_run_applies_overrides_and_writes_nothing_without_out(tmp_path: Path) -> None:
    fig4 = REPO / "scenarios" / "paper_fig4.toml"
    plain = sna.run(fig4, duration_s=5.0, dynamics="kinematic")
    faster = sna.run(
        fig4, duration_s=5.0, dynamics="kinematic", overrides={"path.airspeed_mps": 24.0}
    )
    assert plain.out_dir is None and plain.log_path is None
    assert faster.result.path_length_m > plain.result.path_length_m
    loaded = sna.load(fig4, overrides={"seed": 11})
    assert loaded.scenario.seed == 11 and dict(loaded.overrides) == {"seed": 11}
    logged = sna.run(loaded, duration_s=3.0, dynamics="kinematic", out=tmp_path / "a")
    assert logged.result.seed == 11 and logged.log_path == tmp_path / "a" / "run.mcap"
