"""Failure attribution against ground truth: retrieval, pose estimation (symmetry-aware), planning, execution."""
import numpy as np

from mt3.eval.attribution import Truth, attribute
from mt3.eval.rollout import Rollout
from mt3.geometry import se3
from mt3.policies.base import Plan

T_DEMO_OBJ = se3.make_4dof(0.6, 0.0, -0.1, 0.0)
T_LIVE_OBJ = se3.make_4dof(0.7, 0.1, -0.1, 0.5)
T_EE0 = se3.make_4dof(0.6, 0.0, 0.0, 0.0)


def _ring(n=400):
    """A bowl rim: rotationally symmetric about its vertical axis (world frame at the demo pose)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return (np.stack([0.6 + 0.08 * np.cos(a), 0.08 * np.sin(a), np.full(n, -0.05)], 1)).astype(np.float32)


def _rollout(T_delta, error_stage=None):
    plan = Plan(method="mt3", command="c", demo_id="d", T_delta=T_delta, T_world_ee_align=T_delta @ T_EE0)
    return Rollout(plan, error_stage is None, error_stage, "", 10, {})


def _attribute(T_delta, points=None, error_stage=None, demo_skill="place mug in bowl", category="bowl"):
    live = Truth("place mug in bowl", "bowl", "bowl-00", T_LIVE_OBJ)
    demo = Truth(demo_skill, category, "bowl-01", T_DEMO_OBJ)
    return attribute(_rollout(T_delta, error_stage), False, live, demo, T_EE0, points_demo_world=points)


def test_correct_estimate_failure_is_execution():
    T_true = T_LIVE_OBJ @ se3.inverse(T_DEMO_OBJ)
    a = _attribute(T_true, _ring())
    assert a.stage == "execution" and a.align_error_m < 1e-9 and a.surface_error_m < 1e-6


def test_symmetric_yaw_error_is_not_a_pose_failure_but_a_shift_is():
    T_true = T_LIVE_OBJ @ se3.inverse(T_DEMO_OBJ)
    # Turned 40 degrees about the bowl's own axis: the rim lands on itself.
    c = T_LIVE_OBJ[:3, 3]
    spin = se3.make_4dof(*(c - se3.make_4dof(0, 0, 0, 0.7)[:3, :3] @ c), 0.7)
    a = _attribute(spin @ T_true, _ring())
    assert a.align_error_deg > 30 and a.surface_error_m < 0.002 and a.stage == "execution"
    # Without the cloud, the rotation threshold applies.
    assert _attribute(spin @ T_true).stage == "pose estimation"
    shifted = se3.make_4dof(0.03, 0.0, 0.0, 0.0) @ T_true
    assert _attribute(shifted, _ring()).stage == "pose estimation"


def test_wrong_skill_or_category_is_retrieval_and_refusals_keep_their_stage():
    T_true = T_LIVE_OBJ @ se3.inverse(T_DEMO_OBJ)
    assert _attribute(T_true, demo_skill="pick up mug").stage == "retrieval"
    assert _attribute(T_true, category="mug").stage == "retrieval"
    assert _attribute(T_true, error_stage="planning").stage == "planning"
    assert _attribute(T_true, error_stage="pose estimation").stage == "pose estimation"
