"""Smoke test of the sensor study's core (scenarios/studies/sensor_study.py): tiny grids, the
real kinematic twin, raycaster and laser."""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from sna.guidance.scan import ScanParams
from sna.randomness import stream

SCRIPT = Path(__file__).resolve().parents[1] / "scenarios" / "studies" / "sensor_study.py"


@pytest.fixture(scope="module")
def study() -> Iterator[ModuleType]:
    """The study script as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("sensor_study_under_test", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def small(study: ModuleType):
    config = study.StudyConfig(
        radii_m=(5.0,), rates_hz=(10.0, 200.0), amplitudes_deg=(0.0, 8.0), n_per_cell=8
    )
    return config, study.run_study(config)


def test_without_scan_only_the_centre_strip_is_seen(study: ModuleType, small) -> None:
    config, result = small
    for rate in config.rates_hz:
        cell = result.cells[(5.0, rate, 0.0)]
        assert cell.n == 8
        # the beam stays on the centre line: seen exactly when the axis is within r of it
        for trial in cell.trials:
            assert trial.detected == (abs(trial.cross_track_m) < 5.0)
        assert cell.low <= cell.p <= cell.high
        # straight at it, the first return comes at the laser's full range
        assert cell.first_seen_beyond(config.early_range_m)[0] == cell.detected


def test_detections_are_useful_returns(study: ModuleType, small) -> None:
    config, result = small
    for cell in result.cells.values():
        assert cell.detected == sum(t.detected for t in cell.trials)
        early, lo, hi = cell.first_seen_beyond(config.early_range_m)
        assert early <= cell.detected and lo <= early / cell.n <= hi
        for t in cell.trials:
            assert abs(t.cross_track_m) <= 30.0
            assert config.along_min_m <= t.along_m <= config.along_min_m + config.along_span_m
            if t.detected:
                assert 150.0 <= t.range_m <= 360.0
                # the return came from the cylinder: the aircraft was that far from it
                assert t.along_m - 20.0 * t.t_s == pytest.approx(t.range_m, abs=15.0)
            else:
                assert math.isnan(t.range_m)


def test_the_weave_sees_more_and_costs_a_little(small) -> None:
    config, result = small
    for rate in config.rates_hz:
        assert result.cells[(5.0, rate, 8.0)].detected >= result.cells[(5.0, rate, 0.0)].detected
        assert result.coverage[(8.0, rate)] > 10.0 * result.coverage[(0.0, rate)]
    still, weave = result.costs[0.0], result.costs[8.0]
    assert still.max_cross_track_m < 1e-9 and abs(still.extra_path_fraction) < 1e-9
    assert 0.003 < weave.extra_path_fraction < 0.015
    assert 2.0 < weave.max_cross_track_m < 5.0


def test_one_placement_off_the_centre_line(study: ModuleType) -> None:
    config = study.StudyConfig()
    still = study.fly(config, ScanParams(enabled=False))
    weave = study.fly(config, ScanParams(enabled=True))
    args = (22.0, 1000.0, 2.0, 50.0)
    missed = study.detect(still, *args, stream(1, "t"), config)
    seen = study.detect(weave, *args, stream(1, "t"), config)
    again = study.detect(weave, *args, stream(1, "t"), config)
    assert not missed.detected
    assert seen.detected and seen.range_m >= 150.0
    assert again == seen  # same stream, same trial


def test_outputs_are_written(study: ModuleType, small, tmp_path: Path) -> None:
    config, result = small
    md, png = tmp_path / "s.md", tmp_path / "s.png"
    periods = study.run_period_sweep(
        replace(config, n_per_cell=2), periods_s=(5.0,), amplitude_deg=8.0, radius_m=5.0
    )
    assert periods[0].period_s == 5.0 and set(periods[0].cells) == set(config.rates_hz)
    assert periods[0].cells[10.0].trials[0].along_m <= 2 * 20.0 * 5.0 * 2 + 400.0
    winds = study.run_wind_sweep(
        replace(config, n_per_cell=6), crosswinds_mps=(4.0,), amplitudes_deg=(8.0,)
    )
    row = winds[0]
    assert math.degrees(row.crab_rad) == pytest.approx(11.537, abs=1e-3)
    assert row.compensated.amplitude_deg == pytest.approx(8.0 + 11.537, abs=1e-3)
    # crabbed upwind, the plain weave misses what the widened one sees
    assert row.compensated.detected > row.cells[8.0].detected
    study.write_markdown(result, md, periods, winds)
    study.write_png(result, png)
    text = md.read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| 5 m |")]
    assert len(rows) == 3 * len(config.rates_hz)  # p, first seen >= 300 m, median range
    assert "±8°" in text and "Headline" in text and "| 5 s |" in text and "## Crosswind" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_placements_are_seeded(study: ModuleType) -> None:
    a = study.placements(study.StudyConfig(n_per_cell=50))
    b = study.placements(study.StudyConfig(n_per_cell=50))
    c = study.placements(study.StudyConfig(n_per_cell=50, seed=5))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    assert np.all(np.abs(a[0]) <= 1.0)
