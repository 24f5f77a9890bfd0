"""DemoStore on real LanceDB: round trips, search, remove, versions, corruption, concurrency, crashes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mt3.data import DemoStore, export_demos, import_demos
from mt3.data.synthetic import synthetic_demo
from mt3.errors import DemoNotFound, StoreError, StoreVersionError

WORKER = Path(__file__).with_name("store_worker.py")


class CentroidEncoder:
    """A real (tiny) geometry encoder: unit vector of [centroid, extent, 1] of the cloud."""

    name = "centroid-v1"
    dim = 7

    def encode(self, points_world: np.ndarray) -> np.ndarray:
        p = np.asarray(points_world, dtype=np.float64)
        v = np.concatenate([p.mean(0), p.max(0) - p.min(0), [1.0]])
        return (v / np.linalg.norm(v)).astype(np.float32)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float32)
    return v / np.linalg.norm(v)


def run_worker(path: Path, tag: str, n: int, size: int = 48, auto_compact_every: int = 64) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(WORKER), str(path), tag, str(n), str(size), str(auto_compact_every)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture()
def store(tmp_path) -> DemoStore:
    return DemoStore(tmp_path / "store")


def test_round_trip_png_is_lossless_and_depth_within_half_mm(tmp_path):
    store = DemoStore(tmp_path / "png", rgb_format="png")
    demo = synthetic_demo(0, height=60, width=80, n=25)
    back = store.get(store.add(demo))
    np.testing.assert_array_equal(back.rgb, demo.rgb)
    np.testing.assert_array_equal(back.mask, demo.mask)
    assert np.abs(back.depth - demo.depth).max() <= 0.0005 + 1e-6
    assert back.allclose(demo, depth_atol=0.0005)
    np.testing.assert_array_equal(back.T_world_ee, demo.T_world_ee)
    np.testing.assert_array_equal(back.sim_state, demo.sim_state)
    assert back.metadata == demo.metadata and back.description == demo.description


def test_round_trip_jpeg_is_close_and_everything_else_exact(store):
    demo = synthetic_demo(1, height=120, width=160, n=10, with_sim_state=False)
    back = store.get(store.add(demo))
    assert np.abs(back.rgb.astype(int) - demo.rgb.astype(int)).mean() < 4.0
    assert back.sim_state is None
    assert back.allclose(demo, depth_atol=0.0005, rgb_atol=255)
    np.testing.assert_array_equal(back.timestamps, demo.timestamps)


def test_points_are_the_downsampled_object_cloud(store):
    demo = synthetic_demo(2)
    demo_id = store.add(demo)
    np.testing.assert_allclose(store.points(demo_id), demo.points_world(store.voxel_size), atol=1e-6)
    assert store.points(demo_id).dtype == np.float32


def test_search_returns_nearest_with_skill_filter(store):
    rng = np.random.default_rng(3)
    dirs = {"a": unit([1, 0, 0, 0]), "b": unit([0, 1, 0, 0]), "c": unit([0.7, 0.7, 0, 0])}
    ids = {}
    for name, skill in [("a", "pick up mug"), ("b", "pick up mug"), ("c", "open drawer")]:
        ids[name] = store.add(synthetic_demo(rng, skill=skill), embedding=dirs[name] * 3.0, encoder="manual")
    best = store.search(unit([0.72, 0.69, 0, 0]), k=3)
    assert [i for i, _ in best] == [ids["c"], ids["a"], ids["b"]]
    assert best[0][1] == pytest.approx(float(unit([0.72, 0.69, 0, 0]) @ dirs["c"]), abs=1e-5)
    mugs = store.search(unit([0.72, 0.69, 0, 0]), skill="pick up mug", k=5)
    assert [i for i, _ in mugs] == [ids["a"], ids["b"]]
    assert mugs[0][1] >= mugs[1][1]
    assert store.search(unit([1, 0, 0, 0]), skill="press button") == []
    assert store.skills() == ["open drawer", "pick up mug"]
    assert set(store.list("open drawer")) == {ids["c"]} and len(store) == 3
    with pytest.raises(StoreError, match="dim"):
        store.search(np.ones(5), skill="pick up mug")


def test_search_ranks_many_random_embeddings_like_brute_force(store):
    rng = np.random.default_rng(4)
    demo = synthetic_demo(rng)
    emb = rng.normal(size=(60, 16))
    ids = store.add_many([demo] * 60, embeddings=emb)
    q = rng.normal(size=16)
    cos = (emb @ q) / (np.linalg.norm(emb, axis=1) * np.linalg.norm(q))
    expect = [ids[i] for i in np.argsort(-cos)[:7]]
    got = store.search(q, k=7)
    assert [i for i, _ in got] == expect
    np.testing.assert_allclose([s for _, s in got], np.sort(cos)[::-1][:7], atol=1e-5)


def test_encoder_object_computes_embedding_and_reembed_replaces_all(store):
    enc = CentroidEncoder()
    demo = synthetic_demo(5)
    with_enc = store.add(demo, encoder=enc)
    plain = store.add(synthetic_demo(6))
    np.testing.assert_allclose(store.embedding(with_enc), enc.encode(store.points(with_enc)), atol=1e-6)
    assert store.encoder(with_enc) == "centroid-v1" and store.embedding(plain) is None
    assert [i for i, _ in store.search(enc.encode(demo.points_world()))] == [with_enc]

    class Doubled(CentroidEncoder):
        name = "centroid-v2"
        dim = 14

        def encode(self, points_world):
            v = super().encode(points_world)
            return np.concatenate([v, v]) / np.sqrt(2)

    assert store.reembed(Doubled()) == 2
    assert store.encoder(plain) == "centroid-v2" and store.embedding(plain).shape == (14,)
    assert len(store.search(np.ones(14), k=5)) == 2
    with pytest.raises(StoreError, match="reembed"):
        store.search(np.ones(7))
    with pytest.raises(StoreError, match="encoder object"):
        store.add(demo, encoder="centroid-v1")
    with pytest.raises(StoreError, match="dim 3"):
        store.add(demo, embedding=np.ones(3), encoder=enc)
    assert len(store) == 2  # failed adds stored nothing


def test_remove_and_not_found(store):
    keep = store.add(synthetic_demo(7), embedding=[1.0, 0.0])
    gone = store.add(synthetic_demo(8), embedding=[0.9, 0.1])
    store.remove(gone)
    assert gone not in store and keep in store and len(store) == 1
    assert [i for i, _ in store.search([1.0, 0.0])] == [keep]
    for call in (store.get, store.points, store.remove):
        with pytest.raises(DemoNotFound, match=gone):
            call(gone)
    with pytest.raises(DemoNotFound):
        store.get("x' OR id != '")  # filter text is escaped, not executed


def test_reopen_and_second_handle_see_new_rows(tmp_path):
    first = DemoStore(tmp_path / "s")
    assert first.search([1.0, 0.0]) == []
    second = DemoStore(tmp_path / "s", create=False)
    demo_id = second.add(synthetic_demo(9), embedding=[1.0, 0.0])
    assert first.search([1.0, 0.0]) == [(demo_id, pytest.approx(1.0))]  # mirror refreshed on version change
    second.remove(demo_id)
    assert first.search([1.0, 0.0]) == [] and first.list() == []


def test_newer_or_unknown_schema_version_raises(tmp_path):
    path = tmp_path / "s"
    DemoStore(path)
    manifest = json.loads((path / "mt3_store.json").read_text())
    for version in (99, "one", None):
        (path / "mt3_store.json").write_text(json.dumps({**manifest, "schema_version": version}))
        with pytest.raises(StoreVersionError, match="version"):
            DemoStore(path)


def test_not_a_store_and_corrupted_store_raise_store_error(tmp_path):
    with pytest.raises(StoreError, match="create=True"):
        DemoStore(tmp_path / "missing", create=False)
    (tmp_path / "file").write_text("hello")
    with pytest.raises(StoreError, match="is a file"):
        DemoStore(tmp_path / "file")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("x")
    with pytest.raises(StoreError, match="not empty"):
        DemoStore(tmp_path / "busy")
    path = tmp_path / "s"
    DemoStore(path).add(synthetic_demo(10))
    (path / "mt3_store.json").write_text("{not json")
    with pytest.raises(StoreError, match="corrupted") as info:
        DemoStore(path)
    assert str(path) in str(info.value) and not isinstance(info.value, StoreVersionError)


def test_corrupted_lance_files_raise_store_error(tmp_path):
    path = tmp_path / "s"
    demo_id = DemoStore(path).add(synthetic_demo(11))
    data_files = [f for f in (path / "db").rglob("*.lance") if f.is_file()]
    assert data_files
    for f in data_files:
        f.write_bytes(b"\0garbage" * 8)
    with pytest.raises(StoreError) as info:
        DemoStore(path).get(demo_id)
    assert str(path) in str(info.value)
    for f in [f for f in (path / "db").rglob("*.manifest") if f.is_file()]:
        f.write_bytes(b"garbage")
    with pytest.raises(StoreError, match=str(path)):
        len(DemoStore(path))


def test_export_import_round_trip(tmp_path, store):
    ids = [store.add(synthetic_demo(i, skill=s)) for i, s in enumerate(["pick up mug", "open drawer"])]
    paths = export_demos(store, tmp_path / "npz")
    assert sorted(p.stem for p in paths) == sorted(ids)
    other = DemoStore(tmp_path / "other")
    new_ids = import_demos(other, tmp_path / "npz", encoder=CentroidEncoder())
    assert len(other) == 2 and other.skills() == store.skills()
    by_desc = {store.get(i).description: store.get(i) for i in ids}
    for new_id in new_ids:
        back = other.get(new_id)
        assert back.allclose(by_desc[back.description], depth_atol=0.0005, rgb_atol=20)
        assert other.encoder(new_id) == "centroid-v1"


def test_compact_shrinks_files_and_keeps_rows(store):
    ids = [store.add(synthetic_demo(i)) for i in range(6)]
    store.remove(ids[0])
    report = store.compact()
    assert report["files_after"] < report["files_before"] and report["bytes_after"] < report["bytes_before"]
    assert sorted(store.list()) == sorted(ids[1:])
    assert store.get(ids[3]).n == synthetic_demo(3).n


def test_auto_compaction_bounds_fragments_and_keeps_every_row(tmp_path):
    store = DemoStore(tmp_path / "s", auto_compact_every=4)
    ids = [store.add(synthetic_demo(i, height=24, width=32, n=5), embedding=[1.0, float(i)]) for i in range(21)]
    for gone in ids[:3]:
        store.remove(gone)
    stats = store.stats()
    assert stats["rows"] == 18 == len(store) and stats["fragments"] <= 4
    assert sorted(store.list()) == sorted(ids[3:])
    assert store.search([1.0, 20.0], k=1)[0][0] == ids[20]
    assert store.get(ids[10]).metadata["center_xy"] == synthetic_demo(10, height=24, width=32, n=5).metadata["center_xy"]
    unmaintained = DemoStore(tmp_path / "u", auto_compact_every=None)
    for i in range(21):
        unmaintained.add(synthetic_demo(i, height=24, width=32, n=5))
    assert unmaintained.stats()["fragments"] == 21


def test_two_processes_adding_at_once_lose_nothing(tmp_path):
    path = tmp_path / "s"
    DemoStore(path)
    n = 30
    # both also auto-compact every 7 commits, so compactions race the other process's appends
    procs = [run_worker(path, tag, n, auto_compact_every=7) for tag in ("A", "B")]
    outputs = [p.communicate(timeout=120) for p in procs]
    for p, (out, err) in zip(procs, outputs):
        assert p.returncode == 0, err
    reported = [line.split()[2] for out, _ in outputs for line in out.splitlines() if line.startswith("added")]
    store = DemoStore(path, create=False)
    assert len(reported) == 2 * n and len(store) == 2 * n
    assert sorted(store.list()) == sorted(reported)
    tags = sorted((store.get(i).metadata["tag"], store.get(i).metadata["k"]) for i in reported)
    assert tags == sorted((t, k) for t in "AB" for k in range(n))
    assert len(store.search(np.ones(16), k=100)) == 2 * n


def test_killed_writer_leaves_a_readable_store_without_half_demos(tmp_path):
    path = tmp_path / "s"
    DemoStore(path)
    committed, killed_mid_add = [], 0
    # kill 4-14 ms after "begin": early kills land in encoding, later ones inside LanceDB's write/commit
    # (measured here: from ~10 ms on, kills leave orphan data files that no committed version references)
    for round_, delay_s in enumerate(np.linspace(0.004, 0.014, 3)):
        proc = run_worker(path, f"crash{round_}", 0, size=240)
        lines = []
        while sum(line.startswith("added") for line in lines) < 2 or not lines[-1].startswith("begin"):
            lines.append(proc.stdout.readline())
            assert lines[-1], proc.stderr.read()
        time.sleep(float(delay_s))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        rest = proc.stdout.read().splitlines()
        killed_mid_add += not any(line.startswith("added") for line in rest)
        committed += [line.split()[2] for line in lines + rest if line.startswith("added")]
        proc.stdout.close()
        proc.stderr.close()
    assert killed_mid_add >= 1
    store = DemoStore(path, create=False)
    ids = store.list()
    assert set(committed) <= set(ids) and len(ids) <= len(committed) + killed_mid_add
    assert len(store) == len(ids)
    for demo_id in ids:  # every row is a complete, valid demo
        demo = store.get(demo_id)
        assert demo.n == 30 and demo.rgb.shape == (240, 320, 3)
        assert store.points(demo_id).shape[0] > 0 and store.embedding(demo_id).shape == (16,)
    new_id = store.add(synthetic_demo(13))  # and it is still writable
    assert new_id in store


def test_info_reads_a_demos_names_without_its_arrays(tmp_path):
    from mt3.data.synthetic import synthetic_demo

    store = DemoStore(tmp_path / "s")
    demo = synthetic_demo(0, skill="pick up mug")
    demo_id = store.add(demo)
    assert store.info(demo_id) == {"id": demo_id, "skill": "pick up mug", "description": demo.description,
                                   "object_name": demo.object_name}
