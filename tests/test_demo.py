"""Demo schema: validation names the failing field, derived values, points, .npz round trip."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mt3.data import Demo, load_demo_npz, save_demo_npz
from mt3.data.synthetic import synthetic_demo
from mt3.errors import InvalidDemo, StoreError
from mt3.geometry import so3


@pytest.fixture()
def demo() -> Demo:
    return synthetic_demo(np.random.default_rng(0), n=12)


def fields_of(demo: Demo) -> dict:
    return {f.name: getattr(demo, f.name) for f in dataclasses.fields(demo)}


def with_field(demo: Demo, **changes) -> dict:
    kwargs = fields_of(demo)
    kwargs.update(changes)
    return kwargs


def test_valid_demo_has_defaults_and_derived_values(demo):
    assert demo.n == 12
    np.testing.assert_allclose(demo.timestamps, np.arange(12) / 30.0)
    assert demo.duration == pytest.approx(11 / 30.0)
    assert demo.depth.dtype == np.float32 and demo.T_world_ee.dtype == np.float64
    assert "created_at" in demo.metadata
    assert demo.description == "pick up the mug" and demo.object_name == "mug"


def test_points_world_lie_on_the_synthetic_sphere(demo):
    center = np.r_[demo.metadata["center_xy"], 0.0]
    radius = demo.metadata["radius_m"]
    dense = demo.points_world(voxel_size=None)
    assert dense.dtype == np.float32 and dense.shape == (int(demo.mask.sum()), 3)
    np.testing.assert_allclose(np.linalg.norm(dense - center, axis=1), radius, atol=1e-4)
    coarse = demo.points_world(voxel_size=0.02)
    assert 0 < coarse.shape[0] < dense.shape[0]


def rotated_badly(demo: Demo) -> np.ndarray:
    T = demo.T_world_ee.copy()
    T[3, :3, :3] *= 1.01  # scaled, no longer orthonormal
    return T


def reflected(demo: Demo) -> np.ndarray:
    T = demo.T_world_cam.copy()
    T[:3, 0] *= -1  # det -1
    return T


BAD_FIELDS = [  # (case, field that must be named, bad value from the valid demo)
    ("description_empty", "description", lambda d: ""),
    ("skill_not_lowercase", "skill", lambda d: "Pick Up Mug"),
    ("object_name_missing", "object_name", lambda d: None),
    ("rgb_float", "rgb", lambda d: d.rgb.astype(np.float32)),
    ("rgb_gray", "rgb", lambda d: d.rgb[..., 0]),
    ("depth_nan", "depth", lambda d: np.where(d.mask, np.nan, d.depth).astype(np.float32)),
    ("depth_negative", "depth", lambda d: -d.depth),
    ("depth_integer_mm", "depth", lambda d: (d.depth * 1000).astype(np.uint16)),
    ("depth_shape", "depth", lambda d: d.depth[:-1]),
    ("depth_zero_inside_mask", "depth", lambda d: np.where(d.mask, 0.0, d.depth).astype(np.float32)),
    ("mask_empty", "mask", lambda d: np.zeros_like(d.mask)),
    ("mask_not_bool", "mask", lambda d: d.mask.astype(np.uint8)),
    ("mask_shape", "mask", lambda d: d.mask[:, :-1]),
    ("K_negative_focal", "K", lambda d: np.diag([-1.0, 1.0, 1.0])),
    ("T_world_cam_reflection", "T_world_cam", reflected),
    ("T_world_ee_not_orthonormal", "T_world_ee", rotated_badly),
    ("T_world_ee_inf", "T_world_ee", lambda d: np.where(np.arange(16).reshape(4, 4) == 3, np.inf, d.T_world_ee)),
    ("T_world_ee_single_pose", "T_world_ee", lambda d: d.T_world_ee[:1]),
    ("T_world_ee_shape", "T_world_ee", lambda d: d.T_world_ee[:, :3]),
    ("gripper_above_one", "gripper", lambda d: d.gripper + 0.5),
    ("gripper_length", "gripper", lambda d: d.gripper[:-1]),
    ("timestamps_repeated", "timestamps", lambda d: np.r_[0.0, 0.1, 0.1, np.arange(3, d.n) / 10.0]),
    ("rate_hz_zero", "rate_hz", lambda d: 0.0),
    ("rate_hz_text", "rate_hz", lambda d: "30Hz"),
    ("sim_state_2d", "sim_state", lambda d: np.full((2, 3), 1.0)),
    ("metadata_not_json", "metadata", lambda d: {"when": object()}),
]


@pytest.mark.parametrize("field,make_bad", [c[1:] for c in BAD_FIELDS], ids=[c[0] for c in BAD_FIELDS])
def test_each_invalid_field_raises_invalid_demo_naming_it(demo, field, make_bad):
    with pytest.raises(InvalidDemo) as info:
        Demo(**with_field(demo, **{field: make_bad(demo)}))
    assert info.value.field == field, str(info.value)
    assert repr(field) in str(info.value)


def test_validate_catches_edits_after_construction(demo):
    demo.gripper[3] = 2.0
    with pytest.raises(InvalidDemo, match="gripper"):
        demo.validate()


def test_rotation_check_uses_so3_and_reports_the_pose_index(demo):
    T = demo.T_world_ee.copy()
    T[5, :3, :3] = so3.exp(np.array([0.1, 0.2, 0.3])) @ np.diag([1.0, 1.0, 1.001])
    with pytest.raises(InvalidDemo, match="pose 5"):
        Demo(**with_field(demo, T_world_ee=T))


def test_explicit_timestamps_and_rate_are_kept(demo):
    t = np.cumsum(np.full(demo.n, 0.05)) + 3.0
    other = Demo(**with_field(demo, timestamps=t, rate_hz=20))
    assert other.rate_hz == 20.0 and other.duration == pytest.approx(0.05 * (demo.n - 1))


def test_allclose_detects_differences(demo):
    same = Demo(**fields_of(demo))
    assert demo.allclose(same)
    changed = Demo(**with_field(demo, gripper=np.clip(demo.gripper + 0.1, 0, 1)))
    assert not demo.allclose(changed)


def test_npz_round_trip_is_lossless(demo, tmp_path):
    path = save_demo_npz(demo, tmp_path / "demo")
    assert path.suffix == ".npz"
    back = load_demo_npz(path)
    assert back.allclose(demo)
    assert back.rgb.dtype == np.uint8 and back.mask.dtype == bool
    np.testing.assert_array_equal(back.sim_state, demo.sim_state)


def test_npz_without_sim_state_round_trips(tmp_path):
    demo = synthetic_demo(1, with_sim_state=False)
    assert load_demo_npz(save_demo_npz(demo, tmp_path / "a.npz")).sim_state is None


def test_loading_a_non_demo_file_raises_store_error(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(StoreError, match="junk.npz"):
        load_demo_npz(junk)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(StoreError, match="other.npz"):
        load_demo_npz(other)
