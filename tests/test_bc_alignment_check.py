"""The offline closed-loop alignment check: an analytic policy that steers to the goal reaches it; one
aimed 2 cm off does not; one that never fires its terminal output runs out of queries."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from mt3.errors import ConfigError
from mt3.geometry import se3
from mt3.policies.bc.alignment_check import check_alignment, summarise
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.dataset import DemoSource

OBJECT = np.array([0.6, 0.1, 0.02])
GOAL_OFFSET = np.array([0.0, 0.0, 0.12])   # the demo starts 12 cm above the object, gripper as the world


class SteerToGoal(nn.Module):
    """Sees the one-point object cloud in its EE frame and steps (<= 1 cm) to object + `aim`; with no
    rotation in the starts (yaw and tilt ranges 0) the EE frame stays the world's, so this is exact."""

    def __init__(self, aim: np.ndarray, fires: bool = True):
        super().__init__()
        self.config = BCConfig(phase="alignment", start_lo=(0.4, -0.2, 0.3), start_hi=(0.7, 0.3, 0.5),
                               start_yaw_range_deg=0.0, start_tilt_deg=0.0)
        self.aim, self.fires = torch.as_tensor(aim, dtype=torch.float32), fires
        self.unused = nn.Parameter(torch.zeros(1))   # a device to put inputs on

    def predict(self, points_ee, history, text):
        to_goal = points_ee[0].mean(0) + self.aim
        dist = float(to_goal.norm())
        step = to_goal * min(1.0, 0.01 / max(dist, 1e-12))
        rel = torch.zeros(1, 3, 6)
        rel[0, :, :3] = step
        term = torch.zeros(1, 3)   # as labelled: [at the goal, the next pose is the goal, ...]
        if self.fires:
            term[0, 0], term[0, 1:] = float(dist < 1e-4), float(dist <= 0.01)
        return rel, torch.zeros(1, 3), term


class _Embedder:
    def embed(self, texts):
        return np.ones((len(texts), 384), dtype=np.float32)


def _source() -> DemoSource:
    T = np.stack([se3.make(np.eye(3), OBJECT + GOAL_OFFSET - [0, 0, 0.01 * i]) for i in range(5)])
    return DemoSource(T, np.zeros(5), OBJECT[None].repeat(8, axis=0), "pick up the cube", "pick up cube", "cube")


def test_a_policy_that_steers_to_the_goal_reaches_it():
    rollouts = check_alignment(SteerToGoal(GOAL_OFFSET), [_source()], _Embedder(), n=4, seed=1)
    assert all(r.reached and r.final_m < 1e-4 and r.start_m > 0.1 for r in rollouts)
    assert summarise(rollouts)["reached"] == 1.0


def test_a_policy_aimed_two_cm_off_terminates_but_does_not_reach():
    rollouts = check_alignment(SteerToGoal(GOAL_OFFSET + [0.02, 0, 0]), [_source()], _Embedder(), n=4, seed=1)
    assert all(r.terminated and not r.reached and r.final_m == pytest.approx(0.02, abs=1e-4) for r in rollouts)


def test_a_policy_that_never_fires_runs_out_of_queries():
    rollouts = check_alignment(SteerToGoal(GOAL_OFFSET, fires=False), [_source()], _Embedder(), n=2, max_queries=30)
    assert all(not r.terminated and r.queries == 30 and not r.reached for r in rollouts)


def test_only_alignment_policies_are_checked():
    model = SteerToGoal(GOAL_OFFSET)
    model.config = model.config.replace(phase="interaction")
    with pytest.raises(ConfigError, match="alignment policy"):
        check_alignment(model, [_source()], _Embedder())


class TurnBack(SteerToGoal):
    """Turns a fixed 2 degrees a step about its EE z, one way or the other (the EE z points down)."""

    def __init__(self, sign: float):
        super().__init__(GOAL_OFFSET)
        self.sign = sign

    def predict(self, points_ee, history, text):
        rel, grip, term = super().predict(points_ee, history, text)
        rel[0, :, 5] = self.sign * np.deg2rad(2.0)
        return rel, grip, term


def test_the_yaw_probe_tells_a_policy_that_turns_back_from_one_that_does_not():
    from mt3.policies.bc.alignment_check import turns_towards_goal

    # a goal gripper-down (EE z = -world z): turning about EE +z turns about world -z
    T = np.stack([se3.make(np.diag([1.0, -1.0, -1.0]), OBJECT + GOAL_OFFSET - [0, 0, 0.01 * i]) for i in range(5)])
    src = DemoSource(T, np.zeros(5), OBJECT[None].repeat(8, axis=0), "pick up the cube", "pick up cube", "cube")
    always = turns_towards_goal(TurnBack(1.0), [src], _Embedder(), yaws_deg=(30,))
    assert always == {0.05: 1.0, 0.2: 1.0}
    assert turns_towards_goal(TurnBack(1.0), [src], _Embedder(), yaws_deg=(-30, 30)) == {0.05: 0.5, 0.2: 0.5}
