"""Export demos to self-contained `.npz` files and import them back (lossless, no pickle).

File layout: arrays `rgb`, `depth`, `mask`, `K`, `T_world_cam`, `T_world_ee`, `gripper`, `timestamps`,
optional `sim_state`, and a JSON string `header` with description, skill, object_name, rate_hz,
metadata and the format version.
"""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mt3.data.demo import Demo
from mt3.errors import StoreError

if TYPE_CHECKING:
    from mt3.data.store import DemoStore

NPZ_FORMAT = "mt3-demo-npz"
NPZ_VERSION = 1
_ARRAYS = ("rgb", "depth", "mask", "K", "T_world_cam", "T_world_ee", "gripper", "timestamps")
_HEADER = ("description", "skill", "object_name", "rate_hz", "metadata")


def save_demo_npz(demo: Demo, path: str | os.PathLike) -> Path:
    """Write `demo` to `path` (".npz" appended if missing) with compression; returns the path."""
    demo.validate()
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    header = {"format": NPZ_FORMAT, "version": NPZ_VERSION, "description": demo.description, "skill": demo.skill,
              "object_name": demo.object_name, "rate_hz": demo.rate_hz, "metadata": demo.metadata}
    arrays: dict[str, Any] = {name: getattr(demo, name) for name in _ARRAYS}
    if demo.sim_state is not None:
        arrays["sim_state"] = demo.sim_state
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez_compressed(tmp, header=np.array(json.dumps(header)), **arrays)
    os.replace(tmp, path)
    return path


def load_demo_npz(path: str | os.PathLike) -> Demo:
    """Read a demo written by `save_demo_npz`; StoreError if the file is not one, InvalidDemo if it is invalid."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            if not isinstance(header, dict) or header.get("format") != NPZ_FORMAT:
                found = header.get("format") if isinstance(header, dict) else type(header).__name__
                raise StoreError(f"{path} is not an mt3 demo file (format {found!r})")
            if header.get("version") != NPZ_VERSION:
                raise StoreError(f"{path} has demo file version {header.get('version')!r}; this mt3 reads {NPZ_VERSION}")
            missing = [key for key in _HEADER if key not in header]
            if missing:
                raise StoreError(f"{path} header lacks {missing}; re-export it with save_demo_npz")
            arrays = {name: data[name] for name in _ARRAYS}
            sim_state = data["sim_state"] if "sim_state" in data.files else None
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise StoreError(f"{path} cannot be read as an mt3 demo file ({type(exc).__name__}: {exc})") from exc
    return Demo(description=header["description"], skill=header["skill"], object_name=header["object_name"],
                rate_hz=header["rate_hz"], sim_state=sim_state, metadata=header["metadata"], **arrays)


def export_demos(store: DemoStore, directory: str | os.PathLike, skill: str | None = None) -> list[Path]:
    """Write every demo (of `skill` if given) to `<directory>/<id>.npz`; returns the paths."""
    directory = Path(directory)
    return [save_demo_npz(store.get(demo_id), directory / f"{demo_id}.npz") for demo_id in store.list(skill)]


def import_demos(store: DemoStore, directory: str | os.PathLike, encoder: Any = None) -> list[str]:
    """Add every `*.npz` demo in `directory` (sorted by name) to `store` in one commit; returns the new ids."""
    paths = sorted(Path(directory).glob("*.npz"))
    return store.add_many([load_demo_npz(p) for p in paths], encoder=encoder)
