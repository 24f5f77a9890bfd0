"""The public API: `MT3(store).add_demo / plan / policy / skills`, driven on a non-simulated Robot."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import box_object, make_demo, make_observation  # noqa: E402

from mt3 import MT3, DemoStore  # noqa: E402
from mt3.errors import InvalidDemo  # noqa: E402
from mt3.eval.rollout import run_policy  # noqa: E402
from mt3.geometry import se3  # noqa: E402
from mt3.policies.base import Policy  # noqa: E402
from mt3.robot.protocol import MotionReport, Observation, Robot  # noqa: E402

DRAWER = box_object((0.10, 0.20, 0.12))
T_DEMO = se3.make_4dof(0.62, 0.0, 0.0, 0.1)


class KinematicRobot:
    """A Robot with a perfect controller over a static synthetic scene (the EE moves exactly as commanded)."""

    control_hz = 30.0

    def __init__(self, scene):
        self.scene = scene
        self.T_world_ee = se3.make(np.diag([1.0, -1.0, -1.0]), [0.3, 0.0, 0.5])
        self.grip = 0.0
        self.trace: list[tuple[str, np.ndarray]] = []

    def ee_pose(self) -> np.ndarray:
        return self.T_world_ee.copy()

    def servo(self, T_world_ee: np.ndarray) -> None:
        self.T_world_ee = np.array(T_world_ee)
        self.trace.append(("servo", self.T_world_ee))

    def gripper(self, command: str) -> None:
        self.grip = 1.0 if command == "close" else 0.0
        self.trace.append((command, self.T_world_ee))

    def capture(self) -> Observation:
        obs = make_observation(self.scene, T_world_ee=self.T_world_ee)
        obs.gripper = self.grip
        return obs

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        self.T_world_ee = np.array(T_world_ee)
        self.trace.append(("plan", self.T_world_ee))
        return MotionReport(0.0, 0.0, 2, self.T_world_ee.copy())


@pytest.fixture()
def mt3(tmp_path: Path) -> MT3:
    m = MT3(DemoStore(tmp_path / "store"))
    m.add_demo(make_demo("open drawer", "drawer", DRAWER, T_DEMO, description="open the drawer"))
    return m


def test_add_demo_and_skills(mt3: MT3, tmp_path: Path) -> None:
    assert mt3.skills() == ["open drawer"]
    demo = make_demo("close drawer", "drawer", DRAWER, T_DEMO)
    demo_id = mt3.add_demo(demo)
    assert demo_id in mt3.store and mt3.skills() == ["close drawer", "open drawer"]
    assert mt3.store.embedding(demo_id) is not None
    assert mt3.store.encoder(demo_id) == mt3.encoder.name
    demo.gripper = demo.gripper * 2.0  # invalid: > 1
    with pytest.raises(InvalidDemo):
        mt3.add_demo(demo)
    assert MT3(tmp_path / "store").skills() == ["close drawer", "open drawer"]  # a path works too


def test_plan_moves_alignment_with_object(mt3: MT3) -> None:
    T_true = se3.make_4dof(-0.05, 0.06, 0.0, np.deg2rad(20.0))
    obs = make_observation({"drawer": (DRAWER, T_true @ T_DEMO)})
    plan = mt3.plan(obs, "Open the drawer.")
    demo = mt3.store.get(plan.demo_id)
    assert plan.skill == "open drawer" and plan.object_name == "drawer"
    assert se3.translation_distance(plan.T_delta, T_true) < 0.005
    assert np.rad2deg(se3.rotation_distance(plan.T_delta, T_true)) < 2.0
    assert se3.translation_distance(plan.T_world_ee_align, T_true @ demo.T_world_ee[0]) < 0.008
    summary = json.loads(json.dumps(plan.to_json()))  # the explanation is JSON-serialisable
    assert summary["demo_id"] == plan.demo_id and len(summary["T_world_ee_align"]) == 4
    assert set(summary["timings"]) >= {"language", "segment", "embed", "retrieve", "pose", "decision"}


def test_policy_runs_on_any_robot(mt3: MT3) -> None:
    T_true = se3.make_4dof(0.04, -0.03, 0.0, np.deg2rad(-15.0))
    robot = KinematicRobot({"drawer": (DRAWER, T_true @ T_DEMO)})
    assert isinstance(robot, Robot)
    policy = mt3.policy()
    assert isinstance(policy, Policy)
    rollout = run_policy(policy, robot, "open the drawer")
    assert rollout.completed, rollout.error
    demo = mt3.store.get(rollout.plan.demo_id)
    assert [kind for kind, _ in robot.trace].count("plan") == 1
    assert robot.trace[0][0] == "plan"
    # one planned alignment + N-1 replay steps + the periods the replay's slowing to the limits added
    # (the synthetic demo turns from its descent into its lift in one period: test_retiming)
    assert rollout.n_steps == demo.n + rollout.plan.extras["replay_slowed_steps"]
    # The gripper closed once, at the demo's grasp step.
    closes = [i for i, (kind, _) in enumerate(robot.trace) if kind == "close"]
    assert len(closes) == 1 and robot.grip == 1.0
    assert se3.translation_distance(robot.ee_pose(), T_true @ demo.T_world_ee[-1]) < 0.012


def test_components_by_name() -> None:
    """Perception components can be named (configs, CLI); unknown names fail with the choices."""
    import pytest

    from mt3.api import default_components
    from mt3.errors import ConfigError
    from mt3.eval.runner import BenchConfig
    from mt3.perception.learned import LearnedGeometryEncoder, LearnedPoseEstimator
    from mt3.perception.pose import RegistrationPoseEstimator

    parts = default_components("learned", "learned")
    assert isinstance(parts["encoder"], LearnedGeometryEncoder) and isinstance(parts["estimator"], LearnedPoseEstimator)
    assert isinstance(default_components()["estimator"], LearnedPoseEstimator)
    assert isinstance(default_components(estimator="registration")["estimator"], RegistrationPoseEstimator)
    with pytest.raises(ConfigError, match="voxel, learned"):
        default_components("pointnet")
    with pytest.raises(ConfigError, match="registration, learned"):
        BenchConfig(estimator="icp")


def _moved(item, G: np.ndarray):
    """A demo or observation of the same scene in a world frame moved by G (robot base, camera and
    objects together): the images are unchanged, every world-frame pose is G @ pose."""
    import dataclasses

    return dataclasses.replace(item, T_world_cam=G @ item.T_world_cam, T_world_ee=G @ item.T_world_ee)


def test_a_rigidly_moved_world_gives_the_same_decisions(tmp_path: Path) -> None:
    """Invariance: the whole world moved by G (1.3 m, -0.8 m, +0.45 m, turned 90 deg) with the same
    demos gives the same retrieved demo and a conjugated T_delta, with no configuration beyond the
    demos (the workspace is derived from them)."""
    G = se3.make_4dof(1.3, -0.8, 0.45, np.pi / 2)
    demos = [make_demo("open drawer", "drawer", DRAWER, T, description="open the drawer", k=k)
             for k, T in enumerate([T_DEMO, se3.make_4dof(0.50, 0.18, 0.0, -0.4), se3.make_4dof(0.72, -0.2, 0.0, 0.5)])]
    home, moved = MT3(DemoStore(tmp_path / "home")), MT3(DemoStore(tmp_path / "moved"))
    home.add_demos(demos)
    moved.add_demos([_moved(d, G) for d in demos])
    assert np.allclose(moved.workspace.size[[1, 0, 2]], home.workspace.size, atol=1e-3)
    T_true = se3.make_4dof(-0.04, 0.05, 0.0, np.deg2rad(15.0))
    obs = make_observation({"drawer": (DRAWER, T_true @ T_DEMO)})
    a, b = home.plan(obs, "open the drawer"), moved.plan(_moved(obs, G), "open the drawer")
    index = {d: home.store.get(d).metadata["k"] for d in home.store.list()}
    assert index[a.demo_id] == moved.store.get(b.demo_id).metadata["k"] == 0
    assert np.allclose([s for _, s in a.topk], [s for _, s in b.topk], atol=5e-3)   # the same embedding space
    # the pose estimate is invariant up to its own discretisation (voxel grids are not moved with
    # the world), a few millimetres here
    conj = G @ a.T_delta @ se3.inverse(G)
    assert se3.translation_distance(b.T_delta, conj) < 0.01 and np.degrees(se3.rotation_distance(b.T_delta, conj)) < 1.0
    assert se3.translation_distance(b.T_world_ee_align, G @ a.T_world_ee_align) < 0.01


def test_the_workspace_grows_with_the_demos_or_is_given(tmp_path: Path) -> None:
    from mt3.robot.workspace import Workspace

    m = MT3(DemoStore(tmp_path / "grow"))
    assert m.workspace is None and m.encoder is None
    m.add_demo(make_demo("open drawer", "drawer", DRAWER, T_DEMO))
    first = m.workspace
    far = _moved(make_demo("close drawer", "drawer", DRAWER, T_DEMO), se3.make_4dof(2.0, 1.0, 0.3, 0.0))  # far outside it
    demo_id = m.add_demo(far)
    assert m.workspace.contains(m.store.points(demo_id)).all() and not first.contains(m.store.points(demo_id)).all()
    assert m.store.encoder_names() == {m.encoder.name}                   # every demo re-embedded
    given = Workspace((0.0, -1.0, -0.5), (1.5, 1.0, 1.0))
    fixed = MT3(DemoStore(tmp_path / "given"), workspace=given)
    fixed.add_demo(make_demo("open drawer", "drawer", DRAWER, T_DEMO))
    fixed.add_demo(far)                                                   # embedded by its shape alone
    assert fixed.workspace == given and fixed.store.encoder_names() == {fixed.encoder.name}
