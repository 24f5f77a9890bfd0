"""MT3 (Ret-Ret) policy on synthetic RGB-D scenes: plan recovers a known object shift, then act plans and replays."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import box_object, components, cylinder_object, make_demo, make_observation  # noqa: E402

from mt3.data.store import DemoStore  # noqa: E402
from mt3.errors import ObjectNotRecognized, RegistrationFailed, SegmentationFailed, UnknownSkillError  # noqa: E402
from mt3.geometry import se3  # noqa: E402
from mt3.policies.base import Plan  # noqa: E402
from mt3.policies.mt3 import make_mt3_policy  # noqa: E402
from mt3.policies.registry import make_policy  # noqa: E402
from mt3.policies.transfer import transfer_trajectory  # noqa: E402

BOX = box_object((0.12, 0.07, 0.09))
MUG = cylinder_object(0.04, 0.10)
T_DEMO_BOX = se3.make_4dof(0.60, -0.05, 0.0, 0.2)
T_DEMO_MUG = se3.make_4dof(0.58, 0.12, 0.0, -0.3)
DISTRACTOR = (box_object((0.05, 0.05, 0.05), handle=False), se3.make_4dof(0.5, 0.25, 0.0, 0.4))


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> DemoStore:

    store = DemoStore(tmp_path_factory.mktemp("mt3_store"))
    encoder = components()["encoder"]
    store.add_many([
        make_demo("pick up box", "box", BOX, T_DEMO_BOX, distractors={"distractor_0": DISTRACTOR}),
        make_demo("pick up mug", "mug", MUG, T_DEMO_MUG),
    ], encoder=encoder)
    return store


def _live(T_delta: np.ndarray, parts=BOX, T_demo=T_DEMO_BOX, label: str = "box"):
    scene = {label: (parts, T_delta @ T_demo), "distractor_0": DISTRACTOR}
    return make_observation(scene)


def _pose_error(Ta: np.ndarray, Tb: np.ndarray) -> tuple[float, float]:
    return float(se3.translation_distance(Ta, Tb)), float(np.rad2deg(se3.rotation_distance(Ta, Tb)))


def test_plan_recovers_known_shift(store: DemoStore) -> None:
    T_true = se3.make_4dof(0.06, 0.04, 0.0, np.deg2rad(25.0))
    policy = make_mt3_policy(store, **components())
    plan = policy.reset(_live(T_true), "Please pick up the box")
    demo_id = store.list(skill="pick up box")[0]
    assert isinstance(plan, Plan) and plan.method == "mt3"
    assert (plan.skill, plan.object_name, plan.demo_id) == ("pick up box", "box", demo_id)
    trans, rot = _pose_error(plan.T_delta, T_true)
    assert trans < 0.005 and rot < 2.0, (trans, rot)
    demo = store.get(demo_id)
    np.testing.assert_allclose(plan.T_world_ee_align, plan.T_delta @ demo.T_world_ee[0])
    trans, rot = _pose_error(plan.T_world_ee_align, T_true @ demo.T_world_ee[0])
    assert trans < 0.008 and rot < 2.0, (trans, rot)
    assert plan.fitness > 0.5 and plan.inlier_rmse < 0.006
    for stage in ("language", "segment", "embed", "retrieve", "pose", "decision", "decision_cpu"):
        assert plan.timings[stage] >= 0.0
    assert plan.timings["decision"] >= plan.timings["pose"]
    assert plan.extras["match_method"] == "template"
    assert isinstance(plan.to_json()["T_delta"], list)


def test_act_plans_then_replays(store: DemoStore) -> None:
    T_true = se3.make_4dof(-0.04, 0.03, 0.0, np.deg2rad(-20.0))
    # the demo's own timing (its corner at the grasp needs 17 m/s^2, which the default limits slow: test_retiming)
    policy = make_policy("mt3", store, **components(), motion_limits=None)
    assert policy.closed_loop is False
    obs = _live(T_true)
    plan = policy.reset(obs, "pick up the box")
    demo = store.get(plan.demo_id)
    first = policy.act(obs)
    assert first.mode == "plan" and not first.done
    np.testing.assert_allclose(first.T_world_ee, plan.T_world_ee_align)
    assert first.gripper == demo.gripper[0]
    # The planner stops 2 mm off the goal: replay starts from the pose actually reached.
    reached = first.T_world_ee @ se3.make(np.eye(3), [0.002, 0.0, 0.0])
    obs.T_world_ee = reached
    actions = []
    while True:
        action = policy.act(obs)
        actions.append(action)
        obs.T_world_ee = action.T_world_ee
        if action.done:
            break
        assert len(actions) < 10 * demo.n
    assert len(actions) == demo.n - 1 and all(a.mode == "servo" for a in actions)
    np.testing.assert_array_equal([a.gripper for a in actions], demo.gripper[1:])
    expected = transfer_trajectory(reached @ se3.inverse(demo.T_world_ee[0]), demo.T_world_ee)[1:]
    np.testing.assert_allclose(np.stack([a.T_world_ee for a in actions]), expected, atol=1e-9)
    trans, rot = _pose_error(actions[-1].T_world_ee, T_true @ demo.T_world_ee[-1])
    assert trans < 0.012 and rot < 2.0


def test_retrieves_by_skill_and_segments_the_right_object(store: DemoStore) -> None:
    T_true = se3.make_4dof(0.03, -0.05, 0.0, np.deg2rad(15.0))
    scene = {"mug": (MUG, T_true @ T_DEMO_MUG), "box": (BOX, T_DEMO_BOX), "distractor_0": DISTRACTOR}
    plan = make_mt3_policy(store, **components()).reset(make_observation(scene), "lift the mug")
    assert (plan.skill, plan.object_name) == ("pick up mug", "mug")
    trans, rot = _pose_error(plan.T_delta, T_true)
    assert trans < 0.006 and rot < 3.0, (trans, rot)


def test_failures_raise_before_motion(store: DemoStore) -> None:
    policy = make_mt3_policy(store, **components())
    with pytest.raises(UnknownSkillError):
        policy.reset(_live(np.eye(4)), "bake a cake")
    obs = _live(np.eye(4))
    del obs.masks["box"]
    with pytest.raises(SegmentationFailed):
        policy.reset(obs, "pick up the box")
    # The "box" in this scene is a flat plate: the shape recognizer refuses it, and without one
    # registration must refuse rather than align to it.
    plate = box_object((0.22, 0.16, 0.015), handle=False)
    with pytest.raises(ObjectNotRecognized):
        policy.reset(_live(np.eye(4), parts=plate), "pick up the box")
    with pytest.raises(RegistrationFailed):
        make_mt3_policy(store, **components(recognizer="none")).reset(_live(np.eye(4), parts=plate), "pick up the box")


def test_replay_retimed_for_robot_rate(store: DemoStore) -> None:
    policy = make_mt3_policy(store, **components(), control_hz=10.0)
    obs = _live(se3.make_4dof(0.02, 0.0, 0.0, 0.1))
    plan = policy.reset(obs, "pick up the box")
    demo = store.get(plan.demo_id)
    obs.T_world_ee = policy.act(obs).T_world_ee
    steps = []
    while not steps or not steps[-1].done:
        steps.append(policy.act(obs))
        obs.T_world_ee = steps[-1].T_world_ee
    assert len(steps) == round(demo.duration * 10.0)  # 30 Hz demo replayed at 10 Hz
    trans, _ = _pose_error(steps[-1].T_world_ee, plan.T_delta @ demo.T_world_ee[-1])
    assert trans < 1e-6


def test_replay_phase_retrieves_itself_for_bc_ret(store: DemoStore) -> None:
    from mt3.errors import RetrievalFailed
    from mt3.policies.retrieval_phases import ReplayInteraction, RetrievalStep

    parts = components()
    obs = _live(np.eye(4))
    with pytest.raises(RetrievalFailed):
        ReplayInteraction(store).reset(obs, "pick up the box", Plan("bc-ret", "pick up the box"))
    step = RetrievalStep(store, segmenter=parts["segmenter"], encoder=parts["encoder"])
    replay = ReplayInteraction(store, retrieval=step)
    plan = Plan("bc-ret", "pick up the box")
    replay.reset(obs, "pick up the box", plan)
    assert plan.demo_id == store.list(skill="pick up box")[0] and plan.T_delta is None
    first = replay.act(obs)
    demo = store.get(plan.demo_id)
    np.testing.assert_allclose(first.T_world_ee, obs.T_world_ee @ se3.inverse(demo.T_world_ee[0]) @ demo.T_world_ee[1])


def test_a_refused_best_match_falls_back_to_the_next_retrieved_demo(tmp_path: Path) -> None:
    """A cylinder demo where the live box stands ranks first, but a strict estimator refuses it;
    verification then accepts the next retrieved demo: the same box, demonstrated elsewhere."""
    from mt3.perception.pose import RegistrationConfig, RegistrationPoseEstimator

    T_box_demo = se3.make_4dof(0.8, -0.25, 0.0, 0.2)
    store = DemoStore(tmp_path / "verify")
    store.add_many([make_demo("pick up box", "box", cylinder_object(0.05, 0.09), T_DEMO_BOX),
                    make_demo("pick up box", "box", BOX, T_box_demo)], encoder=components()["encoder"])
    cyl_id, box_id = sorted(store.list(skill="pick up box"), key=lambda i: np.linalg.norm(store.points(i).mean(0)[:2] - T_box_demo[:2, 3]), reverse=True)
    strict = RegistrationPoseEstimator(RegistrationConfig(min_fitness=0.8))  # cylinder 0.75, box 0.83
    live = _live(np.eye(4))
    # recognizer off: its width test would refuse the cylinder demo (1.4x narrower) before pose estimation
    paper = make_mt3_policy(store, **components(estimator=strict, recognizer="none"), verify_top=1)
    with pytest.raises(RegistrationFailed):
        paper.reset(live, "pick up the box")
    assert paper.current_plan.topk[0][0] == cyl_id
    plan = make_mt3_policy(store, **components(estimator=strict, recognizer="none"), verify_top=2).reset(
        live, "pick up the box")
    assert plan.demo_id == box_id and [r[0] for r in plan.extras["refused"]] == [cyl_id]
    trans, rot = _pose_error(plan.T_delta, T_DEMO_BOX @ se3.inverse(T_box_demo))
    assert trans < 0.005 and rot < 2.0, (trans, rot)


def test_of_two_objects_of_the_noun_a_rollout_takes_the_one_most_like_a_demo(store: DemoStore) -> None:
    """The segmenter is surer of a flat box than of the box the demo was recorded with; MT3 retrieves
    with each and moves to the one whose best demo match scores higher."""
    T_true = se3.make_4dof(0.03, 0.02, 0.0, np.deg2rad(10.0))
    flat = (box_object((0.16, 0.16, 0.02), handle=False), se3.make_4dof(0.45, 0.25, 0.0, 0.0))
    obs = make_observation({"box": (BOX, T_true @ T_DEMO_BOX), "flat": flat, "distractor_0": DISTRACTOR})
    masks = [obs.masks["flat"], obs.masks["box"]]

    class Both:
        def segment(self, observation, object_name, prefer=None):
            return masks[prefer(masks)] if prefer else masks[0]

    plan = make_mt3_policy(store, **components(segmenter=Both(), recognizer="none")).reset(obs, "pick up the box")
    centre = plan.points_live_world.mean(0)
    assert np.linalg.norm(centre[:2] - (T_true @ T_DEMO_BOX)[:2, 3]) < 0.05
    trans, rot = _pose_error(plan.T_delta, T_true)
    assert trans < 0.006 and rot < 3.0, (trans, rot)
