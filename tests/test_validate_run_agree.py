"""What ``sna validate`` accepts, ``sna run`` flies to a named outcome; what it refuses, ``sna run``
refuses the same way (exit 2, one line per problem), never an internal error.

Scenarios are drawn from the JSON Schema itself (``sna schema``, through
``tests/schema_strategy.py``): whole files drawn from it, and the demo with some of its sections
replaced by drawn ones (so that many of the draws fly). Runs are short (``--duration``), the
examples bounded and derandomized (the same cases on every machine).

Test-speed concessions (they bound time, not what may be drawn): at most 4 items in an array
(4 waypoints, obstacles, track points), ``forest.count`` at most 200, terrain nodes at most 300
a side, strings at most 20 characters.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import tempfile
import tomllib
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sna.cli import main
from sna.scenario import json_schema
from sna.sim import Outcome

REPO = Path(__file__).resolve().parents[1]


def _load(name: str) -> Any:  # pytest's importlib mode does not put tests/ on sys.path
    spec = importlib.util.spec_from_file_location(
        f"sna_tests_{name}", REPO / "tests" / f"{name}.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_strategy = _load("schema_strategy")
from_schema, toml_text = _strategy.from_schema, _strategy.toml_text
SCHEMA = json_schema()
CAPS = {"forest.count": 200, "terrain.nodes[]": 300, "terrain.n_hills": 50}
DEMO = tomllib.loads((REPO / "scenarios" / "demo.toml").read_text())
OUTCOMES = {o.value for o in Outcome} - {Outcome.ERROR.value}
SETTINGS = settings(
    max_examples=30,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def _check_agreement(data: dict[str, Any]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "drawn.toml"
        scenario.write_text(toml_text(data), encoding="utf-8")
        valid, _, valid_err = _cli("validate", str(scenario))
        out = Path(tmp) / "out"
        ran, _, run_err = _cli("run", str(scenario), "--out", str(out), "--duration", "1.5")
        assert "internal error" not in run_err + valid_err, (run_err, toml_text(data))
        assert valid in (0, 2) and ran == valid, (valid, ran, valid_err, run_err, toml_text(data))
        if ran == 2:
            lines = run_err.strip().splitlines()
            assert lines and all(line.startswith("sna: error: ") for line in lines), run_err
            assert not out.exists(), "a refused run wrote its folder"
        else:
            result = json.loads((out / "result.json").read_text())
            assert result["outcome"] in OUTCOMES, result
            assert sorted(p.name for p in out.iterdir()) == ["result.json", "run.mcap"]


@SETTINGS
@given(from_schema(SCHEMA, size_caps=CAPS))
def test_whole_files_drawn_from_the_schema(data: dict[str, Any]) -> None:
    _check_agreement(data)


SECTIONS = sorted(set(SCHEMA["properties"]) - {"schema_version", "campaign"})


@st.composite
def demo_with_drawn_sections(draw: Any) -> dict[str, Any]:
    whole = draw(from_schema(SCHEMA, size_caps=CAPS))
    names = draw(st.lists(st.sampled_from(SECTIONS), min_size=1, max_size=3, unique=True))
    data = dict(DEMO)
    for name in names:
        if name in whole:
            data[name] = whole[name]
        elif name not in ("initial", "path", "name", "seed"):
            data.pop(name, None)
    return data


@SETTINGS
@given(demo_with_drawn_sections())
def test_the_demo_with_drawn_sections(data: dict[str, Any]) -> None:
    _check_agreement(data)
