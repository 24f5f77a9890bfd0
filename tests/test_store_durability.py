"""DemoStore durability: SIGKILLed writers, concurrent writers with a reader, damaged files and their repair.

The trials are those of benchmarks/store_durability.py (mt3.data.durability), shortened; the full
runs are marked slow.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mt3.cli import app
from mt3.data import DemoStore
from mt3.data.durability import (DAMAGE_KINDS, audit, build_trial_store, concurrent_trial, corruption_trials, damage,
                                 kill_trials, trial_demo, trial_embedding)
from mt3.data.integrity import SEALS_DIR, crc32_file, manifest_files, read_manifest, read_seal
from mt3.data.repair import repair_store
from mt3.data.store import table_dir
from mt3.errors import StoreError


def committed_ids(commits: list[list[str]], batch: int = 4) -> dict[str, tuple[str, int]]:
    return {demo_id: ("base", b * batch + i) for b, ids in enumerate(commits) for i, demo_id in enumerate(ids)}


def newest_data_file(path):
    tdir = table_dir(path)
    manifests = manifest_files(tdir)
    return tdir / "data" / max(read_manifest(manifests[max(manifests)]), key=lambda f: f.id).files[0].path


def oneline(text: str) -> str:
    return text.replace("\n", "")


def test_killed_writers_lose_no_committed_demo(tmp_path):
    r = kill_trials(tmp_path, 3, np.random.default_rng(0))
    assert r["lost"] == 0 and r["corrupt"] == 0, r
    assert r["half_batches"] == 0 and r["duplicates"] == 0, r
    assert r["committed"] > 0 and r["killed_in_add_many"] >= 1, r  # ~3 in 4 kills land inside add_many
    assert r["rows"] >= r["committed"] and r["read"] >= r["rows"], r  # the final audit read every row back


def test_two_writers_and_a_reader_lose_and_corrupt_nothing(tmp_path):
    r = concurrent_trial(tmp_path, np.random.default_rng(1), writers=2, batches=6)
    assert r["exit_codes"] == [0, 0], r
    assert r["committed"] == r["expected"] == 48 and r["rows"] == 49, r  # + the seed demo
    assert r["lost"] == 0 and r["corrupt"] == 0, r
    assert r["half_batches"] == 0 and r["duplicates"] == 0 and r["reader_reads"] > 0, r


def test_every_damage_kind_is_detected_by_name_and_repaired(tmp_path):
    results = corruption_trials(tmp_path, np.random.default_rng(2), repeats=2)
    for kind in DAMAGE_KINDS:
        r = results[kind]
        assert r["silent"] == 0 and r["unnamed"] == 0, (kind, r["problems"])
        assert r["detected"] + r["harmless"] == r["cases"], kind
        assert r["repaired"] == r["cases"] and r["lost"] == 0 and r["corrupt_after"] == 0, (kind, r["problems"])
    assert results["truncate data"]["detected"] == results["flip data"]["detected"] == 2  # sealed: never harmless


def test_flipped_byte_reads_back_wrong_without_the_seals(tmp_path):
    """Why seals exist: LanceDB reads a flipped payload byte back silently."""
    path = tmp_path / "s"
    commits = build_trial_store(path, batches=2)
    target = newest_data_file(path)
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0x5A
    target.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="CRC32"):
        DemoStore(path, create=False).list()
    (path / SEALS_DIR / target.name).unlink()
    r = audit(path, committed_ids(commits))
    assert r["corrupt"] + r["lost"] > 0  # no seal: nothing notices the damage until the data is wrong


def test_truncated_newest_fragment_names_the_file_and_cli_repair_restores(tmp_path):
    path = tmp_path / "s"
    commits = build_trial_store(path, batches=3)
    target = newest_data_file(path)
    target.write_bytes(target.read_bytes()[:1000])
    with pytest.raises(StoreError) as info:
        DemoStore(path, create=False)  # sizes are checked on open
    message = str(info.value)
    assert target.name in message and "truncated" in message and f"mt3 demos repair --store {path}" in message

    result = CliRunner().invoke(app, ["demos", "repair", "--store", str(path)])
    assert result.exit_code == 0, result.output
    assert "restored version 3 of 4" in result.output and target.name in result.output
    quarantined = list((path / "quarantine").rglob(target.name))
    assert len(quarantined) == 2 and not target.exists()  # the data file and its seal, moved, not deleted
    survivors = committed_ids(commits[:2])
    r = audit(path, survivors)
    assert r["rows"] == 8 and r["lost"] == 0 and r["corrupt"] == 0 and r["read"] == 8
    store = DemoStore(path, create=False)
    assert not set(commits[2]) & set(store.list())
    new_id = store.add(trial_demo("after", 0), embedding=trial_embedding("after", 0))  # writable again
    assert new_id in DemoStore(path, create=False)
    again = CliRunner().invoke(app, ["demos", "repair", "--store", str(path)])
    assert again.exit_code == 0 and "nothing to repair" in again.output


def test_damaged_older_fragment_keeps_every_intact_demo(tmp_path):
    """The first commit's file is damaged: repair goes back to the empty version and re-adds the rest."""
    path = tmp_path / "s"
    commits = build_trial_store(path, batches=4)
    tdir = table_dir(path)
    first = tdir / "data" / read_manifest(manifest_files(tdir)[2])[0].files[0].path
    data = bytearray(first.read_bytes())
    data[100] ^= 1
    first.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=first.name):
        DemoStore(path, create=False).get(commits[0][0])
    report = repair_store(path)
    assert report.restored_version == 1 and report.latest_version == 5
    assert report.salvaged == 12 and report.lost == 4 and report.rows == 12
    survivors = {demo_id: key for demo_id, key in committed_ids(commits).items() if demo_id not in commits[0]}
    r = audit(path, survivors)
    assert r["lost"] == 0 and r["corrupt"] == 0 and r["read"] == 12
    assert sorted(DemoStore(path, create=False).list()) == sorted(i for ids in commits[1:] for i in ids)


@pytest.mark.parametrize("how", ["truncate", "garbage"])
def test_damaged_newest_manifest_is_named_and_quarantined(tmp_path, how):
    path = tmp_path / "s"
    commits = build_trial_store(path, batches=3)
    manifests = manifest_files(table_dir(path))
    newest = manifests[max(manifests)]
    raw = newest.read_bytes()
    newest.write_bytes(raw[: len(raw) // 2] if how == "truncate" else raw[:40] + bytes(200) + raw[240:])
    with pytest.raises(StoreError) as info:
        DemoStore(path, create=False)
    assert newest.name in str(info.value) and "mt3 demos repair" in str(info.value)
    report = repair_store(path)
    assert report.restored_version is None and report.version == 3 and report.rows == 8
    assert [p.name for p in report.quarantined] == [newest.name] and not newest.exists()
    r = audit(path, committed_ids(commits[:2]))
    assert r["lost"] == 0 and r["corrupt"] == 0 and r["read"] == 8


def test_unreadable_store_manifest_is_rewritten_from_the_table(tmp_path):
    path = tmp_path / "s"
    commits = build_trial_store(path, batches=2)
    (path / "mt3_store.json").write_text("{not json")
    with pytest.raises(StoreError, match="mt3 demos repair"):
        DemoStore(path, create=False)
    report = repair_store(path)
    assert report.repaired and report.restored_version is None
    assert json.loads((path / "mt3_store.json").read_text())["schema_version"] == 1
    assert audit(path, committed_ids(commits))["read"] == 8


def test_repair_fails_clearly_when_no_version_is_intact(tmp_path):
    path = tmp_path / "s"
    build_trial_store(path, batches=1)
    manifests = manifest_files(table_dir(path))
    for manifest in manifests.values():
        manifest.write_bytes(b"garbage")
    with pytest.raises(StoreError, match="every table manifest is damaged"):
        repair_store(path)
    assert manifest_files(table_dir(path)) == manifests and not (path / "quarantine").exists()  # nothing moved
    result = CliRunner().invoke(app, ["demos", "repair", "--store", str(path)])
    assert result.exit_code == 2 and "backup" in oneline(result.output)
    missing = CliRunner().invoke(app, ["demos", "repair", "--store", str(tmp_path / "none")])
    assert missing.exit_code == 2 and "not a DemoStore" in oneline(missing.output)


def test_seals_match_the_files_and_compaction_prunes_them(tmp_path):
    path = tmp_path / "s"
    build_trial_store(path, batches=3)
    tdir = table_dir(path)
    files = [f for frag in read_manifest(manifest_files(tdir)[4]) for f in frag.files]
    assert len(files) == 3
    for f in files:
        assert read_seal(path / SEALS_DIR, f.path) == (crc32_file(tdir / "data" / f.path), f.size)
    DemoStore(path, create=False).compact()
    live = {f.path for frag in read_manifest(max(manifest_files(tdir).items())[1]) for f in frag.files}
    assert {p.name for p in (path / SEALS_DIR).iterdir()} == live and len(live) == 1
    assert repair_store(path).repaired is False  # an intact store: nothing moved, nothing restored


@pytest.mark.slow
def test_fifty_kill_trials(tmp_path):
    r = kill_trials(tmp_path, 50, np.random.default_rng(10))
    assert r["lost"] == 0 and r["corrupt"] == 0 and r["half_batches"] == 0 and r["duplicates"] == 0, r["problems"]
    assert r["killed_in_add_many"] >= 25


@pytest.mark.slow
def test_four_writers_and_a_reader(tmp_path):
    r = concurrent_trial(tmp_path, np.random.default_rng(11), writers=4, batches=30)
    assert r["committed"] == r["expected"] and r["lost"] == 0 and r["corrupt"] == 0, r["problems"]


@pytest.mark.slow
def test_many_damaged_copies(tmp_path):
    for kind, r in corruption_trials(tmp_path, np.random.default_rng(12), repeats=10).items():
        assert r["silent"] == r["unnamed"] == r["lost"] == r["corrupt_after"] == 0, (kind, r["problems"])
        assert r["repaired"] == r["cases"]
