"""The DemoStore row schema (Arrow) and the Demo <-> row conversion.

One row holds one complete demo: compressed images, the downsampled object cloud (world frame,
float32), the trajectory (float64 (N, 3, 4): the constant [0, 0, 0, 1] row is dropped), gripper,
timestamps, K, T_world_cam, sim_state, metadata JSON and the geometry embedding with its encoder.
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np
import pyarrow as pa

from mt3.data import codec
from mt3.data.demo import Demo
from mt3.errors import InvalidDemo, StoreError

SCHEMA_VERSION = 1
VERSION_KEY = b"mt3_schema_version"

SCHEMA = pa.schema(
    [
        ("id", pa.string()),
        ("skill", pa.string()),
        ("description", pa.string()),
        ("object_name", pa.string()),
        ("encoder", pa.string()),
        ("embedding", pa.list_(pa.float32())),
        ("created_at", pa.string()),
        ("height", pa.int32()),
        ("width", pa.int32()),
        ("n", pa.int32()),
        ("n_points", pa.int32()),
        ("rate_hz", pa.float64()),
        ("rgb", pa.binary()),
        ("depth", pa.binary()),
        ("mask", pa.binary()),
        ("points", pa.binary()),
        ("K", pa.binary()),
        ("T_world_cam", pa.binary()),
        ("T_world_ee", pa.binary()),
        ("gripper", pa.binary()),
        ("timestamps", pa.binary()),
        ("sim_state", pa.binary()),
        ("metadata", pa.string()),
    ],
    metadata={VERSION_KEY: str(SCHEMA_VERSION).encode()},
)
INDEX_COLUMNS = ["id", "skill", "encoder", "embedding"]
DEMO_COLUMNS = [f.name for f in SCHEMA if f.name not in ("encoder", "embedding", "points", "n_points")]


def check_embedding(embedding: Any, what: str = "embedding") -> np.ndarray:
    """Return `embedding` as a finite, non-zero (D,) float32 array; raise StoreError otherwise."""
    arr = np.asarray(embedding, dtype=np.float32)
    if arr.ndim != 1 or arr.shape[0] == 0:
        raise StoreError(f"{what} must be a non-empty (D,) vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.any(arr):
        raise StoreError(f"{what} must be finite and non-zero to compare by cosine")
    return arr


def demo_to_row(demo: Demo, demo_id: str, points_world: np.ndarray, embedding: np.ndarray | None,
                encoder: str | None, rgb_format: str, jpeg_quality: int) -> dict[str, Any]:
    """Encode one validated demo into a row dict matching SCHEMA."""
    return {
        "id": demo_id,
        "skill": demo.skill,
        "description": demo.description,
        "object_name": demo.object_name,
        "encoder": encoder,
        "embedding": None if embedding is None else embedding.tolist(),
        "created_at": str(demo.metadata.get("created_at", "")),
        "height": demo.image_size[0],
        "width": demo.image_size[1],
        "n": demo.n,
        "n_points": int(points_world.shape[0]),
        "rate_hz": demo.rate_hz,
        "rgb": codec.encode_rgb(demo.rgb, rgb_format, jpeg_quality),
        "depth": codec.encode_depth(demo.depth),
        "mask": codec.encode_mask(demo.mask),
        "points": codec.encode_array(points_world, "<f4"),
        "K": codec.encode_array(demo.K, "<f8"),
        "T_world_cam": codec.encode_array(demo.T_world_cam, "<f8"),
        "T_world_ee": codec.encode_array(demo.T_world_ee[:, :3, :], "<f8"),
        "gripper": codec.encode_array(demo.gripper, "<f8"),
        "timestamps": codec.encode_array(demo.timestamps, "<f8"),
        "sim_state": None if demo.sim_state is None else codec.encode_array(demo.sim_state, "<f8"),
        "metadata": json.dumps(demo.metadata, sort_keys=True),
    }


def rows_to_table(rows: list[dict[str, Any]]) -> pa.Table:
    """Arrow table of encoded rows in SCHEMA order."""
    return pa.Table.from_pylist(rows, schema=SCHEMA)


def row_to_demo(row: dict[str, Any]) -> Demo:
    """Decode a row dict (DEMO_COLUMNS) back into a validated Demo; StoreError if the row is corrupted."""
    demo_id = row.get("id")
    try:
        n = int(row["n"])
        T_34 = codec.decode_array(row["T_world_ee"], "<f8", (n, 3, 4), "T_world_ee")
        T_world_ee = np.concatenate([T_34, np.broadcast_to([[[0.0, 0.0, 0.0, 1.0]]], (n, 1, 4))], axis=1)
        sim = row["sim_state"]
        return Demo(
            description=row["description"],
            skill=row["skill"],
            object_name=row["object_name"],
            rgb=codec.decode_rgb(row["rgb"]),
            depth=codec.decode_depth(row["depth"]),
            mask=codec.decode_mask(row["mask"]),
            K=codec.decode_array(row["K"], "<f8", (3, 3), "K"),
            T_world_cam=codec.decode_array(row["T_world_cam"], "<f8", (4, 4), "T_world_cam"),
            T_world_ee=T_world_ee,
            gripper=codec.decode_array(row["gripper"], "<f8", (n,), "gripper"),
            rate_hz=float(row["rate_hz"]),
            timestamps=codec.decode_array(row["timestamps"], "<f8", (n,), "timestamps"),
            sim_state=None if sim is None else codec.decode_array(sim, "<f8", (len(sim) // 8,), "sim_state"),
            metadata=json.loads(row["metadata"]),
        )
    except (InvalidDemo, KeyError, TypeError, ValueError) as exc:
        raise StoreError(f"stored demo {demo_id!r} cannot be decoded ({type(exc).__name__}: {exc}); "
                         "the row is corrupted") from exc
