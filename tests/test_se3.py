"""Property tests for mt3.geometry.se3 (group axioms, exp/log, 4-DoF projection)."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mt3.errors import InvalidTransform
from mt3.geometry import se3, so3

twist = arrays(np.float64, (6,), elements=st.floats(-3.0, 3.0))
small_twist = arrays(np.float64, (6,), elements=st.floats(-1.7, 1.7)).filter(lambda x: np.linalg.norm(x[3:]) < np.pi - 1e-3)
point3 = arrays(np.float64, (3,), elements=st.floats(-1.0, 1.0))
SETTINGS = settings(max_examples=150, deadline=None)


@SETTINGS
@given(twist, twist, twist)
def test_group_axioms(a, b, c):
    A, B, C = se3.exp(a), se3.exp(b), se3.exp(c)
    np.testing.assert_allclose(se3.compose(se3.compose(A, B), C), se3.compose(A, se3.compose(B, C)), atol=1e-9)
    np.testing.assert_allclose(se3.compose(A, np.eye(4)), A, atol=1e-12)
    np.testing.assert_allclose(se3.compose(A, se3.inverse(A)), np.eye(4), atol=1e-9)
    np.testing.assert_allclose(se3.compose(se3.inverse(A), A), np.eye(4), atol=1e-9)


@SETTINGS
@given(twist)
def test_exp_log_exp(xi):
    T = se3.exp(xi)
    assert so3.is_rotation(T[:3, :3])
    np.testing.assert_allclose(se3.exp(se3.log(T)), T, atol=1e-8)


@SETTINGS
@given(small_twist)
def test_log_exp(xi):
    np.testing.assert_allclose(se3.log(se3.exp(xi)), xi, atol=1e-7)


def test_exp_is_screw_motion():
    # pure translation, and a rotation about z through the origin with velocity along z
    np.testing.assert_allclose(se3.exp([1.0, 2.0, 3.0, 0, 0, 0])[:3, 3], [1, 2, 3])
    T = se3.exp([0, 0, 0.5, 0, 0, np.pi / 2])
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.5], atol=1e-12)
    # rotation about a vertical axis through (1,0,0): v = -omega x q
    q = np.array([1.0, 0, 0])
    w = np.array([0, 0, np.pi])
    T = se3.exp(np.concatenate([-np.cross(w, q), w]))
    np.testing.assert_allclose(se3.apply(T, q[None]), q[None], atol=1e-12)
    np.testing.assert_allclose(se3.apply(T, np.zeros((1, 3))), [[2.0, 0, 0]], atol=1e-12)


@pytest.mark.parametrize("eps", [0.0, 1e-10, 1e-6])
def test_log_near_pi_and_zero(eps):
    for angle in (np.pi - eps, eps):
        xi = np.array([0.3, -0.2, 0.1, 0.0, angle, 0.0])
        out = se3.log(se3.exp(xi))
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(se3.exp(out), se3.exp(xi), atol=1e-8)


def test_apply_dtype_and_batch():
    rng = np.random.default_rng(1)
    T = se3.exp(rng.normal(size=6))
    p32 = rng.normal(size=(10, 3)).astype(np.float32)
    out = se3.apply(T, p32)
    assert out.dtype == np.float32 and out.shape == (10, 3)
    np.testing.assert_allclose(out, (T[:3, :3] @ p32.T.astype(float)).T + T[:3, 3], atol=1e-5)
    assert se3.apply(T, p32.astype(np.float64)).dtype == np.float64
    Tb = se3.exp(rng.normal(size=(4, 6)))
    assert se3.apply(Tb, np.broadcast_to(p32, (4, 10, 3))).shape == (4, 10, 3)


def test_interpolate():
    T0 = se3.make_4dof(0, 0, 0, 0.0)
    T1 = se3.make_4dof(1.0, 2.0, 0.0, 1.0)
    np.testing.assert_allclose(se3.interpolate(T0, T1, 0.0), T0, atol=1e-12)
    np.testing.assert_allclose(se3.interpolate(T0, T1, 1.0), T1, atol=1e-12)
    np.testing.assert_allclose(se3.interpolate(T0, T1, 0.5), se3.make_4dof(0.5, 1.0, 0.0, 0.5), atol=1e-12)
    assert se3.interpolate(T0, T1, np.linspace(0, 1, 7)).shape == (7, 4, 4)


def test_distances():
    Ta = se3.make_4dof(0, 0, 0, 0.2)
    Tb = se3.make_4dof(0.3, 0.4, 0, -0.3)
    assert se3.translation_distance(Ta, Tb) == pytest.approx(0.5)
    assert se3.rotation_distance(Ta, Tb) == pytest.approx(0.5)
    assert se3.rotation_distance(Ta, se3.compose(Ta, se3.exp([0, 0, 0, np.pi, 0, 0]))) == pytest.approx(np.pi)


@SETTINGS
@given(twist, point3)
def test_project_4dof_idempotent_and_keeps_center_motion(xi, center):
    T = se3.exp(xi)
    P = se3.project_4dof(T, center)
    assert so3.is_rotation(P[:3, :3])
    np.testing.assert_allclose(P[2, :2], [0, 0], atol=1e-12)
    np.testing.assert_allclose(P[:3, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(se3.project_4dof(P, center), P, atol=1e-9)
    np.testing.assert_allclose(se3.apply(P, center[None]), se3.apply(T, center[None]), atol=1e-9)


@SETTINGS
@given(point3, st.floats(-np.pi + 1e-6, np.pi - 1e-6), point3)
def test_project_4dof_identity_on_4dof(t, yaw, center):
    T = se3.make_4dof(t[0], t[1], t[2], yaw)
    np.testing.assert_allclose(se3.project_4dof(T, center), T, atol=1e-9)
    assert se3.yaw_of(T) == pytest.approx(yaw, abs=1e-9)


def test_project_4dof_drops_tilt():
    tilt = se3.make(so3.exp([0.2, 0, 0]), np.zeros(3))
    T = se3.compose(se3.make_4dof(0.1, 0.2, 0.3, 0.7), tilt)
    P = se3.project_4dof(T)
    np.testing.assert_allclose(P, se3.make_4dof(0.1, 0.2, 0.3, 0.7), atol=1e-12)


def test_bad_input_raises():
    with pytest.raises(InvalidTransform):
        se3.inverse(np.eye(3))
    with pytest.raises(InvalidTransform):
        se3.exp(np.zeros(5))
    with pytest.raises(InvalidTransform):
        se3.apply(np.eye(4), np.zeros((3, 2)))
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(InvalidTransform):
        se3.log(T)
