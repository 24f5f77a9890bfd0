"""The four BC methods behind the Policy interface: train -> save -> load (identical actions), closed-
loop rollouts through the eval runner, and a BC interaction policy that tracks its demonstration."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import components  # noqa: E402

from mt3.data.store import DemoStore
from mt3.data.synthetic import synthetic_demo
from mt3.errors import ConfigError, ModelError
from mt3.geometry import se3
from mt3.policies.base import Action
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.policy import BCPhase, RolloutConfig, make_bc_bc
from mt3.policies.bc.train import build_dataset, train, train_methods, train_policy
from mt3.policies.registry import make_policy
from mt3.robot.protocol import MotionReport, Observation

BC_METHODS = ("mtact", "bc-bc", "bc-ret", "ret-bc")
TINY = dict(n_points=64, d_model=32, n_heads=2, enc_layers=1, dec_layers=1, vae_enc_layers=1, dim_feedforward=64,
            latent_dim=8, dropout=0.0, batch_size=16, steps=12, log_every=4, checkpoint_every=6,
            trajectories_per_demo=2, start_lo=(0.45, -0.15, 0.15), start_hi=(0.75, 0.65, 0.95),
            pointnet={"sa_npoints": [32, 8], "sa_radii": [0.05, 0.15], "sa_nsamples": [8, 8],
                      "sa_mlps": [[16, 32], [32, 32]], "global_dim": 32})


pytestmark = pytest.mark.usefixtures("torch_one_thread")


class KinematicRobot:
    """A test robot that reaches every servo / planned target exactly and sees a fixed scene."""

    control_hz = 30.0

    def __init__(self, demo, T_world_ee: np.ndarray):
        self.demo = demo
        self.T = np.asarray(T_world_ee, dtype=np.float64).copy()
        self.grip = 0.0
        self.servo_targets: list[np.ndarray] = []

    def ee_pose(self) -> np.ndarray:
        return self.T.copy()

    def servo(self, T_world_ee: np.ndarray) -> None:
        self.servo_targets.append(np.asarray(T_world_ee).copy())
        self.T = np.asarray(T_world_ee, dtype=np.float64).copy()

    def gripper(self, command: str) -> None:
        self.grip = 1.0 if command == "close" else 0.0

    def capture(self) -> Observation:
        d = self.demo
        return Observation(d.rgb, d.depth, d.K, d.T_world_cam, self.T.copy(), self.grip, {d.object_name: d.mask})

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        self.T = np.asarray(T_world_ee, dtype=np.float64).copy()
        return MotionReport(0.0, 0.0, 1, self.T.copy())


SHIFT = se3.make(np.eye(3), [0.6, 0.0, -0.1])  # synthetic scenes sit at the origin; move them onto the table


def _in_task_space(demo):
    return dataclasses.replace(demo, T_world_cam=SHIFT @ demo.T_world_cam, T_world_ee=SHIFT @ demo.T_world_ee)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    s = DemoStore(tmp_path_factory.mktemp("store") / "demos")

    encoder = components()["encoder"]
    for seed, skill in enumerate(["pick up mug", "pick up mug", "press button"]):
        s.add(_in_task_space(synthetic_demo(seed, skill=skill)), encoder=encoder)
    return s


@pytest.fixture(scope="module")
def embedder():
    from mt3.retrieval.text_embedding import TextEmbedder

    return TextEmbedder()


@pytest.fixture(scope="module")
def trained(store, embedder, tmp_path_factory):
    root = tmp_path_factory.mktemp("bc")
    return train_methods(BC_METHODS, store, root, BCConfig(**TINY), embedder=embedder, progress=False)


def _start_pose(demo) -> np.ndarray:
    return se3.make(demo.T_world_ee[0, :3, :3], demo.T_world_ee[0, :3, 3] + np.array([0.05, -0.03, 0.12]))


def _actions(policy, demo, n: int = 6) -> list[Action]:
    robot = KinematicRobot(demo, _start_pose(demo))
    policy.reset(robot.capture(), "pick up the mug")
    out = []
    for _ in range(n):
        a = policy.act(robot.capture())
        out.append(a)
        if a.done:
            break
        (robot.plan_to if a.mode == "plan" else robot.servo)(a.T_world_ee)
    return out


def test_train_writes_checkpoints_and_logs(trained):
    import json

    root = trained["mtact"].parent
    for phase in ("full", "alignment", "interaction"):  # three trainings serve all four methods
        assert (root / "policies" / f"{phase}.pt").is_file() and (root / "policies" / phase / "last.pt").is_file()
        rows = (root / "policies" / phase / "loss.csv").read_text().splitlines()
        assert rows[0].startswith("step,total") and len(rows) == 1 + TINY["steps"] // TINY["log_every"]
    roles = {"mtact": {"policy": "full"}, "bc-bc": {"alignment": "alignment", "interaction": "interaction"},
             "bc-ret": {"alignment": "alignment"}, "ret-bc": {"interaction": "interaction"}}
    for method, out in trained.items():
        info = json.loads((out / "method.json").read_text())
        assert info["method"] == method and info["skills"] == {"pick up mug": "mug", "press button": "button"}
        assert info["policies"] == {role: f"../policies/{phase}.pt" for role, phase in roles[method].items()}


@pytest.mark.parametrize("method", BC_METHODS)
def test_policy_save_load_round_trip_gives_identical_actions(method, trained, store, embedder):
    demo = store.get(store.list("pick up mug")[0])
    runs = [_actions(make_policy(method, store, **components(), checkpoint=trained[method], embedder=embedder), demo) for _ in range(2)]
    assert len(runs[0]) == len(runs[1]) > 0
    for a, b in zip(*runs):
        # Open3D's multi-threaded GICP (the Ret phase of ret-bc) may differ in the last bit; the BC nets may not.
        np.testing.assert_allclose(a.T_world_ee, b.T_world_ee, rtol=0, atol=1e-12)
        assert (a.gripper, a.mode, a.done) == (b.gripper, b.mode, b.done)
        assert np.isfinite(a.T_world_ee).all()


@pytest.mark.parametrize("method", BC_METHODS)
def test_closed_loop_rollout_through_eval_runner(method, trained, store, embedder):
    from mt3.eval.rollout import run_policy

    demo = store.get(store.list("pick up mug")[0])
    robot = KinematicRobot(demo, _start_pose(demo))
    rollout = RolloutConfig(max_speed_m_s=0.06)
    policy = make_policy(method, store, **components(), checkpoint=trained[method], embedder=embedder, rollout=rollout)
    result = run_policy(policy, robot, "pick up the mug", max_steps=40)
    assert result.error_stage in (None, "execution"), result.error
    assert result.n_steps > 0 and result.plan.object_name == "mug"
    # BC servo targets respect the speed limit (one control period each)
    steps = [np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip(robot.servo_targets, robot.servo_targets[1:])]
    if method != "bc-ret":  # replay follows the demo's own speed
        assert max(steps, default=0.0) <= 0.06 / 30.0 + 1e-6


def test_resume_continues_from_last_checkpoint(store, embedder, tmp_path):
    import shutil

    cfg = BCConfig(**{**TINY, "steps": 6})
    out = train("ret-bc", store, tmp_path / "m", cfg, embedder=embedder, progress=False)
    assert out == tmp_path / "m" / "ret-bc"
    state = tmp_path / "m" / "policies" / "interaction" / "last.pt"
    shutil.copy(state, tmp_path / "step6.pt")
    assert torch.load(state, weights_only=True)["step"] == 6
    train("ret-bc", store, tmp_path / "m", cfg.replace(steps=10), embedder=embedder, progress=False, resume=True)
    log = state.parent / "loss.csv"
    assert [r.split(",")[0] for r in log.read_text().splitlines()[1:]] == ["4", "6", "8", "10"]
    weights_10 = torch.load(state.parent.with_suffix(".pt"), weights_only=True)["state_dict"]
    # a run that died after its step-6 checkpoint: resuming drops the later log rows and redoes them
    shutil.copy(tmp_path / "step6.pt", state)
    train("ret-bc", store, tmp_path / "m", cfg.replace(steps=10), embedder=embedder, progress=False, resume=True)
    assert [r.split(",")[0] for r in log.read_text().splitlines()[1:]] == ["4", "6", "8", "10"]
    again = torch.load(state.parent.with_suffix(".pt"), weights_only=True)["state_dict"]
    for name, value in weights_10.items():  # the RNG state is restored too: the same result
        torch.testing.assert_close(again[name], value)
    with pytest.raises(ModelError, match="another BC config"):  # resuming needs the same recipe
        train("ret-bc", store, tmp_path / "m", cfg.replace(lr=1e-2), embedder=embedder, progress=False)


def test_factories_need_a_matching_checkpoint(store, trained, embedder):
    seg = components()["segmenter"]
    with pytest.raises(ConfigError, match="mt3 train --method bc-bc"):
        make_bc_bc(store, segmenter=seg, embedder=embedder)
    with pytest.raises(ModelError, match="trained for method"):
        make_bc_bc(store, segmenter=seg, checkpoint=trained["mtact"], embedder=embedder)
    with pytest.raises(ConfigError, match="segmenter passed in"):
        make_bc_bc(store, checkpoint=trained["bc-bc"], embedder=embedder)


def test_bc_interaction_tracks_its_demonstration(store, embedder, tmp_path):
    """Overfit one demo, then run the BC phase closed loop from its first pose: it follows the
    demonstrated path, closes the gripper, and its terminal output stops it at the end."""

    demo = store.get(store.list("press button")[0])
    cfg = BCConfig(**{**TINY, "phase": "interaction", "steps": 180, "batch_size": 16, "kl_weight": 0.1, "lr": 2e-3,
                      "perturb_trans_m": 0.002, "perturb_rot_deg": 1.0, "point_noise_m": 0.0, "drop_prob": 0.0})
    from mt3.policies.bc.dataset import DemoSource

    ds = build_dataset([DemoSource.from_demo(demo)], cfg, embedder, 0)
    model = train_policy(ds, tmp_path / "interaction", progress=False)
    phase = BCPhase(model, role="interaction", skills={"press button": "button"},
                    segmenter=components()["segmenter"], embedder=embedder,
                    rollout=RolloutConfig(max_speed_m_s=0.1, max_ang_speed_rad_s=2.0, gripper_settle_steps=2))
    robot = KinematicRobot(demo, demo.T_world_ee[0])
    from mt3.policies.base import Plan

    plan = Plan(method="test", command=demo.description)
    phase.reset(robot.capture(), demo.description, plan)
    assert plan.object_name == "button"
    closed_at = None
    for step in range(300):
        a = phase.act(robot.capture())
        if a is None:
            break
        robot.servo(a.T_world_ee)
        if a.gripper >= 0.5 and closed_at is None:
            closed_at = robot.T.copy()
    else:
        pytest.fail("the terminal output never fired")
    end = demo.T_world_ee[-1]
    assert se3.translation_distance(robot.T, end) < 0.015
    assert se3.rotation_distance(robot.T, end) < 0.15
    # the gripper closed near where the demo closed it
    first_closed = demo.T_world_ee[int(np.argmax(demo.gripper >= 0.5))]
    assert closed_at is not None and se3.translation_distance(closed_at, first_closed) < 0.02


@pytest.mark.parametrize("method", ["mtact", "bc-bc", "bc-ret"])
def test_episode_starting_outside_the_training_box_enters_it_first(method, trained, store, embedder):
    demo = store.get(store.list("pick up mug")[0])
    home = se3.make(demo.T_world_ee[0, :3, :3], [-0.1, -0.55, 0.315])  # the sim's home: beside the table
    robot = KinematicRobot(demo, home)
    policy = make_policy(method, store, **components(), checkpoint=trained[method], embedder=embedder)
    policy.reset(robot.capture(), "pick up the mug")
    first = policy.act(robot.capture())
    assert first.mode == "plan"
    np.testing.assert_allclose(first.T_world_ee[:3, 3], [0.45, -0.15, 0.315])
    np.testing.assert_allclose(first.T_world_ee[:3, :3], home[:3, :3])
    robot.plan_to(first.T_world_ee)
    assert policy.act(robot.capture()).mode == "servo"
