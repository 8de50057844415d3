"""The logger's batch entry points write the same bytes as their one-at-a-time forms:
``log_laser_samples`` as ``log_laser`` per sample, ``log_state_values`` as ``log_state``, for
random sample times, returns and batch sizes (so with every topic falling due inside a batch,
at its first sample, at its last, or not at all)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sna.dynamics.interface import AircraftState
from sna.telemetry import GeoOrigin, RunLogger
from sna.telemetry import topics as tp


def _samples(rng: np.random.Generator, n: int) -> list[SimpleNamespace]:
    t_s = np.cumsum(rng.choice([0.001, 0.005, 0.02, 0.2, 0.7], size=n))
    out = []
    for t in t_s.tolist():
        hit = rng.random() < 0.4
        point = tuple(float(v) for v in rng.normal(size=3) * 100.0) if hit else None
        out.append(SimpleNamespace(t_s=t, range_m=float(rng.uniform(1, 300)) if hit else None,
                                   point_enu_m=point))  # fmt: skip
    return out


def _log(path: Path, samples: list[SimpleNamespace], batches: list[int] | None) -> bytes:
    log = RunLogger(path, origin=GeoOrigin(52.0, 10.0, 80.0))
    log.open(seed=1, scenario_name="batches", scenario_text="")
    if batches is None:
        for s in samples:
            if s.range_m is None:
                log.log_laser(s.t_s, math.nan, False, None)
            else:
                log.log_laser(s.t_s, s.range_m, True, s.point_enu_m)
    else:
        start = 0
        for size in batches:
            log.log_laser_samples(samples[start : start + size])
            start += size
    log.close()
    return path.read_bytes()


@pytest.mark.parametrize("seed", range(4))
def test_laser_batches_write_what_single_samples_write(tmp_path: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    samples = _samples(rng, 1500)
    sizes = rng.integers(0, 6, size=2000).tolist()
    cut = np.cumsum(sizes)
    batches = [int(k) for k in sizes[: int(np.searchsorted(cut, len(samples)))]]
    batches.append(len(samples) - sum(batches))
    single = _log(tmp_path / "single.mcap", samples, None)
    assert _log(tmp_path / "batched.mcap", samples, batches) == single


def test_state_values_write_what_named_extras_write(tmp_path: Path) -> None:
    files = []
    for form in ("named", "values"):
        log = RunLogger(tmp_path / f"{form}.mcap", origin=GeoOrigin(52.0, 10.0, 80.0))
        log.open(seed=1, scenario_name="state", scenario_text="")
        rng = np.random.default_rng(5)
        for k in range(3000):
            state = AircraftState(k / 120.0, *(float(v) for v in rng.normal(size=23)))
            values = rng.normal(size=len(tp.STATE_EXTRA_FIELDS)).tolist()
            extras = dict(zip(tp.STATE_EXTRA_FIELDS, values, strict=True))
            if k % 7 == 0:
                del extras["scan_coverage"]  # left out: NaN
            if form == "named":
                log.log_state(state, **extras)
            else:
                values = [extras.get(n, math.nan) for n in tp.STATE_EXTRA_FIELDS]
                log.log_state_values(state, values)
        log.close()
        files.append((tmp_path / f"{form}.mcap").read_bytes())
    assert files[0] == files[1]
