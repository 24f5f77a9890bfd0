"""Configs built from numpy scalars serialise like ones built from Python numbers."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mt3.config import to_plain


def _cases():
    from mt3.eval.runner import BenchConfig
    from mt3.perception.encoders import VoxelOccupancyConfig
    from mt3.perception.learned import LearnedPoseConfig
    from mt3.perception.models.occupancy import OccupancyConfig
    from mt3.perception.pose import RegistrationConfig
    from mt3.policies.bc.config import BCConfig
    from mt3.robot.workspace import Workspace
    from mt3.sim.perception_data import PerceptionDataConfig
    from mt3.sim.randomization import DomainRandomization
    from mt3.tasks.suite import SuiteConfig

    return [
        (RegistrationConfig, dict(voxel_size=np.float32(0.004), n_yaw_hypotheses=np.int64(12))),
        (LearnedPoseConfig, dict(n_hypotheses=np.int64(2), max_yaw_correction_deg=np.float32(8),
                                 accept_fitness=np.float32(0.8), gicp_max_points=np.int64(1024))),
        (BCConfig, dict(steps=np.int64(10), lr=np.float32(1e-3), start_lo=np.array([0.4, -0.4, 0.1]),
                        start_hi=np.array([0.7, 0.4, 0.9]))),
        (SuiteConfig, dict(seed=np.int64(1), yaw_range_deg=np.float64(30), n_instances=np.int64(3))),
        (BenchConfig, dict(seed=np.int64(2), rollouts=np.int64(1))),
        (OccupancyConfig, dict(extent=np.float32(0.4), embed_dim=np.int64(64))),
        (PerceptionDataConfig, dict(n_per_category=np.int64(2), seed=np.int64(10001))),
        (DomainRandomization, dict(look_jitter_m=np.float32(0.1), distance_m=np.array([0.6, 1.2]))),
        (VoxelOccupancyConfig, dict(pose_cell_m=np.float32(0.05), shape_cells=np.int64(8))),
        (Workspace, dict(lo=np.array([0.1, -0.5, -0.2]), hi=np.array([0.9, 0.5, 0.4]))),
    ]


@pytest.mark.parametrize("index", range(10))
def test_configs_from_numpy_values_serialise(index):
    cls, kwargs = _cases()[index]
    config = cls(**kwargs)
    d = config.to_dict() if hasattr(config, "to_dict") else dataclasses.asdict(config)
    text = json.dumps(d)
    for key, value in kwargs.items():
        assert json.loads(text)[key] == pytest.approx(json.loads(json.dumps(to_plain(value))), rel=1e-6), key


def test_to_plain_keeps_containers():
    assert to_plain((np.float32(1.5), [np.int64(2)], {"a": np.array([1, 2])})) == (1.5, [2], {"a": (1, 2)})
