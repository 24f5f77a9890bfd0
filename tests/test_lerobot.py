"""LeRobotDataset v3.0 export and import: an exact round trip, the v3 layout, and the errors of bad input."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mt3.data import DemoStore
from mt3.data import lerobot as lr
from mt3.data.synthetic import synthetic_demo
from mt3.errors import ConfigError, StoreError, StoreVersionError
from mt3.geometry import so3

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demos():
    a = synthetic_demo(0, skill="pick up mug", n=6, height=24, width=32)
    b = synthetic_demo(1, skill="open drawer", n=9, height=24, width=32, with_sim_state=False)
    b.metadata["nested"] = {"seed": 1, "tags": ["x", "y"], "ratio": 0.25}
    b.timestamps = 1.5 + np.cumsum(np.r_[0.0, np.full(8, 1 / 30) + np.linspace(0, 1e-3, 8)])  # jittered clock
    b.validate()
    c = synthetic_demo(2, skill="pick up mug", n=4, height=24, width=32)
    c.description = "grab the mug"
    return [a, b, c]


@pytest.fixture(scope="module")
def exported(demos, tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot") / "dataset"
    lr.export_lerobot(demos, root, source_ids=["id-a", "id-b", "id-c"])
    return root


def test_round_trip_is_exact(demos, exported):
    back = lr.import_lerobot(exported)
    assert len(back) == len(demos)
    for original, restored in zip(demos, back):
        assert original.allclose(restored)  # zero tolerances: every array and text field equal
        for name in ("rgb", "depth", "mask", "K", "T_world_cam", "T_world_ee", "gripper", "timestamps"):
            a, b = getattr(original, name), getattr(restored, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), name
        assert (original.sim_state is None) == (restored.sim_state is None)
        assert restored.metadata == original.metadata and restored.rate_hz == original.rate_hz
    sidecar = json.loads((exported / "meta/mt3/info.json").read_text())
    assert [e["source_id"] for e in sidecar["episodes"]] == ["id-a", "id-b", "id-c"]


def test_layout_follows_lerobot_v3(demos, exported):
    info = json.loads((exported / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 19, 3)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    assert info["splits"] == {"train": "0:3"}
    features = info["features"]
    assert set(features) == {lr.IMAGE_KEY, "observation.state", "action", "timestamp", "frame_index",
                             "episode_index", "index", "task_index"}
    assert features[lr.IMAGE_KEY]["dtype"] == "video" and features[lr.IMAGE_KEY]["shape"] == [24, 32, 3]
    assert features["observation.state"] == {"dtype": "float32", "shape": [8], "names": lr.STATE_NAMES}

    frames = pq.read_table(exported / "data/chunk-000/file-000.parquet").to_pydict()
    assert set(frames) == set(features) - {lr.IMAGE_KEY}
    assert frames["index"] == list(range(19))
    episodes = pq.read_table(exported / "meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert episodes["dataset_from_index"] == [0, 6, 15] and episodes["dataset_to_index"] == [6, 15, 19]
    assert episodes["length"] == [6, 9, 4] and episodes["tasks"] == [[d.description] for d in demos]
    assert episodes[f"videos/{lr.IMAGE_KEY}/file_index"] == [0, 1, 2]
    assert episodes[f"videos/{lr.IMAGE_KEY}/to_timestamp"] == pytest.approx([6 / 30, 9 / 30, 4 / 30])
    np.testing.assert_array_equal(np.reshape(episodes["mt3/K"][1], (3, 3)), demos[1].K)
    np.testing.assert_array_equal(np.reshape(episodes["mt3/T_world_cam"][2], (4, 4)), demos[2].T_world_cam)
    assert episodes["mt3/skill"] == [d.skill for d in demos]
    assert any(k.startswith("stats/observation.state/") for k in episodes)

    tasks = pq.read_table(exported / "meta/tasks.parquet")
    assert tasks.column("task").to_pylist() == [d.description for d in demos]
    assert tasks.column("task_index").to_pylist() == [0, 1, 2]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]  # pandas reads task as the index
    stats = json.loads((exported / "meta/stats.json").read_text())
    assert np.shape(stats[lr.IMAGE_KEY]["mean"]) == (3, 1, 1) and len(stats["action"]["q50"]) == 8

    for e, demo in enumerate(demos):
        rows = slice(episodes["dataset_from_index"][e], episodes["dataset_to_index"][e])
        state = np.asarray(frames["observation.state"][rows], dtype=np.float64)
        action = np.asarray(frames["action"][rows], dtype=np.float64)
        np.testing.assert_allclose(state[:, :3], demo.T_world_ee[:, :3, 3], atol=1e-6)
        np.testing.assert_allclose(so3.from_quat_wxyz(state[:, 3:7]), demo.T_world_ee[:, :3, :3], atol=1e-6)
        np.testing.assert_allclose(state[:, 7], demo.gripper, atol=1e-7)
        np.testing.assert_array_equal(action[:-1], state[1:])
        np.testing.assert_array_equal(action[-1], state[-1])
        assert frames["frame_index"][rows] == list(range(demo.n))
        np.testing.assert_allclose(frames["timestamp"][rows], np.arange(demo.n) / 30, atol=1e-6)


def test_video_holds_the_first_frame_once_per_sample(demos, exported):
    av = pytest.importorskip("av")
    for e, demo in enumerate(demos):
        with av.open(str(exported / f"videos/{lr.IMAGE_KEY}/chunk-000/file-{e:03d}.mp4")) as container:
            frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert len(frames) == demo.n and frames[0].shape == demo.rgb.shape
        assert np.abs(frames[-1].astype(float) - demo.rgb).mean() < 12.0  # lossy H.264 of a noisy test image


def _copy(exported: Path, tmp_path: Path) -> Path:
    root = tmp_path / "copy"
    shutil.copytree(exported, root)
    return root


def _edit_json(path: Path, **changes) -> None:
    obj = json.loads(path.read_text())
    obj.update(changes)
    path.write_text(json.dumps(obj))


def test_bad_datasets_raise_store_errors(exported, tmp_path):
    with pytest.raises(StoreError, match="not a directory"):
        lr.import_lerobot(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(StoreError, match="meta/info.json is missing"):
        lr.import_lerobot(tmp_path / "empty")

    root = _copy(exported, tmp_path)
    (root / "meta/info.json").write_text("{not json")
    with pytest.raises(StoreError, match="cannot be read"):
        lr.import_lerobot(root)
    shutil.rmtree(root)

    root = _copy(exported, tmp_path)
    _edit_json(root / "meta/info.json", codebase_version="v2.1")
    with pytest.raises(StoreVersionError, match="'v2.1'"):
        lr.import_lerobot(root)
    shutil.rmtree(root)

    root = _copy(exported, tmp_path)
    shutil.rmtree(root / "meta/mt3")
    with pytest.raises(StoreError, match="not an mt3 export"):
        lr.import_lerobot(root)
    shutil.rmtree(root)

    root = _copy(exported, tmp_path)
    (root / "meta/mt3/episode-000001.npz").write_bytes(b"truncated")
    with pytest.raises(StoreError, match="episode-000001.npz cannot be read"):
        lr.import_lerobot(root)
    shutil.rmtree(root)

    root = _copy(exported, tmp_path)
    path = root / "data/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    state = np.asarray(table.column("observation.state").to_pylist(), dtype=np.float32)
    state[7, 0] += 0.1
    import pyarrow as pa
    column = pa.FixedSizeListArray.from_arrays(pa.array(state.reshape(-1)), 8)
    pq.write_table(table.set_column(table.schema.get_field_index("observation.state"), "observation.state", column), path)
    with pytest.raises(StoreError, match="frame 7 disagrees"):
        lr.import_lerobot(root)
    shutil.rmtree(root)

    root = _copy(exported, tmp_path)
    (root / "meta/episodes/chunk-000/file-000.parquet").write_bytes(b"PAR1 garbage")
    with pytest.raises(StoreError, match="cannot be read as parquet"):
        lr.import_lerobot(root)


def test_bad_exports_raise_and_leave_nothing(demos, tmp_path, monkeypatch):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x.txt").write_text("keep me")
    with pytest.raises(StoreError, match="not empty"):
        lr.export_lerobot(demos, tmp_path / "full")
    with pytest.raises(ConfigError, match="no demos"):
        lr.export_lerobot([], tmp_path / "none")
    other = synthetic_demo(3, n=5, height=16, width=20)
    with pytest.raises(ConfigError, match="different image sizes"):
        lr.export_lerobot([demos[0], other], tmp_path / "sizes")
    slow = synthetic_demo(4, n=5, height=24, width=32)
    slow.rate_hz = 12.5
    with pytest.raises(ConfigError, match="whole number"):
        lr.export_lerobot([slow], tmp_path / "rate")
    slow.rate_hz = 15.0
    with pytest.raises(ConfigError, match="different rates"):
        lr.export_lerobot([demos[0], slow], tmp_path / "rates")

    def broken(*args, **kwargs):
        raise OSError("disk full")
    monkeypatch.setattr(lr, "_write_video", broken)
    (tmp_path / "out").mkdir()
    with pytest.raises(OSError, match="disk full"):
        lr.export_lerobot(demos, tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full", "out"] and not any((tmp_path / "out").iterdir())


def test_odd_image_size_round_trips(tmp_path):
    demo = synthetic_demo(5, n=3, height=15, width=21)
    lr.export_lerobot([demo], tmp_path / "odd")
    info = json.loads((tmp_path / "odd/meta/info.json").read_text())
    assert info["features"][lr.IMAGE_KEY]["info"]["video.pix_fmt"] == "yuv444p"
    assert lr.import_lerobot(tmp_path / "odd")[0].allclose(demo)


def test_cli_export_and_import(tmp_path):
    from typer.testing import CliRunner

    from mt3.cli import app

    store = DemoStore(tmp_path / "store", rgb_format="png")
    originals = [synthetic_demo(i, n=5, height=24, width=32) for i in range(2)]
    ids = store.add_many(originals)
    runner = CliRunner()

    def said(result) -> str:  # rich wraps long lines
        return " ".join(result.output.split())
    result = runner.invoke(app, ["demos", "export", str(tmp_path / "ds"), "--store", str(tmp_path / "store")])
    assert result.exit_code == 0, result.output
    again = runner.invoke(app, ["demos", "export", str(tmp_path / "ds"), "--store", str(tmp_path / "store")])
    assert again.exit_code == 2 and "is not empty" in said(again)
    bad = runner.invoke(app, ["demos", "export", str(tmp_path / "x"), "--store", str(tmp_path / "store"), "--format", "hdf5"])
    assert bad.exit_code == 2 and "--format must be" in said(bad)
    result = runner.invoke(app, ["demos", "import", str(tmp_path / "ds"), "--store", str(tmp_path / "store2"),
                                 "--rgb-format", "png"])
    assert result.exit_code == 0, result.output
    copy = DemoStore(tmp_path / "store2", create=False)
    back = [copy.get(i) for i in copy.list()]
    assert [d.allclose(store.get(i), depth_atol=5e-4) for d, i in zip(back, ids)] == [True, True]
    missing = runner.invoke(app, ["demos", "import", str(tmp_path / "nowhere"), "--store", str(tmp_path / "store2")])
    assert missing.exit_code == 2 and "is not a directory" in said(missing)


def _lerobot_python() -> str | None:
    candidate = os.environ.get("MT3_LEROBOT_PYTHON", "/tmp/lrvenv/bin/python")
    if not Path(candidate).exists():
        return None
    probe = subprocess.run([candidate, "-c", "import lerobot.datasets.lerobot_dataset"], capture_output=True)
    return candidate if probe.returncode == 0 else None


@pytest.mark.slow
def test_lerobot_loads_the_export(exported):
    """LeRobot's own LeRobotDataset reads the export (needs a Python with lerobot: MT3_LEROBOT_PYTHON)."""
    python = _lerobot_python()
    if python is None:
        pytest.skip("no Python with lerobot: set MT3_LEROBOT_PYTHON (see README, LeRobot datasets)")
    env = dict(os.environ, HF_HUB_OFFLINE="1", PYTHONPATH="")
    result = subprocess.run([python, str(REPO / "benchmarks/lerobot_compat.py"), str(exported)],
                            capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0 and "LEROBOT_COMPAT OK" in result.stdout, result.stdout + result.stderr
