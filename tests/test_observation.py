"""`Observation` validates itself like `Demo`: each bad field raises InvalidObservation naming it and the fix."""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from mt3.errors import InvalidObservation
from mt3.geometry import se3, so3
from mt3.robot.protocol import Observation

H, W = 24, 32
K = np.array([[30.0, 0.0, 15.5], [0.0, 30.0, 11.5], [0.0, 0.0, 1.0]])
T_WORLD_CAM = se3.make(np.diag([1.0, -1.0, -1.0]), [0.5, 0.0, 1.0])


def fields(**changes):
    depth = np.full((H, W), 1.0, np.float32)
    depth[8:16, 10:20] = 0.9
    box = np.zeros((H, W), bool)
    box[8:16, 10:20] = True
    base = dict(rgb=np.zeros((H, W, 3), np.uint8), depth=depth, K=K.copy(), T_world_cam=T_WORLD_CAM.copy(),
                T_world_ee=se3.make(np.eye(3), [0.3, 0.0, 0.5]), gripper=0.0, masks={"box": box}, timestamp=1.5)
    return {**base, **changes}


def test_a_valid_observation_passes_and_keeps_its_arrays():
    f = fields(depth=np.full((H, W), 1.0, np.float64), gripper=np.float32(1.0), K=K.astype(np.float32))
    obs = Observation(**f)
    assert obs.depth.dtype == np.float32 and obs.K.dtype == np.float64 and obs.n_invalid_depth == 0
    assert isinstance(obs.gripper, float) and obs.gripper == 1.0 and obs.timestamp == 1.5
    np.testing.assert_array_equal(obs.masks["box"], f["masks"]["box"])
    assert Observation(*list(fields().values())[:5]).masks == {}  # positional, defaults


BAD = [  # (case, field named in the message, changes, a word of the fix)
    ("rgb_float", "rgb", dict(rgb=np.zeros((H, W, 3), np.float32)), "astype(np.uint8)"),
    ("rgb_gray", "rgb", dict(rgb=np.zeros((H, W), np.uint8)), "(H, W, 3)"),
    ("rgb_empty", "rgb", dict(rgb=np.zeros((0, W, 3), np.uint8)), "empty"),
    ("depth_shape", "depth", dict(depth=np.ones((H, W + 1), np.float32)), "register depth"),
    ("depth_uint16_mm", "depth", dict(depth=np.full((H, W), 1050, np.uint16)), "divide millimetres by 1,000"),
    ("depth_float_mm", "depth", dict(depth=np.full((H, W), 1050.0, np.float32)), "divide millimetres by 1,000"),
    ("depth_negative", "depth", dict(depth=np.full((H, W), -0.5, np.float32)), "metres >= 0"),
    ("depth_complex", "depth", dict(depth=np.ones((H, W), np.complex64)), "float metres"),
    ("K_shape", "K", dict(K=np.eye(4)), "shape (3, 3)"),
    ("K_nan", "K", dict(K=np.where(np.eye(3) > 0, np.nan, 0.0)), "NaN"),
    ("K_negative_focal", "K", dict(K=np.diag([-30.0, 30.0, 1.0])), "fx, fy > 0"),
    ("K_text", "K", dict(K=np.full((3, 3), "1")), "real numbers"),
    ("T_world_cam_reflection", "T_world_cam", dict(T_world_cam=np.diag([1.0, 1.0, -1.0, 1.0])), "orthonormal"),
    ("T_world_cam_last_row", "T_world_cam", dict(T_world_cam=np.ones((4, 4))), "last row"),
    ("T_world_ee_batch", "T_world_ee", dict(T_world_ee=np.stack([np.eye(4)] * 2)), "(4, 4)"),
    ("T_world_ee_inf", "T_world_ee", dict(T_world_ee=np.where(np.eye(4) > 0, 1.0, np.inf)), "NaN/inf"),
    ("T_world_ee_scaled", "T_world_ee", dict(T_world_ee=se3.make(1.01 * so3.rot_z(0.3), [0, 0, 0])), "re-orthonormalise"),
    ("gripper_above_one", "gripper", dict(gripper=1.2), "[0, 1]"),
    ("gripper_nan", "gripper", dict(gripper=float("nan")), "NaN"),
    ("gripper_text", "gripper", dict(gripper="closed"), "real numbers"),
    ("gripper_vector", "gripper", dict(gripper=np.zeros(2)), "shape ()"),
    ("timestamp_inf", "timestamp", dict(timestamp=float("inf")), "NaN/inf"),
    ("masks_not_dict", "masks", dict(masks=[np.zeros((H, W), bool)]), "dict"),
    ("masks_label", "masks", dict(masks={3: np.zeros((H, W), bool)}), "str"),
    ("masks_shape", "masks['box']", dict(masks={"box": np.zeros((H, 2), bool)}), "per pixel"),
    ("masks_dtype", "masks['box']", dict(masks={"box": np.zeros((H, W), np.uint8)}), "astype(bool)"),
]


@pytest.mark.parametrize("field,changes,fix", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_each_bad_field_raises_naming_the_field_and_the_fix(field, changes, fix):
    with pytest.raises(InvalidObservation) as info:
        Observation(**fields(**changes))
    message = str(info.value)
    assert message.startswith(f"observation.{field} "), message
    assert fix in message, message


def test_uint16_millimetre_depth_is_refused_with_the_conversion():
    mm = (fields()["depth"] * 1000).astype(np.uint16)  # what a RealSense driver hands out: 1,000 = 1 m
    with pytest.raises(InvalidObservation, match=r"dtype uint16 \(millimetres\?\); divide millimetres by 1,000"):
        Observation(**fields(depth=mm))
    converted = Observation(**fields(depth=mm.astype(np.float32) / 1000))
    np.testing.assert_allclose(converted.depth, fields()["depth"])


def test_float_millimetres_are_told_from_metres_by_the_median_of_valid_pixels():
    depth = np.zeros((H, W), np.float32)
    depth[:, : W // 2] = 1050.0  # half the pixels invalid (0), the rest in mm
    with pytest.raises(InvalidObservation, match="1050 m .*looks like millimetres"):
        Observation(**fields(depth=depth))
    far = np.full((H, W), 1.0, np.float32)
    far[0, 0] = 500.0  # one far outlier does not make a frame millimetres
    assert Observation(**fields(depth=far)).depth[0, 0] == 500.0


def test_nan_and_inf_depth_pixels_are_counted_and_set_to_invalid():
    depth = fields()["depth"].copy()
    depth[0, :5] = np.nan
    depth[1, 0] = np.inf
    depth[2, 0] = -np.inf
    obs = Observation(**fields(depth=depth))
    assert obs.n_invalid_depth == 7
    assert np.all(obs.depth[0, :5] == 0) and obs.depth[1, 0] == 0 and obs.depth[2, 0] == 0
    assert np.isnan(depth[0, 0]), "the caller's array is not modified"
    np.testing.assert_array_equal(obs.depth[3:], fields()["depth"][3:])
    assert dataclasses.replace(obs, depth=depth, gripper=1.0).n_invalid_depth == 7  # recomputed, not copied
    assert dataclasses.replace(obs, gripper=1.0).n_invalid_depth == 0  # its depth is clean by now


def test_validate_catches_edits_after_construction():
    obs = Observation(**fields())
    obs.gripper = 3.0
    with pytest.raises(InvalidObservation, match="observation.gripper"):
        obs.validate()
    obs.gripper = 1.0
    obs.depth[0, 0] = np.nan
    obs.validate()
    assert obs.n_invalid_depth == 1 and obs.depth[0, 0] == 0


def test_construction_is_cheap_at_640x480():
    rng = np.random.default_rng(0)
    f = fields(rgb=np.zeros((480, 640, 3), np.uint8), depth=rng.uniform(0.3, 2.0, (480, 640)).astype(np.float32),
               masks={f"object_{i}": rng.random((480, 640)) > 0.9 for i in range(8)})
    Observation(**f)
    best = min(_timed(lambda: Observation(**f)) for _ in range(20))
    assert best < 2e-3, f"{best * 1e3:.2f} ms per Observation"  # ~0.2 ms on an idle core


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t
