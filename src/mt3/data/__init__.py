"""mt3.data: the `Demo` record, the LanceDB-backed `DemoStore`, and .npz import/export."""
from mt3.data.demo import Demo
from mt3.data.io import export_demos, import_demos, load_demo_npz, save_demo_npz
from mt3.data.store import DemoStore

__all__ = ["Demo", "DemoStore", "export_demos", "import_demos", "load_demo_npz", "save_demo_npz"]
