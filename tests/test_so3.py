"""Property tests for mt3.geometry.so3."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mt3.errors import InvalidTransform
from mt3.geometry import so3

vec3 = arrays(np.float64, (3,), elements=st.floats(-4.0, 4.0))
quat = arrays(np.float64, (4,), elements=st.floats(-1.0, 1.0)).filter(lambda q: np.linalg.norm(q) > 0.1)


@settings(max_examples=200, deadline=None)
@given(vec3)
def test_exp_is_rotation_and_log_inverts(omega):
    R = so3.exp(omega)
    assert so3.is_rotation(R)
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-9)
    if np.linalg.norm(omega) < np.pi - 1e-6:
        np.testing.assert_allclose(so3.log(R), omega, atol=1e-8)


@settings(max_examples=200, deadline=None)
@given(quat)
def test_quaternion_round_trip_up_to_sign(q):
    q = q / np.linalg.norm(q)
    q2 = so3.to_quat_wxyz(so3.from_quat_wxyz(q))
    assert q2[0] >= 0
    assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-9


def test_known_values():
    R = so3.exp(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(R @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-12)
    np.testing.assert_allclose(so3.rot_z(np.pi / 2), R, atol=1e-12)
    q = so3.to_quat_wxyz(R)
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]])
@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-7, 1e-4])
def test_log_stable_near_pi_and_zero(axis, eps):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    for angle in (np.pi - eps, eps):
        w = so3.log(so3.exp(a * angle))
        assert np.all(np.isfinite(w))
        np.testing.assert_allclose(np.linalg.norm(w), angle, atol=1e-7)
        np.testing.assert_allclose(so3.exp(w), so3.exp(a * angle), atol=1e-9)


def test_batched_shapes():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(4, 5, 3))
    R = so3.exp(w)
    assert R.shape == (4, 5, 3, 3)
    assert so3.log(R).shape == (4, 5, 3)
    assert so3.to_quat_wxyz(R).shape == (4, 5, 4)
    assert so3.rot_z(np.zeros((2, 3))).shape == (2, 3, 3, 3)


def test_slerp_endpoints_midpoint_and_shortest_path():
    q0 = so3.to_quat_wxyz(np.eye(3))
    q1 = so3.to_quat_wxyz(so3.rot_z(1.0))
    np.testing.assert_allclose(so3.slerp(q0, q1, 0.0), q0, atol=1e-12)
    np.testing.assert_allclose(so3.slerp(q0, q1, 1.0), q1, atol=1e-12)
    mid = so3.from_quat_wxyz(so3.slerp(q0, -q1, 0.5))  # sign of q1 must not matter
    np.testing.assert_allclose(mid, so3.rot_z(0.5), atol=1e-12)
    qs = so3.slerp(q0, q1, np.linspace(0, 1, 5))
    assert qs.shape == (5, 4)


def test_is_rotation_rejects():
    assert not so3.is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not so3.is_rotation(2 * np.eye(3))
    assert not so3.is_rotation(np.full((3, 3), np.nan))
    assert not so3.is_rotation(np.eye(4))


def test_bad_input_raises():
    with pytest.raises(InvalidTransform):
        so3.exp(np.array([np.nan, 0, 0]))
    with pytest.raises(InvalidTransform):
        so3.from_quat_wxyz(np.zeros(4))
    with pytest.raises(InvalidTransform):
        so3.log(np.eye(4))
