"""Export demos as a LeRobotDataset (codebase v3.0) and import them back, written with pyarrow and PyAV.

The `lerobot` package is not a dependency (it needs a newer Python and torch than mt3); the layout
follows LeRobot's v3.0 format so `lerobot.datasets.lerobot_dataset.LeRobotDataset(repo_id, root=DIR)`
loads an export (checked by `benchmarks/lerobot_compat.py`). One demo is one episode:

    meta/info.json                      codebase_version "v3.0", fps, features, path templates, totals
    meta/tasks.parquet                  one row per distinct description: task (index), task_index
    meta/episodes/chunk-000/file-000.parquet
                                        per episode: length, tasks, dataset_from_index/_to_index,
                                        data/ and videos/ chunk and file indices, video from/to timestamps,
                                        stats/<feature>/<stat>, and mt3/K, mt3/T_world_cam (row-major
                                        float64), mt3/skill, mt3/object_name
    meta/stats.json                     min, max, mean, std, count, q01..q99 per feature
    data/chunk-000/file-000.parquet     one row per trajectory sample (all episodes)
    videos/observation.images.head/chunk-CCC/file-FFF.mp4
                                        one H.264 file per episode (file = episode % 1000): the first RGB
                                        frame repeated once per sample, so every row has an image
    meta/mt3/info.json, meta/mt3/episode-EEEEEE.npz
                                        the exact demo (`mt3.data.io.save_demo_npz`): first RGB, float32
                                        depth, mask, K, T_world_cam, T_world_ee, gripper, timestamps,
                                        sim_state, rate, skill, object, metadata. LeRobot ignores meta/mt3/.

Per frame: `observation.state` = [x, y, z, qw, qx, qy, qz, gripper] (float32; EE position in metres
in the world frame, EE orientation as a unit quaternion wxyz with qw >= 0, gripper in [0, 1]);
`action` = the next frame's state (the last frame's action is its own state: hold); `timestamp` =
frame_index / fps (LeRobot decodes video at these times; the demo's own timestamps are kept exactly
in meta/mt3/). Import reads meta/mt3/, so a round trip is exact; only the video (and the float32
state, which import does not read) are lossy views for LeRobot users.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mt3.data.demo import Demo
from mt3.data.io import load_demo_npz, save_demo_npz
from mt3.errors import ConfigError, InvalidDemo, StoreError, StoreVersionError
from mt3.geometry import so3

CODEBASE_VERSION = "v3.0"
MT3_FORMAT = "mt3-lerobot"
MT3_VERSION = 1
IMAGE_KEY = "observation.images.head"
STATE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz", "gripper"]
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
MT3_INFO_PATH = "meta/mt3/info.json"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
VIDEO_CRF = 18  # H.264 quality (0 lossless .. 51); 18 is visually lossless


# ---------------------------------------------------------------------------------------- state
def state_of(demo: Demo) -> np.ndarray:
    """(N, 8) float32 [x, y, z, qw, qx, qy, qz, gripper] of each trajectory sample."""
    q_wxyz = so3.to_quat_wxyz(demo.T_world_ee[:, :3, :3])
    return np.concatenate([demo.T_world_ee[:, :3, 3], q_wxyz, demo.gripper[:, None]], axis=1).astype(np.float32)


def action_of(state: np.ndarray) -> np.ndarray:
    """The next sample's state; the last sample holds its own state."""
    return np.concatenate([state[1:], state[-1:]], axis=0)


# ---------------------------------------------------------------------------------------- export
def export_lerobot(demos: Sequence[Demo], directory: str | os.PathLike, *, source_ids: Sequence[str] | None = None,
                   robot_type: str | None = None, crf: int = VIDEO_CRF) -> Path:
    """Write `demos` as one LeRobotDataset v3.0 at `directory` (missing or empty); returns its path.

    All demos must share one image size and one integer rate (LeRobot has one fps and one shape per
    feature). source_ids: optional store ids, kept in meta/mt3/info.json. Written to a temporary
    folder beside `directory` and moved into place, so a failed export leaves nothing behind.
    """
    directory = Path(directory)
    demos = list(demos)
    if not demos:
        raise ConfigError("no demos to export; record some first (mt3 demos record) or check --skill")
    for i, demo in enumerate(demos):
        if not isinstance(demo, Demo):
            raise InvalidDemo("demo", f"export item {i} is a {type(demo).__name__}, not a mt3.data.Demo")
        demo.validate()
    if source_ids is not None and len(source_ids) != len(demos):
        raise ConfigError(f"got {len(source_ids)} source ids for {len(demos)} demos")
    if not 0 <= int(crf) <= 51:
        raise ConfigError(f"crf must be in 0..51 (H.264 quality, 0 lossless), got {crf}")
    fps = _common_fps(demos)
    hw = _common_image_size(demos)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise StoreError(f"export directory {directory} exists and is not empty; pass a new or empty directory")
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    try:
        _write_dataset(tmp, demos, fps, hw, list(source_ids) if source_ids is not None else None, robot_type, int(crf))
        if directory.exists():
            directory.rmdir()
        os.replace(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def _common_fps(demos: list[Demo]) -> int:
    rates = sorted({d.rate_hz for d in demos})
    if len(rates) > 1:
        raise ConfigError(f"demos have different rates {rates} Hz but a LeRobotDataset has one fps; "
                          "export each rate separately (mt3 demos export --skill ...)")
    rate = rates[0]
    if not float(rate).is_integer():
        raise ConfigError(f"rate_hz {rate} is not a whole number of frames per second, which LeRobot's fps needs")
    return int(rate)


def _common_image_size(demos: list[Demo]) -> tuple[int, int]:
    sizes = sorted({d.image_size for d in demos})
    if len(sizes) > 1:
        raise ConfigError(f"demos have different image sizes (H, W) {sizes} but a LeRobot feature has one shape; "
                          "export each camera's demos separately")
    return sizes[0]


def _write_dataset(root: Path, demos: list[Demo], fps: int, hw: tuple[int, int], source_ids: list[str] | None,
                   robot_type: str | None, crf: int) -> None:
    tasks: dict[str, int] = {}
    for demo in demos:
        tasks.setdefault(demo.description, len(tasks))
    states = [state_of(d) for d in demos]
    lengths = [d.n for d in demos]
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    total = int(starts[-1])
    pix_fmt = "yuv420p" if hw[0] % 2 == 0 and hw[1] % 2 == 0 else "yuv444p"

    columns: dict[str, np.ndarray] = {
        "observation.state": np.concatenate(states),
        "action": np.concatenate([action_of(s) for s in states]),
        "timestamp": np.concatenate([np.arange(n, dtype=np.float64) / fps for n in lengths]).astype(np.float32),
        "frame_index": np.concatenate([np.arange(n, dtype=np.int64) for n in lengths]),
        "episode_index": np.repeat(np.arange(len(demos), dtype=np.int64), lengths),
        "index": np.arange(total, dtype=np.int64),
        "task_index": np.repeat(np.array([tasks[d.description] for d in demos], dtype=np.int64), lengths),
    }
    features = _features(hw, fps, pix_fmt)
    _write_parquet(_frames_table(columns, features), root / DATA_PATH.format(chunk_index=0, file_index=0))

    for e, demo in enumerate(demos):
        path = root / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=e // CHUNKS_SIZE, file_index=e % CHUNKS_SIZE)
        _write_video(path, demo.rgb, demo.n, fps, pix_fmt, crf)

    episode_stats = [_feature_stats({k: v[starts[e]:starts[e + 1]] for k, v in columns.items()}, [demo.rgb],
                                    [demo.n]) for e, demo in enumerate(demos)]
    _write_episodes(root, demos, tasks, starts, fps, episode_stats)
    _write_tasks(root, tasks)
    stats = _feature_stats(columns, [d.rgb for d in demos], lengths)
    _write_json(root / "meta/stats.json", stats)
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": len(demos),
        "total_frames": total, "total_tasks": len(tasks), "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200, "fps": fps, "splits": {"train": f"0:{len(demos)}"}, "data_path": DATA_PATH,
        "video_path": VIDEO_PATH, "features": features,
    }
    _write_json(root / "meta/info.json", info)
    episodes = []
    for e, demo in enumerate(demos):
        name = f"meta/mt3/episode-{e:06d}.npz"
        save_demo_npz(demo, root / name)
        episodes.append({"episode_index": e, "file": name, "source_id": None if source_ids is None else source_ids[e]})
    _write_json(root / MT3_INFO_PATH, {"format": MT3_FORMAT, "version": MT3_VERSION, "state_names": STATE_NAMES,
                                        "episodes": episodes})


def _features(hw: tuple[int, int], fps: int, pix_fmt: str) -> dict[str, Any]:
    vector = {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": list(STATE_NAMES)}
    scalar = {"shape": [1], "names": None}
    return {
        IMAGE_KEY: {"dtype": "video", "shape": [hw[0], hw[1], 3], "names": ["height", "width", "channels"],
                    "info": {"video.height": hw[0], "video.width": hw[1], "video.codec": "h264",
                             "video.pix_fmt": pix_fmt, "video.fps": fps,
                             "video.channels": 3, "has_audio": False, "is_depth_map": False}},
        "observation.state": dict(vector),
        "action": dict(vector, names=list(STATE_NAMES)),
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def _frames_table(columns: dict[str, np.ndarray], features: dict[str, Any]) -> pa.Table:
    arrays, hf = {}, {}
    for key, values in columns.items():
        if values.ndim == 2:
            flat = pa.array(values.reshape(-1), type=pa.float32())
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
            hf[key] = {"feature": {"dtype": "float32", "_type": "Value"}, "length": values.shape[1], "_type": "Sequence"}
        else:
            arrays[key] = pa.array(values)
            hf[key] = {"dtype": features[key]["dtype"], "_type": "Value"}
    table = pa.table(arrays)
    # The Hugging Face `datasets` schema, as datasets' own parquet writer stores it.
    return table.replace_schema_metadata({"huggingface": json.dumps({"info": {"features": hf}})})


def _write_video(path: Path, rgb: np.ndarray, n: int, fps: int, pix_fmt: str, crf: int) -> None:
    import av  # PyAV; imported here so reading a dataset needs no video library

    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), mode="w") as container:
        stream = container.add_stream("libx264", rate=Fraction(fps, 1))
        stream.width, stream.height, stream.pix_fmt = rgb.shape[1], rgb.shape[0], pix_fmt
        stream.time_base = Fraction(1, fps)
        stream.options = {"crf": str(crf), "g": "2"}
        stream.thread_count = 1
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for i in range(n):
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def _stats(values: np.ndarray, axes: tuple[int, ...], keep: tuple[int, ...], count: int) -> dict[str, list]:
    x = values.astype(np.float64)
    out = {"min": x.min(axis=axes), "max": x.max(axis=axes), "mean": x.mean(axis=axes), "std": x.std(axis=axes)}
    out.update({name: np.quantile(x, q, axis=axes) for name, q in QUANTILES.items()})
    result = {k: np.asarray(v).reshape(keep).tolist() for k, v in out.items()}
    result["count"] = [int(count)]
    return result


def _feature_stats(columns: dict[str, np.ndarray], rgbs: list[np.ndarray], counts: list[int]) -> dict[str, dict]:
    """LeRobot's stats: per dimension for vectors, per channel (3, 1, 1) in [0, 1] for the video."""
    stats = {}
    for key, values in columns.items():
        if values.ndim == 2:
            stats[key] = _stats(values, (0,), (values.shape[1],), len(values))
        else:
            stats[key] = _stats(values, (0,), (1,), len(values))
    # Every frame of an episode is its first RGB image, so weighting each image by its frame count gives
    # the statistics of all frames.
    pixels = np.concatenate([rgb.reshape(-1, 3) for rgb in rgbs]) / 255.0
    weights = np.concatenate([np.full(rgb.shape[0] * rgb.shape[1], c) for rgb, c in zip(rgbs, counts)])
    mean = (pixels * weights[:, None]).sum(0) / weights.sum()
    std = np.sqrt(((pixels - mean) ** 2 * weights[:, None]).sum(0) / weights.sum())
    image = {"min": pixels.min(0), "max": pixels.max(0), "mean": mean, "std": std}
    order = np.argsort(pixels, axis=0)
    cum = np.cumsum(weights[order], axis=0) / weights.sum()
    for name, q in QUANTILES.items():
        idx = np.argmax(cum >= q, axis=0)
        image[name] = pixels[order[idx, np.arange(3)], np.arange(3)]
    stats[IMAGE_KEY] = {k: np.asarray(v, dtype=np.float64).reshape(3, 1, 1).tolist() for k, v in image.items()}
    stats[IMAGE_KEY]["count"] = [int(sum(counts))]
    return stats


def _write_episodes(root: Path, demos: list[Demo], tasks: dict[str, int], starts: np.ndarray, fps: int,
                    episode_stats: list[dict]) -> None:
    n = len(demos)
    lengths = [d.n for d in demos]
    cols: dict[str, pa.Array] = {
        "episode_index": pa.array(range(n), pa.int64()),
        "tasks": pa.array([[d.description] for d in demos], pa.list_(pa.string())),
        "length": pa.array(lengths, pa.int64()),
        "data/chunk_index": pa.array([0] * n, pa.int64()),
        "data/file_index": pa.array([0] * n, pa.int64()),
        "dataset_from_index": pa.array(starts[:-1], pa.int64()),
        "dataset_to_index": pa.array(starts[1:], pa.int64()),
        f"videos/{IMAGE_KEY}/chunk_index": pa.array([e // CHUNKS_SIZE for e in range(n)], pa.int64()),
        f"videos/{IMAGE_KEY}/file_index": pa.array([e % CHUNKS_SIZE for e in range(n)], pa.int64()),
        f"videos/{IMAGE_KEY}/from_timestamp": pa.array([0.0] * n, pa.float64()),
        f"videos/{IMAGE_KEY}/to_timestamp": pa.array([length / fps for length in lengths], pa.float64()),
        "meta/episodes/chunk_index": pa.array([0] * n, pa.int64()),
        "meta/episodes/file_index": pa.array([0] * n, pa.int64()),
    }
    for feature, stats in episode_stats[0].items():
        for stat in stats:
            values = [np.asarray(s[feature][stat], dtype=np.float64 if stat != "count" else np.int64).reshape(-1)
                      for s in episode_stats]
            cols[f"stats/{feature}/{stat}"] = pa.array([v.tolist() for v in values],
                                                       pa.list_(pa.int64() if stat == "count" else pa.float64()))
    cols["mt3/K"] = pa.array([d.K.reshape(-1).tolist() for d in demos], pa.list_(pa.float64(), 9))
    cols["mt3/T_world_cam"] = pa.array([d.T_world_cam.reshape(-1).tolist() for d in demos], pa.list_(pa.float64(), 16))
    cols["mt3/skill"] = pa.array([d.skill for d in demos], pa.string())
    cols["mt3/object_name"] = pa.array([d.object_name for d in demos], pa.string())
    _write_parquet(pa.table(cols), root / EPISODES_PATH)


def _write_tasks(root: Path, tasks: dict[str, int]) -> None:
    """meta/tasks.parquet as pandas writes a DataFrame with index 'task' and column 'task_index'."""
    table = pa.table({"task_index": pa.array(list(tasks.values()), pa.int64()),
                      "task": pa.array(list(tasks.keys()), pa.string())})
    pandas_meta = {
        "index_columns": ["task"], "column_indexes": [],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.3",
    }
    _write_parquet(table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)}), root / TASKS_PATH)


def _write_parquet(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, allow_nan=False) + "\n", encoding="utf-8")


# ---------------------------------------------------------------------------------------- import
def read_info(directory: str | os.PathLike) -> dict[str, Any]:
    """meta/info.json of a LeRobotDataset v3.0 at `directory`; StoreError (StoreVersionError) if it is not one."""
    directory = Path(directory)
    if not directory.is_dir():
        raise StoreError(f"{directory} is not a directory; pass the folder of a LeRobot dataset (with meta/info.json)")
    info = _read_json(directory / "meta/info.json", "LeRobot dataset info")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise StoreVersionError(f"{directory} is a LeRobot dataset of codebase_version {version!r}; mt3 reads "
                                f"{CODEBASE_VERSION!r} (convert older ones with LeRobot's v30 conversion script)")
    for key in ("fps", "features", "total_episodes", "total_frames", "data_path"):
        if key not in info:
            raise StoreError(f"{directory}/meta/info.json lacks {key!r}; the dataset is incomplete or corrupt")
    return info


def import_lerobot(directory: str | os.PathLike) -> list[Demo]:
    """The demos of an mt3 LeRobot export at `directory`, in episode order, exactly as exported.

    StoreError when the folder is missing, not LeRobot v3.0 (StoreVersionError), not written by mt3,
    or inconsistent (its frames disagree with the demos); InvalidDemo when a stored demo is invalid.
    """
    directory = Path(directory)
    info = read_info(directory)
    if not (directory / MT3_INFO_PATH).exists():
        raise StoreError(f"{directory} is a LeRobot dataset but not an mt3 export (no {MT3_INFO_PATH}); mt3 demos "
                         "need the depth, mask and camera calibration that only mt3 exports carry")
    sidecar = _read_json(directory / MT3_INFO_PATH, "mt3 export info")
    if sidecar.get("format") != MT3_FORMAT or sidecar.get("version") != MT3_VERSION:
        raise StoreVersionError(f"{directory}/{MT3_INFO_PATH} is format {sidecar.get('format')!r} version "
                                f"{sidecar.get('version')!r}; this mt3 reads {MT3_FORMAT!r} version {MT3_VERSION}")
    entries = sidecar.get("episodes")
    if not isinstance(entries, list) or len(entries) != info["total_episodes"]:
        raise StoreError(f"{directory}/{MT3_INFO_PATH} lists {len(entries) if isinstance(entries, list) else 'no'} "
                         f"episodes but meta/info.json has total_episodes={info['total_episodes']}")
    demos = []
    for e, entry in enumerate(entries):
        name = entry.get("file") if isinstance(entry, dict) else None
        if not isinstance(name, str) or entry.get("episode_index") != e or Path(name).is_absolute() or ".." in Path(name).parts:
            raise StoreError(f"{directory}/{MT3_INFO_PATH}: episode entry {e} is malformed: {entry!r:.200}")
        demos.append(load_demo_npz(directory / name))
    _check_frames(directory, info, demos)
    return demos


def _check_frames(directory: Path, info: dict[str, Any], demos: list[Demo]) -> None:
    """The LeRobot view (episodes table, frames) agrees with the demos read from meta/mt3/."""
    episodes = _read_parquet(directory / EPISODES_PATH, ["episode_index", "length", "dataset_from_index",
                                                         "dataset_to_index"])
    lengths = episodes.column("length").to_pylist()
    if episodes.column("episode_index").to_pylist() != list(range(len(demos))) or lengths != [d.n for d in demos]:
        raise StoreError(f"{directory}/{EPISODES_PATH} lists episode lengths {lengths} but the mt3 demos have "
                         f"{[d.n for d in demos]} samples; the dataset was edited or is corrupt, re-export it")
    starts = np.concatenate([[0], np.cumsum(lengths)]).tolist()
    if episodes.column("dataset_from_index").to_pylist() != starts[:-1] or \
            episodes.column("dataset_to_index").to_pylist() != starts[1:]:
        raise StoreError(f"{directory}/{EPISODES_PATH} has dataset_from_index/dataset_to_index that do not tile "
                         f"the {starts[-1]} frames in episode order; re-export the dataset")
    paths = sorted((directory / "data").glob("*/*.parquet"))
    if not paths:
        raise StoreError(f"{directory}/data has no parquet file; the dataset is incomplete, re-export it")
    frames = pa.concat_tables([_read_parquet(p, ["observation.state", "episode_index", "index"]) for p in paths])
    if frames.num_rows != starts[-1] or frames.num_rows != info["total_frames"]:
        raise StoreError(f"{directory}/data has {frames.num_rows} frames but the episodes list {starts[-1]} and "
                         f"meta/info.json total_frames={info['total_frames']}; re-export the dataset")
    order = np.argsort(np.asarray(frames.column("index").to_pylist()), kind="stable")
    state = np.asarray(frames.column("observation.state").to_pylist(), dtype=np.float32)[order]
    expected = np.concatenate([state_of(d) for d in demos])
    if state.shape != expected.shape or not np.allclose(state, expected, rtol=0.0, atol=1e-6):
        bad = int(np.argmax(np.abs(state - expected).max(axis=1))) if state.shape == expected.shape else 0
        raise StoreError(f"{directory}/data: observation.state of frame {bad} disagrees with the mt3 demo it came "
                         "from; the frames were edited after export, re-export the dataset")


def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise StoreError(f"{path} is missing, so this is not a complete LeRobot dataset ({what})") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StoreError(f"{path} ({what}) cannot be read: {type(exc).__name__}: {exc}") from exc
    if not isinstance(obj, dict):
        raise StoreError(f"{path} ({what}) holds a {type(obj).__name__}, not a JSON object")
    return obj


def _read_parquet(path: Path, columns: list[str]) -> pa.Table:
    try:
        schema = pq.read_schema(path)
        missing = [c for c in columns if c not in schema.names]
        if missing:
            raise StoreError(f"{path} lacks the columns {missing}; the dataset is corrupt, re-export it")
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as exc:
        raise StoreError(f"{path} cannot be read as parquet ({type(exc).__name__}: {exc})") from exc


# ---------------------------------------------------------------------------------------- store glue
def export_store(store: Any, directory: str | os.PathLike, skill: str | None = None) -> Path:
    """Export every demo of a DemoStore (of `skill` if given) as a LeRobotDataset at `directory`."""
    ids = store.list(skill)
    if not ids:
        known = ", ".join(store.skills()) or "none"
        raise ConfigError(f"no demos{f' of skill {skill!r}' if skill else ''} in the store to export "
                          f"(skills in it: {known})")
    return export_lerobot([store.get(i) for i in ids], directory, source_ids=ids)


def read_demos(directory: str | os.PathLike) -> list[Demo]:
    """The demos of an export folder: a LeRobot export (meta/info.json) or `.npz` files (`mt3.data.io`)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise StoreError(f"{directory} is not a directory; pass a folder written by mt3 demos export")
    if (directory / "meta/info.json").exists():
        return import_lerobot(directory)
    paths = sorted(directory.glob("*.npz"))
    if not paths:
        raise StoreError(f"{directory} holds neither a LeRobot dataset (meta/info.json) nor .npz demos")
    return [load_demo_npz(p) for p in paths]
