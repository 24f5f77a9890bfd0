"""The episode journal: records appended line by line survive a kill mid-write; corruption is named."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mt3.errors import JournalError
from mt3.eval.journal import EpisodeJournal, episode_key, plain_record


def _record(task: str, k: int, **extra) -> dict:
    return {"method": "mt3", "task": task, "rollout": k, "success": k % 2 == 0, **extra}


def test_records_round_trip_in_order(tmp_path):
    journal = EpisodeJournal(tmp_path / "run" / "episodes.jsonl")
    assert journal.read() == []
    records = [_record("open drawer/drawer-00", k, T=np.eye(2), n=np.int64(3)) for k in range(3)]
    for r in records:
        journal.append(r)
    back = journal.read()
    assert [episode_key(r) for r in back] == [("mt3", "open drawer/drawer-00", k, "") for k in range(3)]
    assert back == [plain_record(r) for r in records] and back[0]["T"] == [[1.0, 0.0], [0.0, 1.0]]
    assert journal.path.read_text().count("\n") == 3


def test_a_torn_last_line_is_dropped_and_cut_off(tmp_path):
    journal = EpisodeJournal(tmp_path / "episodes.jsonl")
    for k in range(3):
        journal.append(_record("pick up mug/mug-00", k))
    lines = journal.path.read_text().splitlines(keepends=True)
    journal.path.write_text(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])   # killed mid-write
    assert [r["rollout"] for r in journal.read()] == [0, 1]
    assert journal.path.read_text() == lines[0] + lines[1]    # appends go on from a whole line
    journal.append(_record("pick up mug/mug-00", 2))
    assert [r["rollout"] for r in journal.read()] == [0, 1, 2]


def test_the_first_record_of_a_key_wins(tmp_path):
    journal = EpisodeJournal(tmp_path / "episodes.jsonl")
    journal.append(_record("pick up mug/mug-00", 0, success=True))
    journal.append(_record("pick up mug/mug-00", 0, success=False))
    assert [r["success"] for r in journal.read()] == [True]


def test_a_malformed_whole_line_is_corruption(tmp_path):
    journal = EpisodeJournal(tmp_path / "episodes.jsonl")
    journal.append(_record("pick up mug/mug-00", 0))
    with journal.path.open("a") as f:
        f.write("{not json\n")
        f.write(json.dumps({"task": "no method"}) + "\n")
    with pytest.raises(JournalError, match="line 2"):
        journal.read()
