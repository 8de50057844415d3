"""One source of randomness: named, independent streams derived from the scenario seed.

Each consumer (sensor noise, wind, JSBSim's turbulence, obstacle sampling, ...) asks for a stream
by name. The stream's ``SeedSequence`` has the scenario seed as entropy and a spawn key derived
from the name alone (CRC-32, stable across processes and ``PYTHONHASHSEED``), so adding a new
consumer never shifts another one's numbers.
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["seed_sequence", "stream", "stream_int"]


def _name_key(name: str) -> int:
    if not name or not name.isascii():
        raise ValueError(f"stream name must be a non-empty ASCII string, got {name!r}")
    return zlib.crc32(name.encode("ascii"))


def seed_sequence(seed: int, name: str) -> np.random.SeedSequence:
    """The ``SeedSequence`` of the stream ``name`` under scenario seed ``seed``."""
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return np.random.SeedSequence(entropy=seed, spawn_key=(_name_key(name),))


def stream(seed: int, name: str) -> np.random.Generator:
    """A fresh generator (PCG64) for the stream ``name`` under scenario seed ``seed``."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, name)))


def stream_int(seed: int, name: str, high: int = 2**31 - 1) -> int:
    """One integer in [0, high) from the stream ``name``: a seed for a library with its own RNG
    (JSBSim's ``simulation/randomseed``)."""
    return int(seed_sequence(seed, name).generate_state(1, dtype=np.uint32)[0] % high)
