"""summary.json and report.md from rows with gaps."""

from __future__ import annotations

import json
from pathlib import Path

from sna.campaign.report import build_summary, format_summary, write_report
from sna.campaign.stats import wilson_interval

IDENTITY = {"runs": 4, "seed": 1, "scenario_sha256": "ab" * 32, "strategies": ["a", "b"]}


def rows() -> list[dict]:
    out = []
    for i in range(4):
        out.append(
            {
                "index": i,
                "strategy": "a",
                "outcome": "collision" if i == 0 else "ok",
                "min_separation_m": float(i),
                "detection_range_m": None,
            }
        )
        out.append({"index": i, "strategy": "b", "outcome": "ok", "min_separation_m": None})
    out[-1] = {
        "index": 3,
        "strategy": "b",
        "outcome": "error",
        "error": "ValueError: x | y",
        "attempts": 2,
    }
    return out


def test_summary_holds_rates_intervals_and_field_summaries() -> None:
    summary = build_summary(rows(), ["a", "b"], IDENTITY)
    assert summary["complete"] and summary["errors"] == 1
    collision = summary["outcome_rates"]["a"]["collision"]
    assert collision["count"] == 1 and collision["n"] == 4
    assert (collision["low"], collision["high"]) == wilson_interval(1, 4)
    assert summary["outcome_rates"]["b"]["error"]["count"] == 1
    separation = summary["fields"]["min_separation_m"]
    assert separation["a"]["n"] == 4 and separation["a"]["median"] == 1.5
    assert separation["b"] == {**separation["b"], "n": 0, "missing": 4, "mean": None}
    assert build_summary(rows()[:3], ["a", "b"], IDENTITY)["complete"] is False


def test_report_tolerates_fields_without_values(tmp_path: Path) -> None:
    summary = write_report(tmp_path, rows(), ["a", "b"], IDENTITY)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    report = (tmp_path / "report.md").read_text()
    assert "| a | 4 |" in report and "No values recorded." in report
    assert "| collision | a vs b | 4 | 0 | 1 | 0 | 1 |" in report  # error rows pair too
    assert "ValueError: x \\| y" in report  # table-safe
    assert (tmp_path / "plots" / "min_separation_m.png").exists()
    assert not (tmp_path / "plots" / "detection_range_m.png").exists()
    assert (tmp_path / "plots" / "outcome_rates.png").read_bytes()[:4] == b"\x89PNG"


def test_format_summary_is_a_small_table() -> None:
    text = format_summary(build_summary(rows(), ["a", "b"], IDENTITY))
    lines = text.splitlines()
    assert lines[0] == "8 rows, 1 errors; rates with 95 % Wilson intervals:"
    assert lines[1].split() == ["strategy", "n", "collision", "error", "ok"]
    low, high = wilson_interval(1, 4)
    assert lines[2].startswith("a ") and f"1 (25.0 %, {100 * low:.1f} %–{100 * high:.1f} %)" in text
