"""The camera drift check: a bumped camera's small error is corrected from the static scene, a large one refused."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import Camera, box_object, components, make_demo, make_observation  # noqa: E402

from mt3.data.store import DemoStore  # noqa: E402
from mt3.errors import CameraMoved, ConfigError  # noqa: E402
from mt3.geometry import se3, so3  # noqa: E402
from mt3.perception.camera_drift import CameraDriftCheck  # noqa: E402
from mt3.perception.rgbd import object_points_world  # noqa: E402
from mt3.policies.mt3 import make_mt3_policy  # noqa: E402

BOX = box_object((0.15, 0.09, 0.04))
#: A static scene: a table with a block and a post that stay put (the workcell), seen by every frame.
STATIC = {"block": (box_object((0.30, 0.08, 0.12)), se3.make_4dof(0.75, 0.20, 0.0, 0.4)),
          "post": (box_object((0.05, 0.05, 0.25)), se3.make_4dof(0.45, -0.22, 0.0, 0.0))}
T_DEMO = se3.make_4dof(0.60, -0.05, 0.0, 0.2)


def bumped(obs, translation_m: float, rotation_deg: float, seed: int = 0):
    """The observation with the camera pose it reports off by the given amounts (random axes)."""
    axis_t, axis_r = (v / np.linalg.norm(v) for v in np.random.default_rng(seed).normal(size=(2, 3)))
    error = se3.make(so3.exp(axis_r * np.deg2rad(rotation_deg)), axis_t * translation_m)
    return dataclasses.replace(obs, T_world_cam=obs.T_world_cam @ error), error


def scene(T_box: np.ndarray):
    return make_observation({"box": (BOX, T_box), **STATIC})


def test_a_small_drift_is_found_and_corrects_the_world_points() -> None:
    demo = make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC)
    live = scene(se3.make_4dof(0.05, 0.02, 0.0, 0.3) @ T_DEMO)
    wrong, error = bumped(live, 0.01, 1.0)
    truth = np.array([0.62, 0.0, 0.02])
    M = wrong.T_world_cam @ np.linalg.inv(live.T_world_cam)   # true world -> reported world
    drift = CameraDriftCheck().check(wrong, demo)
    assert drift.applied and drift.fitness > 0.5
    before = np.linalg.norm(se3.apply(M, truth[None])[0] - truth)
    after = np.linalg.norm(se3.apply(drift.correction @ M, truth[None])[0] - truth)
    assert before > 0.01 and after < 0.3 * before, (before, after)
    same = CameraDriftCheck().check(live, demo)   # no drift: (almost) nothing to correct
    assert same.translation_m < 0.003 and same.rotation_deg < 0.3


def test_a_large_move_is_refused() -> None:
    demo = make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC)
    moved, _ = bumped(scene(T_DEMO), 0.05, 1.0, seed=1)
    with pytest.raises(CameraMoved, match="Recalibrate"):
        CameraDriftCheck(max_translation=0.02).check(moved, demo)


def test_a_scene_that_does_not_match_is_refused() -> None:
    demo = make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC)
    far = se3.make_4dof(3.0, 2.5, 0.0, 0.0) @ T_DEMO   # another workcell: nothing within reach of the demo's scene
    elsewhere = make_observation({"box": (BOX, far)}, camera=Camera(eye=(2.5, 2.5, 0.75), target=(3.0, 2.5, 0.0)))
    with pytest.raises(CameraMoved, match="not their workcell"):
        CameraDriftCheck().check(elsewhere, demo)


def test_a_bare_table_cannot_fix_the_camera_so_nothing_is_corrected() -> None:
    """Only the table and the (moved) target: a fit could slide along the table, so none is applied."""
    demo = make_demo("pick up box", "box", BOX, T_DEMO)
    live = make_observation({"box": (BOX, se3.make_4dof(0.03, 0.02, 0.0, 0.3) @ T_DEMO)})
    wrong, _ = bumped(live, 0.01, 1.0)
    drift = CameraDriftCheck().check(wrong, demo, live_mask=wrong.masks["box"])
    assert not drift.applied and drift.observability < 0.02
    np.testing.assert_array_equal(drift.correction, np.eye(4))
    lifted = dataclasses.replace(live, T_world_cam=se3.make(np.eye(3), [0, 0, 0.02]) @ live.T_world_cam)
    with pytest.raises(CameraMoved, match="too bare"):   # the height a bare table does fix: 2 cm off
        CameraDriftCheck().check(lifted, demo, live_mask=lifted.masks["box"])
    rich = CameraDriftCheck().check(scene(T_DEMO), make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC))
    assert rich.applied and rich.observability > 0.02


def test_the_target_left_out_its_own_motion_is_not_read_as_the_camera_s() -> None:
    demo = make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC)
    live = scene(se3.make_4dof(0.03, 0.02, 0.0, 0.3) @ T_DEMO)   # the camera as calibrated, the box moved
    drift = CameraDriftCheck().check(live, demo, live_mask=live.masks["box"])
    assert drift.applied and drift.translation_m < 0.001 and drift.rotation_deg < 0.1


def test_bad_settings_are_config_errors() -> None:
    with pytest.raises(ConfigError):
        CameraDriftCheck(voxel_size=0)
    with pytest.raises(ConfigError):
        CameraDriftCheck(min_fitness=1.5)


def test_mt3_moves_its_live_cloud_by_the_correction(tmp_path) -> None:
    store = DemoStore(tmp_path / "store")
    store.add_many([make_demo("pick up box", "box", BOX, T_DEMO, distractors=STATIC)],
                   encoder=components()["encoder"])
    live = scene(se3.make_4dof(0.04, 0.03, 0.0, 0.3) @ T_DEMO)
    wrong, _ = bumped(live, 0.01, 1.0, seed=2)
    truth = make_mt3_policy(store, **components(recognizer="none", estimator="registration")).reset(live, "pick up box")
    fixed = make_mt3_policy(store, **components(recognizer="none", estimator="registration", camera_check=CameraDriftCheck())).reset(
        wrong, "pick up box")
    assert fixed.extras["camera_drift"]["applied"] and "camera" in fixed.timings
    centre = lambda points: points.mean(0)  # noqa: E731
    off = centre(object_points_world(wrong, wrong.masks["box"])) - centre(truth.points_live_world)
    left = centre(fixed.points_live_world) - centre(truth.points_live_world)
    assert np.linalg.norm(off) > 0.008 and np.linalg.norm(left) < 0.3 * np.linalg.norm(off), (off, left)
    assert np.linalg.norm(fixed.T_delta[:3, 3] - truth.T_delta[:3, 3]) < 0.005
