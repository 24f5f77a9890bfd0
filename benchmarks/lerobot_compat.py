"""Load an `mt3 demos export --format lerobot` dataset with LeRobot's own LeRobotDataset and check it.

Run it with a Python that has `lerobot` (0.7.1 here; it cannot share mt3's environment), not mt3's:

    /tmp/lrvenv/bin/python benchmarks/lerobot_compat.py DIR

It imports nothing from mt3: the expected values come from the exact demos the export keeps in
meta/mt3/episode-*.npz. It checks every frame: episode and frame counts, the task text, the state
(EE position and gripper equal the demo's, the wxyz quaternion gives the demo's rotation), the action
(the next frame's state; the last frame holds), the per-episode K and T_world_cam in LeRobot's episode
metadata, the head-camera frame decoded from the video against the demo's first RGB frame (lossy
H.264: reports the error), delta_timestamps windows, and a torch DataLoader batch. Prints a summary
and `LEROBOT_COMPAT OK`; exits 1 with `LEROBOT_COMPAT FAIL: ...` otherwise.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (q / np.linalg.norm(q, axis=-1, keepdims=True)).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def check(condition: bool, message: str) -> None:
    if not condition:
        print(f"LEROBOT_COMPAT FAIL: {message}")
        sys.exit(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="the exported dataset folder")
    parser.add_argument("--repo-id", default="mt3/demos", help="any repo id; nothing is downloaded with root set")
    parser.add_argument("--max-mean-error", type=float, default=8.0, help="mean |decoded - exact| RGB, 0..255")
    args = parser.parse_args()

    import lerobot
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(args.repo_id, root=args.root)
    sidecar = json.loads((args.root / "meta/mt3/info.json").read_text())
    demos = []
    for entry in sidecar["episodes"]:
        with np.load(args.root / entry["file"], allow_pickle=False) as z:
            demos.append({"header": json.loads(str(z["header"])), **{k: z[k] for k in z.files if k != "header"}})

    print(f"lerobot {lerobot.__version__}, torch {torch.__version__}, video backend {ds._video_backend if hasattr(ds, '_video_backend') else '?'}")
    print(f"codebase_version {ds.meta.info.codebase_version}, fps {ds.fps}, episodes {ds.num_episodes}, "
          f"frames {ds.num_frames}, tasks {len(ds.meta.tasks)}")
    check(ds.num_episodes == len(demos), f"{ds.num_episodes} episodes, expected {len(demos)}")
    check(ds.num_frames == sum(len(d["gripper"]) for d in demos), "frame count differs from the demos")
    first = ds[0]
    print("frame 0:", {k: (tuple(v.shape), str(v.dtype).replace("torch.", "")) if hasattr(v, "shape") else repr(v)
                       for k, v in first.items()})

    image_key = "observation.images.head"
    state_err = rot_err = 0.0
    rgb_mean, rgb_max = [], 0.0
    for e, demo in enumerate(demos):
        ep = ds.meta.episodes[e]
        n = len(demo["gripper"])
        check(ep["length"] == n, f"episode {e} length {ep['length']} != {n}")
        check(np.allclose(np.reshape(ep["mt3/K"], (3, 3)), demo["K"], rtol=0, atol=0), f"episode {e}: mt3/K differs")
        check(np.allclose(np.reshape(ep["mt3/T_world_cam"], (4, 4)), demo["T_world_cam"], rtol=0, atol=0),
              f"episode {e}: mt3/T_world_cam differs")
        items = [ds[i] for i in range(ep["dataset_from_index"], ep["dataset_to_index"])]
        state = np.stack([it["observation.state"].numpy() for it in items]).astype(np.float64)
        action = np.stack([it["action"].numpy() for it in items]).astype(np.float64)
        check(all(it["task"] == demo["header"]["description"] for it in items), f"episode {e}: task text differs")
        check([int(it["frame_index"]) for it in items] == list(range(n)), f"episode {e}: frame_index not 0..{n - 1}")
        check(all(int(it["episode_index"]) == e for it in items), f"episode {e}: episode_index differs")
        T = demo["T_world_ee"]
        state_err = max(state_err, np.abs(state[:, :3] - T[:, :3, 3]).max(), np.abs(state[:, 7] - demo["gripper"]).max())
        rot_err = max(rot_err, np.abs(quat_wxyz_to_matrix(state[:, 3:7]) - T[:, :3, :3]).max())
        check(bool((state[:, 3] >= 0).all()), f"episode {e}: quaternion qw < 0")
        check(np.array_equal(action[:-1], state[1:]) and np.array_equal(action[-1], state[-1]),
              f"episode {e}: action is not the next frame's state (last: hold)")
        for it in (items[0], items[-1]):
            decoded = (it[image_key].permute(1, 2, 0).numpy() * 255.0).round()
            err = np.abs(decoded - demo["rgb"].astype(np.float64))
            rgb_mean.append(err.mean())
            rgb_max = max(rgb_max, err.max())
    check(state_err < 1e-5 and rot_err < 1e-5, f"state differs from the demos: position/gripper {state_err:.2e}, rotation {rot_err:.2e}")
    check(max(rgb_mean) <= args.max_mean_error, f"video frames differ from the first RGB frame by {max(rgb_mean):.2f} on average")
    print(f"state vs exact demo: position/gripper max |err| {state_err:.2e}, rotation matrix max |err| {rot_err:.2e} (float32)")
    print(f"video vs exact first RGB frame (0..255): mean |err| {np.mean(rgb_mean):.2f}, max |err| {rgb_max:.0f}")
    check("observation.state" in ds.meta.stats and image_key in ds.meta.stats, "meta/stats.json lacks features")

    fps = ds.fps
    windowed = LeRobotDataset(args.repo_id, root=args.root, delta_timestamps={
        "action": [0.0, 1.0 / fps], image_key: [0.0], "observation.state": [-1.0 / fps, 0.0]})
    item = windowed[1]
    check(tuple(item["action"].shape) == (2, 8) and tuple(item["observation.state"].shape) == (2, 8),
          "delta_timestamps windows have the wrong shapes")
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=4, shuffle=False, num_workers=0)))
    print("DataLoader batch:", {k: tuple(v.shape) for k, v in batch.items() if hasattr(v, "shape")})
    print("LEROBOT_COMPAT OK")


if __name__ == "__main__":
    main()
