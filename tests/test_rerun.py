"""Rerun recordings: `mt3 bench --record-rerun N` and `mt3 explain --rerun`, read back with rerun's own reader."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mt3.eval.runner import BenchConfig, run_bench

ENTITIES = {"/camera", "/camera/rgb", "/camera/target_mask", "/clouds/live", "/clouds/demo", "/clouds/demo_aligned",
            "/alignment", "/trajectory/transferred", "/trajectory/planned", "/trajectory/executed", "/outcome"}


def entities(path) -> dict[str, list]:
    """{entity path: its chunks' record batches} of an .rrd file, via rerun.chunk.RrdReader."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def _column(batches, suffix: str):
    for batch in batches:
        for name in batch.schema.names:
            if name.endswith(suffix):
                return batch.column(name).to_pylist()
    raise AssertionError(f"no column ending in {suffix!r} in {[b.schema.names for b in batches]}")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    config = BenchConfig(name="rr", skills=("open drawer",), indices=(0,), rollouts=2, out=str(tmp_path_factory.mktemp("rr")),
                         seed=0, record_rerun=1, workers=1)
    run_dir = run_bench(config)
    return run_dir, json.loads((run_dir / "results.json").read_text())["episodes"]


def test_the_bench_records_each_methods_first_episodes_with_every_entity(recorded):
    run_dir, episodes = recorded
    files = sorted((run_dir / "rerun").glob("*.rrd"))
    assert len(files) == 1 and files[0].name.startswith("mt3-0000-open_drawer")   # N = 1 of the 2 episodes
    found = entities(files[0])
    assert ENTITIES <= set(found), sorted(found)
    outcome = json.loads(_column(found["/outcome"], ":text")[0][0])
    assert outcome["success"] == episodes[0]["success"] and outcome["task"] == episodes[0]["task"]
    executed = np.asarray(_column(found["/trajectory/executed"], ":strips")[0][0])
    transferred = np.asarray(_column(found["/trajectory/transferred"], ":strips")[0][0])
    assert executed.shape[1] == 3 and len(executed) > 50
    # The replay followed the transferred demo: its end lies within 3 cm of the transferred end.
    assert np.linalg.norm(executed[-1] - transferred[-1]) < 0.03


def test_explain_runs_the_episode_again_and_records_it(recorded):
    from mt3.eval.explain import rerun_recording

    run_dir, episodes = recorded
    path, same = rerun_recording(run_dir, 1)
    assert same and path.exists() and ENTITIES <= set(entities(path))
