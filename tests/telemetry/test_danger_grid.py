"""The logger's reduction of a large danger map writes the Grid the reduction written out
writes (NaN as 0, zero padding, block maxima of the danger), from the danger map and from the
normalized map alike, for maps of any size (sides multiples of the block or not) holding
NaN, infinities and values outside [0, 1]."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sna.telemetry import mcap_log
from sna.telemetry import topics as tp


def _oracle(danger: np.ndarray) -> np.ndarray:
    """The reduction as the logger wrote it before (the obvious one)."""
    factor = max(1, math.ceil(max(danger.shape) / 200))
    if factor == 1:
        return danger
    rows, cols = (-(-n // factor) * factor for n in danger.shape)
    padded = np.zeros((rows, cols))
    padded[: danger.shape[0], : danger.shape[1]] = np.nan_to_num(danger, nan=0.0)
    return padded.reshape(rows // factor, factor, cols // factor, factor).max(axis=(1, 3))


class _Capture(mcap_log.RunLogger):
    """A logger that keeps the messages it would write."""

    def __init__(self) -> None:
        super().__init__("unused.mcap", origin=tp.GeoOrigin(0.0, 0.0))
        self.messages: list[bytes] = []

    def _write(self, key: str, msg: object, t_ns: int) -> None:  # type: ignore[override]
        self.messages.append(msg.SerializeToString())  # type: ignore[attr-defined]


def _map(rng: np.random.Generator) -> np.ndarray:
    shape = (int(rng.integers(1, 900)), int(rng.integers(1, 900)))
    values = rng.random(shape) * float(rng.choice([1.0, 1.5]))
    if rng.random() < 0.5:
        values = np.round(values, 1)  # ties within a block
    for special, share in ((math.nan, 0.001), (math.inf, 0.0005), (-math.inf, 0.0005)):
        if rng.random() < 0.4:
            values[rng.random(shape) < share] = special
    if rng.random() < 0.3:
        values[rng.random(shape) < 0.01] = float(rng.normal())  # below 0 too
    return values


@pytest.mark.parametrize("seed", range(6))
def test_same_grid_as_the_written_out_reduction(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for n in range(8):
        danger = _map(rng)
        origin, cell, up = (float(rng.normal()), float(rng.normal())), 0.5 + n, 3.0
        factor = max(1, math.ceil(max(danger.shape) / 200))
        log = _Capture()
        log.log_danger_map(0.0, danger, origin, cell, up)
        log._next_ns["grid"] = log.epoch_ns  # due again
        log.log_normalized_map(0.0, 1.0 - danger, origin, cell, up)
        log._next_ns["grid"] = log.epoch_ns
        log.log_normalized_map(0.0, danger, origin, cell, up)  # as a normalized map itself
        t_ns = tp.time_ns(0.0, log.epoch_ns)
        # log_normalized_map(x) writes what log_danger_map(1 - x) wrote
        for message, source in zip(
            log.messages, (danger, 1.0 - (1.0 - danger), 1.0 - danger), strict=True
        ):
            expected = tp.danger_grid(_oracle(source), origin, cell * factor, up, t_ns)
            assert message == expected.SerializeToString(), danger.shape


def test_block_danger_declines_nan() -> None:
    values = np.zeros((400, 400))
    values[3, 5] = math.nan
    assert mcap_log._block_danger(values, 2, False) is None
    assert mcap_log._block_danger(values, 2, True) is None
    values[3, 5] = 0.25
    assert mcap_log._block_danger(values, 2, False)[1, 2] == 0.25  # type: ignore[index]
    assert mcap_log._block_danger(values, 2, True)[1, 2] == 1.0  # type: ignore[index]
