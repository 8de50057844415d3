"""Named random streams: the Gymnasium-style determinism contract."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sna.randomness import stream, stream_int


def test_same_seed_and_name_give_the_same_numbers() -> None:
    assert np.array_equal(stream(5, "laser").random(8), stream(5, "laser").random(8))


def test_other_seed_or_other_name_give_other_numbers() -> None:
    base = stream(5, "laser").random(8)
    assert not np.array_equal(base, stream(6, "laser").random(8))
    assert not np.array_equal(base, stream(5, "wind").random(8))


def test_streams_do_not_depend_on_creation_order() -> None:
    first = stream(9, "laser").random(4)
    stream(9, "wind").random(100)  # another consumer drawing first must not shift the laser
    assert np.array_equal(first, stream(9, "laser").random(4))


def test_stream_int_is_stable_across_processes_and_hash_seeds() -> None:
    code = "from sna.randomness import stream_int; print(stream_int(11, 'jsbsim'))"
    outputs = {
        subprocess.run(
            [sys.executable, "-c", code],
            env={"PYTHONHASHSEED": hash_seed, "PATH": ""},
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        for hash_seed in ("0", "12345")
    }
    assert outputs == {str(stream_int(11, "jsbsim"))}
    assert 0 <= stream_int(11, "jsbsim") < 2**31 - 1


@pytest.mark.parametrize("bad", ["", "läser"])
def test_bad_stream_names_are_rejected(bad: str) -> None:
    with pytest.raises(ValueError, match="stream name"):
        stream(1, bad)


def test_negative_seed_is_rejected() -> None:
    with pytest.raises(ValueError, match="seed must be >= 0"):
        stream(-1, "laser")
