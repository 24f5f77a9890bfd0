"""Test-wide settings: headless rendering and no network (the MiniLM model ships in its package)."""
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")


import pytest  # noqa: E402


@pytest.fixture(scope="module")
def torch_one_thread():
    """The CI box has 2 shared cores: one torch thread avoids oversubscription in model tests."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


from hypothesis import HealthCheck, settings  # noqa: E402

#: Fuzzing (tests/test_fuzz.py): a bounded, deterministic budget by default; the long one is marked slow.
_FUZZ_CHECKS = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]
settings.register_profile("mt3-fuzz", max_examples=50, deadline=None, derandomize=True, database=None,
                          suppress_health_check=_FUZZ_CHECKS, print_blob=True)
settings.register_profile("mt3-fuzz-long", max_examples=500, deadline=None, suppress_health_check=_FUZZ_CHECKS,
                          print_blob=True)
