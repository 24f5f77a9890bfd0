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


def test_an_alignment_turned_about_a_symmetric_target_is_right_only_by_a_turn_it_has():
    """The EE starts 12 cm off the target's axis (a lighter held to a candle's wick): a turn about the
    axis moves it 17 cm, which is a pose error unless the target looks the same after that turn."""
    T_ee0 = se3.make_4dof(0.72, 0.0, 0.0, 0.0)

    def attribution(turn_deg, order, shift=0.0):
        T_delta = se3.make_4dof(shift, 0, 0, 0) @ T_LIVE_OBJ @ se3.make_4dof(0, 0, 0, np.radians(turn_deg)) \
            @ se3.inverse(T_DEMO_OBJ)
        plan = Plan(method="mt3", command="c", demo_id="d", T_delta=T_delta, T_world_ee_align=T_delta @ T_ee0)
        live = Truth("light candle", "candle", "candle-00", T_LIVE_OBJ, symmetry_order=order)
        demo = Truth("light candle", "candle", "candle-00", T_DEMO_OBJ)
        return attribute(Rollout(plan, True, None, "", 10, {}), False, live, demo, T_ee0, points_demo_world=_ring())

    assert attribution(0, 1).align_error_m < 1e-9
    assert attribution(90, 1).stage == "pose estimation" and attribution(90, 1).align_error_m > 0.15
    round_one = attribution(90, 0)
    assert round_one.stage == "execution" and round_one.align_error_m < 0.002 and round_one.align_error_deg < 1
    assert attribution(90, 2).stage == "pose estimation"      # a box: 90 degrees is not one of its turns
    assert attribution(180, 2).stage == "execution"
    assert attribution(90, 0, shift=0.03).stage == "pose estimation"


def test_above_a_square_holes_centre_the_rotation_picks_the_nearest_of_its_turns():
    """The EE on the target's axis is as near in position to each of its 4 turns; a 90 degree estimate
    is then 0 degrees from one of them, not 90 from the one of the demo."""
    T_ee0 = se3.make_4dof(0.6, 0.0, 0.1, 0.0)
    T_delta = T_LIVE_OBJ @ se3.make_4dof(0, 0, 0, np.pi / 2) @ se3.inverse(T_DEMO_OBJ)
    plan = Plan(method="mt3", command="c", demo_id="d", T_delta=T_delta, T_world_ee_align=T_delta @ T_ee0)
    demo = Truth("insert peg", "hole", "hole-00", T_DEMO_OBJ)
    for order, degrees in ((4, 0.0), (1, 90.0)):
        live = Truth("insert peg", "hole", "hole-00", T_LIVE_OBJ, symmetry_order=order)
        a = attribute(Rollout(plan, True, None, "", 10, {}), False, live, demo, T_ee0)
        assert a.align_error_m < 1e-9 and abs(a.align_error_deg - degrees) < 1e-6
        assert a.stage == ("execution" if order == 4 else "pose estimation")
