"""The README's "Campaign results" tables, generated from the campaigns' ``summary.json``.

Run the two campaigns, then this script::

    sna campaign scenarios/campaign_forest.toml --runs 300
    sna campaign scenarios/campaign_intruder.toml --runs 300
    python scenarios/studies/campaign_results.py > scenarios/studies/campaign_results.md

It prints, per campaign, the collision and reached-goal rates with their 95 % Wilson intervals and
the median minimum separation per strategy, beside the collision rates of the previous round's
loop, and the paired McNemar p-values of each strategy against ``none``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
CAMPAIGNS = {
    "forest": REPO / "logs" / "campaign_forest-campaign" / "summary.json",
    "intruder": REPO / "logs" / "campaign_intruder-campaign" / "summary.json",
}
PREVIOUS_COLLISION_PCT = {  # the previous round's loop (before issue 14's rejoin and tracker)
    "forest": {"none": 65.7, "adapted_path": 15.7, "distance_transform": 6.3, "combined": 9.7},
    "intruder": {"none": 2.7, "adapted_path": 1.0, "distance_transform": 1.7, "combined": 1.0},
}


def _rate(per: dict[str, Any], outcome: str) -> str:
    rate = per.get(outcome)
    if rate is None:
        return "0.0 %"
    return f"{100 * rate['rate']:.1f} % [{100 * rate['low']:.1f}, {100 * rate['high']:.1f}]"


def table(name: str, summary: dict[str, Any]) -> list[str]:
    """The markdown lines of one campaign."""
    runs = summary["campaign"].get("runs")
    previous = PREVIOUS_COLLISION_PCT.get(name, {})
    lines = [
        f"### {name} ({runs} runs, {summary['rows']} rows, {summary['errors']} errors)",
        "",
        "| strategy | collision (95 % Wilson) | before | reached goal | median min separation |"
        " McNemar p vs none (collision) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    paired = summary.get("paired", {}).get("collision", {})
    for strategy, per in summary["outcome_rates"].items():
        median = summary["fields"].get("min_separation_m", {}).get(strategy, {}).get("median")
        pair = paired.get(f"none vs {strategy}") or paired.get(f"{strategy} vs none")
        p_value = "" if pair is None or strategy == "none" else f"{pair['mcnemar_p']:.2g}"
        before = f"{previous[strategy]:.1f} %" if strategy in previous else "n/a"
        separation = "n/a" if median is None else f"{median:.2f} m"
        lines.append(
            f"| {strategy} | {_rate(per, 'collision')} | {before} | "
            f"{_rate(per, 'reached_goal')} | {separation} | {p_value} |"
        )
    return [*lines, ""]


def main() -> int:
    out: list[str] = []
    for name, path in CAMPAIGNS.items():
        if not path.is_file():
            print(f"{path}: no summary (run the campaign first)", file=sys.stderr)
            return 2
        out += table(name, json.loads(path.read_text(encoding="utf-8")))
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
