"""Domain randomisation: camera draws within their ranges, world offsets, the noise models."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError
from mt3.sim.randomization import (DEPTH_MODELS, MASK_MODELS, DomainRandomization, noisy_depth, noisy_mask,
                                   sample_camera, sample_world_offset)


def test_cameras_stay_within_the_ranges_and_look_at_the_task_space():
    dr = DomainRandomization()
    centre = np.array([0.6, 0.0, -0.1])
    for seed in range(50):
        cam = sample_camera(dr, centre, np.random.default_rng(seed))
        eye, target = np.asarray(cam.position_world), np.asarray(cam.target_world)
        d = np.linalg.norm(eye - target)
        elevation = np.degrees(np.arcsin((eye[2] - target[2]) / d))
        azimuth = np.degrees(np.arctan2(-(eye[1] - target[1]), -(eye[0] - target[0])))
        assert 0.5 - 1e-9 <= d <= 1.6 + 1e-9 and 25 - 1e-6 <= elevation <= 80 + 1e-6
        assert -90 - 1e-6 <= azimuth <= 90 + 1e-6 and 45 <= cam.hfov_deg <= 90
        assert (cam.width, cam.height) in dr.resolutions
        assert np.linalg.norm(target[:2] - centre[:2]) <= np.sqrt(2) * dr.look_jitter_m
        optical_axis = cam.T_world_cam()[:3, 2]
        assert np.allclose(optical_axis, (target - eye) / d, atol=1e-6)


def test_world_offsets_are_rigid_4dof_within_range():
    dr = DomainRandomization()
    T = sample_world_offset(dr, np.random.default_rng(0))
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.isclose(T[2, 2], 1.0)
    assert np.all(np.abs(T[:2, 3]) <= 1.0) and dr.table_z_m[0] <= T[2, 3] <= dr.table_z_m[1]


def test_noise_models_do_what_they_say():
    rng = np.random.default_rng(0)
    depth = np.full((40, 40), 1.0, np.float32)
    only = lambda **kw: DomainRandomization(**kw)  # noqa: E731
    assert np.array_equal(noisy_depth(depth, only(depth_models=("clean",)), rng), depth)
    noisy = noisy_depth(depth, only(depth_models=("gaussian",)), rng)
    assert 0.001 < np.std(noisy) < 0.004
    mask = np.zeros((40, 40), bool)
    mask[10:30, 10:30] = True
    changed = {name: noisy_mask(mask, only(mask_models=(name,)), np.random.default_rng(3), 10) for name in MASK_MODELS}
    assert changed["dropout"].sum() <= mask.sum() and not np.any(changed["dropout"] & ~mask)
    assert changed["shift"].sum() <= mask.sum() and not np.array_equal(changed["shift"], mask)
    assert changed["morph"].sum() != mask.sum()
    band = changed["boundary"] ^ mask
    assert band.any() and not band[18:22, 18:22].any()   # only pixels near the edge flip
    assert set(DEPTH_MODELS) >= {"clean", "d415", "d435", "gaussian"}


@pytest.mark.parametrize("kwargs", [dict(distance_m=(1.0, 0.5)), dict(elevation_deg=(0.0, 80.0)),
                                    dict(resolutions=()), dict(depth_models=("laser",)), dict(mask_dropout=1.0)])
def test_bad_ranges_are_config_errors(kwargs):
    with pytest.raises(ConfigError):
        DomainRandomization(**kwargs)
