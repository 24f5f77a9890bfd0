"""The benchmark's execution: results do not depend on the workers that ran the episodes or on the
episodes a process ran before; a killed run resumes without repeating or losing an episode."""
from __future__ import annotations

import json
import operator
import shutil

import pytest

from mt3.data.store import DemoStore
from mt3.errors import JournalError
from mt3.eval import runner
from mt3.eval.journal import EpisodeJournal, episode_key
from mt3.eval.parallel import executor
from mt3.eval.runner import BenchConfig, run_bench

SKILLS = ("pick up mug", "open drawer")   # 2 tasks x 2 rollouts = 4 episodes, 2 demos


def _config(out, **overrides) -> BenchConfig:
    return BenchConfig(**{"name": "run", "skills": SKILLS, "n_instances": 1, "rollouts": 2, "seed": 0,
                          "out": str(out), **overrides})


def _episodes(run_dir) -> list[dict]:
    return json.loads((run_dir / "results.json").read_text())["episodes"]


def _outcome(record: dict, store: DemoStore) -> dict:
    """What an episode decided and how it ended: no wall times, and retrieved demos by their task and
    demo index (store ids are random per recording)."""
    def demo(demo_id):
        meta = store.get(demo_id).metadata
        return meta["task"], meta["seed"]

    plan = None if record["plan"] is None else {k: v for k, v in record["plan"].items() if k != "timings"}
    if plan is not None:
        plan["demo_id"] = demo(plan["demo_id"])
        plan["topk"] = [(demo(i), score) for i, score in plan["topk"]]
    return {**{k: v for k, v in record.items() if k not in ("timings", "plan")}, "plan": plan}


def _assert_same(a, b, where="episode"):
    """Equal, floats to 1e-9 (numpy's SIMD sums may round differently in another process)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, sorted(set(a) ^ set(b)))
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, abs=1e-9, nan_ok=True), where
    else:
        assert a == b, (where, a, b)


def _assert_same_results(run_a, run_b):
    store_a, store_b = DemoStore(run_a / "store", create=False), DemoStore(run_b / "store", create=False)
    a, b = _episodes(run_a), _episodes(run_b)
    assert [episode_key(r) for r in a] == [episode_key(r) for r in b]
    for ra, rb in zip(a, b):
        _assert_same(_outcome(ra, store_a), _outcome(rb, store_b), "/".join(map(str, episode_key(ra))))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """One in-process run of the 4 episodes."""
    return run_bench(_config(tmp_path_factory.mktemp("whole")))


def test_a_run_journals_every_episode_once(uninterrupted):
    records = EpisodeJournal(uninterrupted / "episodes.jsonl").read()
    assert sorted(episode_key(r) for r in records) == sorted(episode_key(r) for r in _episodes(uninterrupted))
    assert len(records) == 4 and (uninterrupted / "demos.json").exists() and (uninterrupted / "run.json").exists()
    execution = json.loads((uninterrupted / "results.json").read_text())["config"]["execution"]
    assert execution["backend"] == "in-process" and execution["workers"] == 1


def test_a_killed_run_resumes_without_repeating_or_losing_an_episode(uninterrupted, tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    shutil.copytree(uninterrupted, run_dir)
    journal = run_dir / "episodes.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text(lines[0] + lines[1] + lines[2][:40])   # killed while writing the third episode
    (run_dir / "results.json").unlink()
    ids = sorted(DemoStore(run_dir / "store", create=False).list())
    calls = {"episodes": [], "demos": 0}
    episode_job, demo_job = runner._episode_job, runner._demo_job

    def count_episode(*args):
        calls["episodes"].append((args[3], args[5], args[6], args[7] or ""))   # method, task, rollout, fault
        return episode_job(*args)

    def count_demo(*args):
        calls["demos"] += 1
        return demo_job(*args)

    monkeypatch.setattr(runner, "_episode_job", count_episode)
    monkeypatch.setattr(runner, "_demo_job", count_demo)
    run_bench(_config(tmp_path, resume=True))
    lost = [tuple(episode_key(json.loads(line))) for line in lines[2:]]
    assert calls["episodes"] == lost and calls["demos"] == 0          # only what the kill lost ran
    assert sorted(DemoStore(run_dir / "store", create=False).list()) == ids   # the demos were kept
    keys = [episode_key(r) for r in EpisodeJournal(journal).read()]
    assert len(keys) == len(set(keys)) == 4 and journal.read_text().count("\n") == 4
    _assert_same_results(uninterrupted, run_dir)


def test_a_partial_journal_is_a_shuffled_sample_and_reports(uninterrupted, tmp_path):
    """Episodes run in a fixed shuffled order (not task by task), and `mt3 report` writes a partial run's
    report from its journal, saying how much of the run it covers."""
    from mt3.eval.runner import report_journal

    order = [episode_key(r) for r in EpisodeJournal(uninterrupted / "episodes.jsonl").read()]
    assert sorted(order) == sorted(episode_key(r) for r in _episodes(uninterrupted))
    assert order != [episode_key(r) for r in _episodes(uninterrupted)]   # not the report's task order
    run_dir = tmp_path / "run"
    shutil.copytree(uninterrupted, run_dir)
    journal = run_dir / "episodes.jsonl"
    journal.write_text("".join(journal.read_text().splitlines(keepends=True)[:3]))
    text = report_journal(run_dir).read_text()
    assert "Partial run: 3 of 4 episodes" in text and "Episodes: 3." in text
    whole = tmp_path / "whole"
    shutil.copytree(uninterrupted, whole)
    assert "Partial run" not in report_journal(whole).read_text()    # a finished run is not partial
    assert [episode_key(r) for r in _episodes(whole)] == [episode_key(r) for r in _episodes(uninterrupted)]


def test_resuming_with_other_settings_is_refused(uninterrupted, tmp_path):
    shutil.copytree(uninterrupted, tmp_path / "run")
    with pytest.raises(JournalError, match="rollouts"):
        run_bench(_config(tmp_path, rollouts=1, resume=True))


def test_ray_runs_every_job_on_its_workers_and_shuts_down():
    import ray

    with executor(workers=2) as ex:
        assert ex.backend == "ray" and ray.is_initialized()
        results = dict(ex.map(operator.mul, [(i, i) for i in range(6)]))
        assert results == {i: i * i for i in range(6)}
        assert 1 <= len(ex.memory_mb) <= 2 and all(m["peak_rss"] > 0 for m in ex.memory_mb.values())
    assert not ray.is_initialized()


def test_the_default_workers_keep_a_small_run_in_process(monkeypatch):
    from mt3.eval import parallel

    assert _config("runs").n_jobs() == 2 + 4      # 2 demos, 2 tasks x 2 rollouts
    monkeypatch.setattr(parallel.os, "cpu_count", lambda: 8)
    monkeypatch.setattr(parallel.os, "sysconf", lambda name: {"SC_PAGE_SIZE": 4096, "SC_PHYS_PAGES": 3 * 2**20}[name])
    assert parallel.default_workers(6) == 1        # 12 GiB, 8 cores
    assert parallel.default_workers(30) == 2
    assert parallel.default_workers() == 6          # memory-bound: 2 GiB per worker


def test_a_jobs_garbage_cycles_are_collected_and_the_rest_frozen_until_the_run_ends():
    import gc
    import weakref

    class Node:
        pass

    def job(_):
        a, b = Node(), Node()
        a.other, b.other = b, a                  # a cycle: only the collector frees it
        return weakref.ref(a)

    with executor(workers=1) as ex:
        runs = ex.map(job, [(0,), (1,)])
        _, first = next(runs)
        assert first() is None                   # collected right after its job
        assert gc.get_freeze_count() > 0         # what survived is not walked again by the next job's collection
        list(runs)
    assert gc.get_freeze_count() == 0            # the process collects as usual after the run


def test_one_worker_runs_in_process_without_ray():
    with executor(workers=1) as ex:
        assert ex.backend == "in-process"
        assert list(ex.map(operator.add, [(1, 2), (3, 4)])) == [(0, 3), (1, 7)]


@pytest.mark.slow  # on Python 3.12 a Ray worker crashed in it once (WorkerCrashedError, cause not found yet)
@pytest.mark.timeout(300)
def test_two_ray_workers_give_the_results_of_one(uninterrupted, tmp_path):
    """About 30 s on 2 cores: Ray's start, and each worker building its policy."""
    run_dir = run_bench(_config(tmp_path, workers=2))
    _assert_same_results(uninterrupted, run_dir)
    execution = json.loads((run_dir / "results.json").read_text())["config"]["execution"]
    assert execution["backend"] == "ray" and 1 <= len(execution["worker_memory_mb"]) <= 2
    assert len(DemoStore(run_dir / "store", create=False)) == 2
