"""Yaw symmetry: orders measured on known shapes; errors modulo symmetry."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.geometry import se3, so3
from mt3.geometry.symmetry import (equivalent_deltas, equivalent_turns, symmetric_pose_error, yaw_difference,
                                   yaw_symmetry_order)


def box_surface(half: tuple[float, float, float], spacing: float = 0.002) -> np.ndarray:
    """Points on the faces of an axis-aligned box centred on the z axis, bottom at z = 0."""
    hx, hy, hz = half
    g = lambda lo, hi: np.arange(lo, hi + 1e-9, spacing)  # noqa: E731
    X, Y, Z = np.meshgrid(g(-hx, hx), g(-hy, hy), g(0, 2 * hz), indexing="ij")
    pts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    on = (np.isclose(np.abs(pts[:, 0]), hx) | np.isclose(np.abs(pts[:, 1]), hy)
          | np.isclose(pts[:, 2], 0) | np.isclose(pts[:, 2], 2 * hz))
    return pts[on]


def cylinder_surface(r: float, h: float, n: int = 4000) -> np.ndarray:
    a = np.random.default_rng(0).uniform(0, 2 * np.pi, n)
    z = np.random.default_rng(1).uniform(0, h, n)
    return np.stack([r * np.cos(a), r * np.sin(a), z], 1)


def test_orders_of_known_shapes():
    square = box_surface((0.03, 0.03, 0.02))
    assert yaw_symmetry_order(square) == 4
    assert yaw_symmetry_order(box_surface((0.06, 0.03, 0.02))) == 2
    assert yaw_symmetry_order(cylinder_surface(0.04, 0.08)) == 0
    handle = box_surface((0.01, 0.01, 0.02)) + [0.045, 0.0, 0.0]
    assert yaw_symmetry_order(np.concatenate([square, handle])) == 1
    with pytest.raises(ValueError):
        yaw_symmetry_order(np.full((10, 3), np.nan))


def test_equivalent_deltas_leave_the_shape_in_place():
    pts = box_surface((0.03, 0.03, 0.02))
    T_obj = se3.make_4dof(0.6, 0.1, -0.1, 0.4)
    T = se3.make_4dof(0.05, -0.02, 0.0, 1.1)
    world = se3.apply(T_obj, pts)
    for E in equivalent_deltas(T, T_obj, equivalent_turns(4)):
        moved = np.sort(np.round(se3.apply(E, world), 6), axis=0)
        assert np.allclose(moved, np.sort(np.round(se3.apply(T, world), 6), axis=0), atol=1e-5)
    assert len(equivalent_turns(0)) == 360 and equivalent_turns(1).tolist() == [0.0]


def test_symmetric_pose_error_forgives_only_symmetric_turns():
    T_obj = se3.make_4dof(0.6, 0.1, -0.1, 0.4)
    T = se3.make_4dof(0.05, -0.02, 0.0, 1.1)
    turned = T @ T_obj @ se3.make(so3.rot_z(np.pi / 2), np.zeros(3)) @ se3.inverse(T_obj)
    point = T_obj[:3, 3] + [0.01, 0.0, 0.02]
    rot, trans = symmetric_pose_error(turned, T, T_obj, 4, point)
    assert rot < 1e-6 and trans < 1e-9
    rot, trans = symmetric_pose_error(turned, T, T_obj, 1, point)
    assert abs(rot - 90.0) < 1e-6 and trans > 0.005
    rot, _ = symmetric_pose_error(se3.make_4dof(0, 0, 0, 0.3) @ T, T, T_obj, 0, T_obj[:3, 3])
    assert rot < 0.51  # continuous symmetry: the nearest of 360 sampled turns


def test_yaw_difference_modulo_symmetry():
    assert np.isclose(yaw_difference(np.radians(170), np.radians(-170), 1), np.radians(20))
    assert np.isclose(yaw_difference(np.radians(100), 0.0, 4), np.radians(10))
    assert np.isclose(yaw_difference(np.radians(100), 0.0, 2), np.radians(80))
    assert yaw_difference(1.0, -2.0, 0) == 0.0
    assert np.allclose(yaw_difference(np.array([0.5, 0.5]), 0.0, np.array([1, 0])), [0.5, 0.0])
