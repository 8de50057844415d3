"""Golden digests: every shipped scenario, flown with both backends, gives the recorded bytes.

Each scenario in ``scenarios/`` is flown for its whole duration with JSBSim and with the
kinematic twin (the ``[campaign]`` section, where there is one, is just data for ``sna run``).
``tests/golden/digests.json`` holds, per flight, the SHA-256 of ``result.json`` without its
``versions`` and ``run_id`` fields and of ``run.mcap``, and ``tests/golden/results/`` the
results themselves.

Under the pinned versions (``constraints.txt``, recorded in the digests file) the bytes must
match exactly. Under other versions of the numeric libraries the floating-point work may round
differently: the test then compares the results field by field (1e-9 relative and absolute).

A change of behaviour regenerates the digests in one commit of its own that says why::

    .venv/bin/python tests/test_golden.py --update
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from sna.scenario import load_scenario
from sna.sim import run_scenario, versions

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden"
DIGESTS = GOLDEN / "digests.json"
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
BACKENDS = ("jsbsim", "kinematic")
FLIGHTS = [(path.stem, backend) for path in SCENARIOS for backend in BACKENDS]


def fly(stem: str, backend: str, out_dir: Path) -> tuple[dict[str, Any], str, str]:
    """Fly ``scenarios/<stem>.toml`` with ``backend``; its result without ``versions`` and the
    SHA-256 of that result's text and of the log."""
    loaded = load_scenario(REPO / "scenarios" / f"{stem}.toml")
    log_path = out_dir / "run.mcap"
    result = run_scenario(loaded, dynamics=backend, log_path=log_path).to_json()
    del result["versions"]
    del result["run_id"]  # a digest of the versions too (the log's bytes are compared whole)
    text = json.dumps(result, indent=2, allow_nan=False) + "\n"
    return (
        result,
        hashlib.sha256(text.encode()).hexdigest(),
        hashlib.sha256(log_path.read_bytes()).hexdigest(),
    )


def _key(stem: str, backend: str) -> str:
    return f"{stem}-{backend}"


def _close(expected: Any, actual: Any, where: str) -> list[str]:
    """Field-by-field comparison: numbers within 1e-9 (relative and absolute), the rest equal."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        if set(expected) != set(actual):
            return [f"{where}: keys {sorted(set(expected) ^ set(actual))} differ"]
        return [p for k in expected for p in _close(expected[k], actual[k], f"{where}.{k}")]
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{where}: {len(expected)} items recorded, {len(actual)} now"]
        return [
            p
            for i, (e, a) in enumerate(zip(expected, actual, strict=True))
            for p in _close(e, a, f"{where}[{i}]")
        ]
    numbers = (int, float)
    if (
        isinstance(expected, numbers)
        and isinstance(actual, numbers)
        and not isinstance(expected, bool)
    ):
        if math.isclose(expected, actual, rel_tol=1e-9, abs_tol=1e-9):
            return []
        return [f"{where}: recorded {expected!r}, now {actual!r}"]
    return [] if expected == actual else [f"{where}: recorded {expected!r}, now {actual!r}"]


def _recorded() -> dict[str, Any]:
    return json.loads(DIGESTS.read_text(encoding="utf-8"))


def test_every_shipped_scenario_is_recorded() -> None:
    """A scenario added to scenarios/ without its digests fails here (regenerate them)."""
    assert sorted(_recorded()["flights"]) == sorted(_key(s, b) for s, b in FLIGHTS)


@pytest.mark.slow
@pytest.mark.parametrize(("stem", "backend"), FLIGHTS, ids=[_key(s, b) for s, b in FLIGHTS])
def test_shipped_scenario_matches_its_golden_digest(
    stem: str, backend: str, tmp_path: Path
) -> None:
    recorded = _recorded()
    entry = recorded["flights"][_key(stem, backend)]
    result, result_sha, mcap_sha = fly(stem, backend, tmp_path)
    golden = json.loads((GOLDEN / "results" / f"{_key(stem, backend)}.json").read_text())
    if versions() == recorded["versions"]:
        assert result_sha == entry["result_sha256"], _close(golden, result, "result")
        assert mcap_sha == entry["mcap_sha256"], "run.mcap differs from the recorded log"
    else:  # other library versions: the floating-point work may round differently
        assert _close(golden, result, "result") == []


def update(keys: list[str]) -> None:
    """Fly every shipped scenario (or those named) and record digests and results."""
    import tempfile

    recorded = _recorded() if DIGESTS.exists() else {"flights": {}}
    recorded["versions"] = versions()
    (GOLDEN / "results").mkdir(parents=True, exist_ok=True)
    for stem, backend in FLIGHTS:
        key = _key(stem, backend)
        if keys and key not in keys and stem not in keys:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            result, result_sha, mcap_sha = fly(stem, backend, Path(tmp))
        recorded["flights"][key] = {"result_sha256": result_sha, "mcap_sha256": mcap_sha}
        (GOLDEN / "results" / f"{key}.json").write_text(
            json.dumps(result, indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        print(f"{key}: {result['outcome']} at {result['sim_time_s']} s", flush=True)
    known = {_key(s, b) for s, b in FLIGHTS}
    recorded["flights"] = {k: v for k, v in sorted(recorded["flights"].items()) if k in known}
    DIGESTS.write_text(json.dumps(recorded, indent=2, sort_keys=True) + "\n", encoding="utf-8")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--update", action="store_true", required=True)
    parser.add_argument("only", nargs="*", help="scenario stems or stem-backend keys")
    update(parser.parse_args().only)
    sys.exit(0)
