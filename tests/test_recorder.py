"""Demos recorded on any robot while a person moves the arm (`mt3.data.recorder`, `mt3 demos record --robot`)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mt3.data.recorder import DemoRecorder, parse_description
from mt3.errors import ConfigError, InvalidDemo, UnknownSkillError
from mt3.tasks.demonstrator import drive, execute, go_to_start, world_keyframes
from mt3.tasks.episode import make_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite

sys.path.insert(0, str(Path(__file__).parent))


def _episode():
    suite = TaskSuite(SuiteConfig(seed=0, indices=(0,), skills=("open drawer",), distractors=(5, 6)))
    task = suite[0]
    return suite, task, make_episode(task, suite.scene_rng(task, 0), phrasing=0)


def test_the_recorder_reads_what_the_person_does_and_mt3_learns_from_it(tmp_path):
    """A scripted person drives the SimRobot; sampling once per control period, the recorder gets exactly
    the poses and gripper states the scripted demonstrator records, and MT3 succeeds from that demo."""
    from mt3.api import MT3
    from mt3.eval.evaluation import EpisodeSetup, evaluate_episode

    suite, task, ep = _episode()
    first = ep.world.capture()                  # at home: the arm does not hide the drawer
    traj = world_keyframes(task, ep.world.object_pose(task.target), ep.T_tcp_held)
    go_to_start(ep, traj)
    recorder = DemoRecorder(ep.robot, "open the drawer")
    assert (recorder.skill, recorder.object_name) == ("open drawer", "drawer")
    recorder.start(first)
    state = ep.world.get_state()
    for k, _ in enumerate(drive(ep, traj), start=1):
        recorder.sample(t=k / 30.0)
    demo = recorder.stop()
    ep.world.set_state(state)                    # the scripted demonstrator, from the same start
    T_script, g_script = execute(ep, traj)
    assert ep.settle_and_check()
    ep.world.close()
    # (the same motion from a restored state: the IK's warm start differs by ~1e-5 m)
    assert demo.T_world_ee.shape == T_script.shape and np.allclose(demo.T_world_ee, T_script, atol=1e-3)
    assert np.array_equal(demo.gripper, g_script)
    assert demo.metadata["source"] == "recorded" and demo.mask.sum() > 50 and g_script.max() == 1.0
    mt3 = MT3(tmp_path / "store")
    mt3.add_demo(demo)
    record = evaluate_episode(mt3.policy(), "mt3", suite, task, 0, mt3.store, EpisodeSetup())
    assert record["success"], (record["failure"], record["error"])


def test_record_from_the_cli_with_a_robot_factory(tmp_path):
    from mt3.cli import app
    from mt3.data.store import DemoStore

    result = CliRunner().invoke(app, ["demos", "record", "--robot", "scripted_person:make_robot", "--description",
                                      "open the drawer", "--out", str(tmp_path / "s"), "--duration", "1.5"])
    assert result.exit_code == 0, result.output
    store = DemoStore(tmp_path / "s", create=False)
    (demo_id,) = store.list()
    demo = store.get(demo_id)
    assert demo.skill == "open drawer" and 30 <= demo.n <= 46 and abs(demo.duration - 1.5) < 0.2
    assert np.linalg.norm(demo.T_world_ee[-1, :3, 3] - demo.T_world_ee[0, :3, 3]) > 0.02   # the person moved it


def test_bad_recordings_are_refused():
    _, _, ep = _episode()
    with pytest.raises(ConfigError, match="gripper_state"):
        DemoRecorder(object(), "open the drawer")
    with pytest.raises(ConfigError, match="--object"):
        parse_description("place the mug in the bowl")
    assert parse_description("place the mug in the bowl", "bowl") == ("place mug in bowl", "bowl")
    with pytest.raises(UnknownSkillError):
        DemoRecorder(ep.robot, "make me breakfast")
    recorder = DemoRecorder(ep.robot, "open the drawer")
    with pytest.raises(ConfigError, match="start"):
        recorder.sample()
    recorder.start()
    with pytest.raises(InvalidDemo, match="samples"):
        recorder.stop()
    ep.world.close()
