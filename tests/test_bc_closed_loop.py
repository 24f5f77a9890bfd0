"""Closed-loop BC: the object track a demo records, the per-waypoint clouds BC trains on, and a policy
that re-segments a fresh image before each decision (and renders nothing in between)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import components  # noqa: E402
from test_bc_policy import TINY, KinematicRobot, _in_task_space  # noqa: E402

from mt3.data.synthetic import synthetic_demo
from mt3.data.track import ObjectTrack, load_tracks, save_tracks
from mt3.errors import InvalidPointCloud, SegmentationFailed, StoreError
from mt3.geometry import se3
from mt3.policies.base import Plan
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.dataset import BCDataset, DemoSource
from mt3.policies.bc.model import BCModel
from mt3.policies.bc.policy import BCPhase, BCPolicy, RolloutConfig

pytestmark = pytest.mark.usefixtures("torch_one_thread")


def _cloud(z: float, n: int = 40, seed: int = 0) -> np.ndarray:
    return (np.random.default_rng(seed).uniform(-0.02, 0.02, (n, 3)) + [0.6, 0.0, z]).astype(np.float32)


def test_a_track_gives_each_sample_the_latest_frame_and_survives_a_round_trip(tmp_path):
    track = ObjectTrack(np.array([0, 3, 9]), [_cloud(0.0), _cloud(0.1), _cloud(0.2)])
    assert track.frame_at(np.array([0, 1, 2, 3, 8, 9, 40])).tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert ObjectTrack(np.array([5]), [_cloud(0.0)]).frame_at(np.array([0, 5])).tolist() == [0, 0]
    save_tracks(tmp_path / "tracks", {"demo-a": track})
    back = load_tracks(tmp_path / "tracks")["demo-a"]
    assert back.steps.tolist() == [0, 3, 9]
    for a, b in zip(back.clouds, track.clouds):
        np.testing.assert_array_equal(a, b)
    assert load_tracks(tmp_path / "none") == {}


def test_a_bad_or_corrupt_track_is_refused(tmp_path):
    with pytest.raises(InvalidPointCloud, match="one cloud per step"):
        ObjectTrack(np.array([0, 3]), [_cloud(0.0)])
    with pytest.raises(InvalidPointCloud, match="increasing"):
        ObjectTrack(np.array([3, 3]), [_cloud(0.0), _cloud(0.1)])
    nan = _cloud(0.0)
    nan[2, 1] = np.nan
    with pytest.raises(InvalidPointCloud, match="NaN"):
        ObjectTrack(np.array([0]), [nan])
    path = ObjectTrack(np.array([0]), [_cloud(0.0)]).save(tmp_path / "t.npz")
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(StoreError, match="cannot read object track"):
        ObjectTrack.load(path)


def _source(track: ObjectTrack | None) -> DemoSource:
    """A 41-sample straight 2 cm/sample lift with the gripper closing at sample 20; first frame at z=0."""
    T = np.stack([se3.make(np.eye(3), [0.6, 0.0, 0.1 + 0.02 * i]) for i in range(41)])
    grip = (np.arange(41) >= 20).astype(np.float64)
    return DemoSource(T, grip, _cloud(0.0), "pick up the mug", "pick up mug", "mug", track)


@pytest.mark.parametrize("closed_loop", [True, False])
def test_interaction_samples_see_the_cloud_of_their_waypoint(closed_loop):
    track = ObjectTrack(np.array([0, 24]), [_cloud(0.0), _cloud(0.5)])   # the object lifted by sample 24
    cfg = BCConfig(**{**TINY, "phase": "interaction", "closed_loop": closed_loop})
    ds = BCDataset([_source(track)], cfg, np.zeros((1, cfg.text_dim), np.float32), ["pick up the mug"],
                   np.random.default_rng(0))
    sample_z = ds.poses[ds.cur][:, 2, 3]    # each row's waypoint height (0.1 + 0.02 x sample index)
    cloud_z = np.array([ds.clouds[c][:, 2].mean() for c in ds.cloud])
    lifted = sample_z >= 0.1 + 0.02 * 24 - 1e-9
    assert lifted.any() and (~lifted).any()
    if closed_loop:
        np.testing.assert_allclose(cloud_z[lifted], 0.5, atol=0.01)
        np.testing.assert_allclose(cloud_z[~lifted], 0.0, atol=0.01)
    else:   # the first frame throughout
        np.testing.assert_allclose(cloud_z, 0.0, atol=0.01)


def test_synthetic_alignment_keeps_the_first_frame_and_full_joins_the_track():
    track = ObjectTrack(np.array([0, 24]), [_cloud(0.3), _cloud(0.5)])
    text = np.zeros((1, 384), np.float32)
    for phase, heights in (("alignment", {0.0}), ("full", {0.0, 0.3, 0.5})):
        cfg = BCConfig(**{**TINY, "phase": phase})
        ds = BCDataset([_source(track)], cfg, text, ["pick up the mug"], np.random.default_rng(0))
        seen = {round(float(ds.clouds[c][:, 2].mean()), 1) for c in np.unique(ds.cloud)}
        assert seen == heights


class MovingScene(KinematicRobot):
    """The kinematic test robot whose scene rises by `lift` m (the camera moves, so every world point
    does) from capture number `after` on; counts its captures."""

    def __init__(self, demo, T_world_ee, after: int, lift: float = 0.1):
        super().__init__(demo, T_world_ee)
        self.after, self.lift, self.captures = after, lift, 0

    def capture(self):
        self.captures += 1
        obs = super().capture()
        if self.captures > self.after:
            obs.T_world_cam = se3.make(np.eye(3), [0.0, 0.0, self.lift]) @ obs.T_world_cam
        return obs


def _model(closed_loop: bool = True) -> BCModel:
    import torch

    torch.manual_seed(0)
    return BCModel(BCConfig(**{**TINY, "phase": "interaction", "closed_loop": closed_loop})).eval()


def _queried_heights(phase: BCPhase) -> list[float]:
    """Spy on the phase: the world-frame cloud height at each network query."""
    heights: list[float] = []
    query = phase.query

    def spy(T):
        heights.append(float(phase._points_world[:, 2].mean()))
        return query(T)

    phase.query = spy
    return heights


@pytest.mark.parametrize("cloud_update", [None, "once"])
def test_closed_loop_bc_reads_the_moved_object_at_its_next_decision(cloud_update):
    from mt3.eval.rollout import run_policy

    demo = _in_task_space(synthetic_demo(0, skill="pick up mug"))
    robot = MovingScene(demo, demo.T_world_ee[0], after=6)
    rollout = RolloutConfig(max_speed_m_s=0.03, max_steps_per_waypoint=4, terminal_threshold=0.999999,
                            cloud_update=cloud_update)
    phase = BCPhase(_model(), role="interaction", skills={"pick up mug": "mug"},
                    segmenter=components()["segmenter"], embedder=_Embedder(), rollout=rollout)
    assert phase.rollout.cloud_update == (cloud_update or "every_step")   # None: as trained (closed loop)
    heights = _queried_heights(phase)
    policy = BCPolicy("mtact", phase, closed_loop=True)
    result = run_policy(policy, robot, "pick up the mug", max_steps=60)
    assert result.n_steps == 60 and len(heights) >= 4
    first = heights[0]
    if cloud_update is None:
        assert max(heights) == pytest.approx(first + 0.1, abs=0.01)   # a decision after the move saw it
        assert robot.captures < result.n_steps   # no image while it only interpolates
    else:
        assert heights == [first] * len(heights)


class _Embedder:
    def embed(self, texts):
        return np.zeros((len(texts), 384), np.float32)


def test_decisions_ask_for_an_image_and_interpolation_does_not():
    demo = _in_task_space(synthetic_demo(0, skill="pick up mug"))
    robot = KinematicRobot(demo, demo.T_world_ee[0])
    phase = BCPhase(_model(), role="interaction", skills={"pick up mug": "mug"}, segmenter=components()["segmenter"],
                    embedder=_Embedder(), rollout=RolloutConfig(max_speed_m_s=0.01, terminal_threshold=0.999999))
    plan = Plan(method="test", command="pick up the mug")
    phase.reset(robot.capture(), "pick up the mug", plan)
    observes, queries = [], []
    for _ in range(30):
        before = phase.n_queries
        action = phase.act(robot.capture())
        queries.append(phase.n_queries > before)
        observes.append(action.observe)
        robot.servo(action.T_world_ee)
    # every query but the first follows a step that asked for an image
    assert all(observes[i - 1] for i, q in enumerate(queries) if q and i > 0)
    assert not all(observes)


def test_a_scripted_demo_records_the_mug_rising_in_its_track():
    from mt3.tasks.demonstrator import record_demo, record_tracked_demo
    from mt3.tasks.suite import SuiteConfig, TaskSuite

    suite = TaskSuite(SuiteConfig(seed=0, skills=("pick up mug",), indices=(0,)))
    task = next(iter(suite))
    plain = record_demo(task, suite.scene_rng(task, 0))
    demo, track = record_tracked_demo(task, suite.scene_rng(task, 0), track_every=3)
    np.testing.assert_array_equal(demo.T_world_ee, plain.T_world_ee)   # tracking does not change the demo
    assert set(np.diff(track.steps)) <= {3, 6, 9} and track.steps[-1] >= demo.n - 4
    heights = np.array([c[:, 2].mean() for c in track.clouds])
    assert heights[-1] - heights[0] > 0.05   # picked up
    assert abs(heights[1] - heights[0]) < 0.005   # still on the table while the gripper approaches


def test_a_run_records_tracks_only_when_it_trains_closed_loop_bc():
    from mt3.errors import ConfigError
    from mt3.eval.runner import BenchConfig, tracks_needed

    assert tracks_needed(BenchConfig(methods=("mt3", "mtact")))
    assert not tracks_needed(BenchConfig(methods=("mt3",)))
    assert not tracks_needed(BenchConfig(methods=("mt3", "mtact"), checkpoints={"mtact": "trained/elsewhere"}))
    assert not tracks_needed(BenchConfig(methods=("mtact",), bc={"closed_loop": False}))
    with pytest.raises(ConfigError, match="unknown BCConfig keys"):   # a wrong recipe fails before any demo
        BenchConfig(methods=("mtact",), bc={"epoch": 3})


@pytest.mark.parametrize("terminal, ends", [([0.0, 0.9, 1.0], True), ([0.0, 0.1, 1.0], False)])
def test_a_phase_ends_on_reaching_the_pose_its_chunk_calls_the_last(terminal, ends):
    """terminal[1] >= threshold: the chunk's first pose is the trajectory's last, so the phase ends once
    it is reached, with no further query; below it, the phase queries again."""
    demo = _in_task_space(synthetic_demo(0, skill="pick up mug"))
    robot = KinematicRobot(demo, demo.T_world_ee[0])
    phase = BCPhase(_model(), role="interaction", skills={"pick up mug": "mug"}, segmenter=components()["segmenter"],
                    embedder=_Embedder(), rollout=RolloutConfig(max_speed_m_s=0.03))
    phase.reset(robot.capture(), "pick up the mug", Plan(method="test", command="pick up the mug"))
    goal = se3.make(np.eye(3), [0.0, 0.0, 0.004]) @ demo.T_world_ee[0]

    def scripted(T):
        phase.n_queries += 1
        return np.stack([goal] * 3), np.zeros(3), np.asarray(terminal)

    phase.query = scripted
    actions = []
    for _ in range(6):
        action = phase.act(robot.capture())
        if action is None:
            break
        actions.append(action)
        robot.servo(action.T_world_ee)
    reached = se3.translation_distance(robot.capture().T_world_ee, goal)
    assert reached <= phase.rollout.reach_tol_m and len(actions) >= 3   # it went to the last pose
    assert (action is None) == ends and (phase.n_queries == 1) == ends


class _HiddenTarget:
    """A segmenter that finds nothing: the target is hidden (e.g. under the gripper)."""

    def segment(self, observation, object_name):
        raise SegmentationFailed(f"object {object_name!r} covers 0 pixels")


def test_an_interaction_phase_over_a_hidden_target_starts_from_the_episodes_earlier_cloud():
    demo = _in_task_space(synthetic_demo(0, skill="pick up mug"))
    obs = KinematicRobot(demo, demo.T_world_ee[0]).capture()
    phase = BCPhase(_model(), role="interaction", skills={"pick up mug": "mug"}, segmenter=_HiddenTarget(),
                    embedder=_Embedder())
    earlier = demo.points_world(0.005)
    plan = Plan(method="ret-bc", command="pick up the mug", points_live_world=earlier)
    phase.reset(obs, "pick up the mug", plan)
    assert phase._points_world is earlier
    with pytest.raises(SegmentationFailed):   # nothing seen before either: no cloud to act on
        phase.reset(obs, "pick up the mug", Plan(method="ret-bc", command="pick up the mug"))
