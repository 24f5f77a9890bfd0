"""The episode journal of a benchmark run: `runs/<name>/episodes.jsonl`, one JSON episode record per
line, appended and flushed to disk as each episode finishes, so a killed run loses at most the
episodes that were still running and `mt3 bench --resume` goes on from the rest.

An episode is identified by its key (method, task id, rollout index, fault). A kill mid-write leaves a torn
last line; reading drops it (and cuts the file back to the last whole record, so appends stay
line-aligned). A malformed line anywhere else is corruption: `JournalError`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from mt3.config import json_default
from mt3.errors import JournalError

EpisodeKey = tuple[str, str, int, str]  # (method, task id, rollout index, fault or "")


def episode_key(record: dict[str, Any]) -> EpisodeKey:
    """The (method, task, rollout, fault) key of an episode record ("" for a clean episode)."""
    return str(record["method"]), str(record["task"]), int(record["rollout"]), str(record.get("fault") or "")


def plain_record(record: dict[str, Any]) -> dict[str, Any]:
    """The record as it reads back from the journal (numpy values to numbers and lists, tuples to lists):
    a run's results are the same whether its records were resumed or just computed."""
    return json.loads(json.dumps(record, default=json_default))


class EpisodeJournal:
    """Append-only JSONL file of episode records at `path` (created on the first append)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def read(self) -> list[dict[str, Any]]:
        """Every whole record, in file order, the first of each key only. Bytes after the last newline
        are a torn write: they are dropped and cut off the file."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        records, seen = [], set()
        for i, line in enumerate(data[:end].split(b"\n")[:-1]):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
                key = episode_key(record)
            except (ValueError, KeyError, TypeError) as exc:
                raise JournalError(f"{self.path}: line {i + 1} is not an episode record ({exc}); delete that "
                                   "line (its episode reruns) or rerun without --resume") from exc
            if key not in seen:
                seen.add(key)
                records.append(record)
        if end < len(data):
            with self.path.open("r+b") as f:
                f.truncate(end)
        return records

    def append(self, record: dict[str, Any]) -> None:
        """Write one record as a line and force it to disk."""
        line = json.dumps(record, default=json_default)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())

    def clear(self) -> None:
        """Remove the journal (a fresh run)."""
        self.path.unlink(missing_ok=True)
