"""The campaign folder: manifest, durable rows, torn lines, foreign folders, the lock."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sna.campaign.store import (
    RESULTS_NAME,
    ResultStore,
    identity_for,
    read_rows,
    row_line,
)
from sna.errors import CampaignError

IDENTITY = identity_for("scenario text", 5, 3, ("a", "b"), "params")


def row(index: int, strategy: str, **extra) -> dict:
    return {"index": index, "strategy": strategy, "outcome": "reached_goal", **extra}


def test_rows_are_appended_one_sorted_line_each_and_read_back(tmp_path: Path) -> None:
    with ResultStore(tmp_path, IDENTITY, resume=False) as store:
        store.append(row(1, "b", z=1, a=[1, 2]))
        store.append(row(0, "a"))
        with pytest.raises(CampaignError, match="already in"):
            store.append(row(0, "a"))
        assert [r["index"] for r in store.sorted_rows()] == [0, 1]
    lines = (tmp_path / RESULTS_NAME).read_text().splitlines()
    assert lines[0] == row_line(row(1, "b", z=1, a=[1, 2])).strip()
    assert lines[0].startswith('{"a":[1,2],"index":1,')
    manifest = json.loads((tmp_path / "campaign.json").read_text())
    assert manifest["format"] == "sna-campaign/1" and manifest["strategies"] == ["a", "b"]
    with ResultStore(tmp_path, IDENTITY, resume=True) as store:
        assert store.resumed == 2 and set(store.rows) == {(0, "a"), (1, "b")}


def test_a_torn_last_line_is_set_aside_and_the_rest_kept(tmp_path: Path) -> None:
    with ResultStore(tmp_path, IDENTITY, resume=False) as store:
        store.append(row(0, "a"))
    with (tmp_path / RESULTS_NAME).open("a") as handle:
        handle.write('{"index": 1, "strategy": "a", "outc')
    rows, torn = read_rows(tmp_path / RESULTS_NAME)
    assert set(rows) == {(0, "a")} and torn.startswith(b'{"index": 1')
    with ResultStore(tmp_path, IDENTITY, resume=True) as store:
        assert store.resumed == 1
        store.append(row(1, "a"))
    rows, torn = read_rows(tmp_path / RESULTS_NAME, IDENTITY)
    assert set(rows) == {(0, "a"), (1, "a")} and torn == b""
    assert (tmp_path / "results.jsonl.torn").read_text().startswith('{"index": 1')


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("not json\n", "corrupt result line"),
        ('{"index": 0}\n', "corrupt result line"),
        ('{"index": 9, "strategy": "a"}\n', "is not part of this campaign"),
        ('{"index": 0, "strategy": "z"}\n', "is not part of this campaign"),
        ('{"index": 0, "strategy": "a"}\n', "appears twice"),
    ],
)
def test_a_corrupt_complete_line_refuses_the_folder(tmp_path: Path, line: str, message) -> None:
    with ResultStore(tmp_path, IDENTITY, resume=False) as store:
        store.append(row(0, "a"))
    with (tmp_path / RESULTS_NAME).open("a") as handle:
        handle.write(line)
    before = (tmp_path / RESULTS_NAME).read_bytes()
    with pytest.raises(CampaignError, match=message):
        ResultStore(tmp_path, IDENTITY, resume=True)
    assert (tmp_path / RESULTS_NAME).read_bytes() == before


def test_foreign_and_busy_folders_are_refused(tmp_path: Path) -> None:
    with ResultStore(tmp_path, IDENTITY, resume=False) as store:
        store.append(row(0, "a"))
        with pytest.raises(CampaignError, match="in use by another campaign process"):
            ResultStore(tmp_path, IDENTITY, resume=True)
    other = identity_for("scenario text", 6, 3, ("b", "a"), "params")
    with pytest.raises(CampaignError, match="campaign seed 5 there, 6 here"):
        ResultStore(tmp_path, other, resume=True)
    same_set = identity_for("scenario text", 5, 3, ("b", "a"), "params")
    with ResultStore(tmp_path, same_set, resume=True) as store:  # strategy order is no matter
        assert store.resumed == 1
    (tmp_path / "campaign.json").write_text("{}")
    with pytest.raises(CampaignError, match="not an sna campaign manifest"):
        ResultStore(tmp_path, IDENTITY, resume=True)
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(CampaignError, match="not a folder"):
        ResultStore(afile, IDENTITY, resume=False)


def test_rows_must_be_json(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match="not JSON-able"):
        row_line({"index": 0, "strategy": "a", "x": float("nan")})
