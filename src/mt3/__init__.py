"""mt3: Multi-Task Trajectory Transfer (Dreczkowski et al., "Learning a Thousand Tasks in a Day")."""
from __future__ import annotations

import os

# Headless rendering unless the user chose a backend; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

__all__ = ["MT3", "DemoStore", "Demo", "__version__"]


def __getattr__(name: str):
    # Lazy so that `import mt3` stays fast and light (no torch / open3d import).
    if name == "MT3":
        from mt3.api import MT3

        return MT3
    if name == "DemoStore":
        from mt3.data.store import DemoStore

        return DemoStore
    if name == "Demo":
        from mt3.data.demo import Demo

        return Demo
    raise AttributeError(f"module 'mt3' has no attribute {name!r}")
