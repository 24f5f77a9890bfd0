"""Episodes as hard as the paper's: drawn commands, perturbed grasps, same-category distractors,
receptacles fitted to their held objects."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.geometry import se3
from mt3.tasks.episode import GRASP_SHIFT, GRASP_TURN, make_episode, perturbed_grasp, teleport_arm
from mt3.tasks.suite import SuiteConfig, TaskSuite


def test_commands_are_drawn_per_episode_and_demos_keep_the_first():
    suite = TaskSuite(SuiteConfig(seed=0, skills=("press button",), n_instances=1, distractors=(0, 0)))
    task = suite[0]
    drawn = {make_episode(task, suite.scene_rng(task, k), render=False).command for k in range(12)}
    assert len(drawn) >= 2 and drawn <= set(task.skill.descriptions)
    assert make_episode(task, suite.scene_rng(task, 0), render=False, phrasing=0).command == task.description


def test_perturbed_grasp_stays_within_its_bounds():
    rng = np.random.default_rng(0)
    T = se3.make_4dof(0.0, 0.0, 0.08, 0.3)
    shifts, turns = [], []
    for _ in range(200):
        delta = se3.inverse(T) @ perturbed_grasp(T, rng)
        shifts.append(delta[2, 3])
        turns.append(np.arctan2(delta[0, 2], delta[2, 2]))     # about the TCP y axis
        np.testing.assert_allclose(delta[:2, 3], 0.0, atol=1e-12)
    assert max(np.abs(shifts)) <= GRASP_SHIFT and max(np.abs(turns)) <= GRASP_TURN + 1e-9
    assert np.ptp(shifts) > GRASP_SHIFT and np.ptp(turns) > GRASP_TURN


def _in_hand(task, suite, k):
    ep = make_episode(task, suite.scene_rng(task, k), render=False)
    try:
        return ep.T_tcp_held
    finally:
        ep.world.close()


@pytest.mark.parametrize("perturb", [True, False])
def test_held_objects_start_in_a_grasp_that_varies_only_when_perturbed(perturb):
    suite = TaskSuite(SuiteConfig(seed=0, skills=("insert peg into hole",), n_instances=1, distractors=(0, 0),
                                  perturb_grasp=perturb))
    task = suite[0]
    held = [_in_hand(task, suite, k) for k in range(3)]
    spread = max(se3.translation_distance(held[0], h) for h in held[1:])
    if perturb:
        assert spread > 0.002
    else:
        assert spread < 0.002


def test_some_scenes_hold_other_instances_of_the_targets_category():
    suite = TaskSuite(SuiteConfig(seed=0, skills=("press button",), n_instances=1))  # welded target
    assert not any(o.category == "button" for o in suite[0].make_scene(suite.scene_rng(suite[0], 0))[1:])
    task = TaskSuite(SuiteConfig(seed=0, skills=("pick up mug",), n_instances=1, same_category=1.0))[0]
    kin = [o for o in task.make_scene(np.random.default_rng(3))[1:] if o.category == "mug"]
    assert 1 <= len(kin) <= 2 and all(o.name.startswith("distractor_") for o in kin)


def test_holes_are_made_to_fit_their_pegs_within_two_millimetres():
    for task in TaskSuite(SuiteConfig(seed=0, skills=("insert peg into hole",), n_instances=5)):
        clearance = task.instance.params.hole_half - task.secondary.params.half_side
        assert 0.0 < clearance <= 0.002


def test_a_peg_in_its_hole_counts_only_once_released():
    suite = TaskSuite(SuiteConfig(seed=0, skills=("insert peg into hole",), n_instances=1, distractors=(0, 0),
                                  perturb_grasp=False))
    task = suite[0]
    ep = make_episode(task, suite.scene_rng(task, 0), render=False)
    hole = task.instance.params
    T_world_peg = ep.world.object_pose("hole") @ se3.make_4dof(0.0, 0.0, hole.floor + 0.0005, 0.0)
    teleport_arm(ep.world, ep.robot, T_world_peg @ se3.inverse(ep.T_tcp_held), carry="peg")
    ep.world.forward()
    assert ep.world.grasped("peg") and not ep.success()       # deep and aligned, but still held
    ep.robot.gripper("open")
    ep.robot.hold(15)
    assert ep.success()


def test_distractors_hide_at_most_thirty_percent_of_the_target():
    suite = TaskSuite(SuiteConfig(seed=0, skills=("pick up mug",), n_instances=1, distractors=(20, 20),
                                  same_category=1.0))
    task = suite[0]
    fractions = []
    for k in range(4):
        ep = make_episode(task, suite.scene_rng(task, k))
        try:
            fractions.append(ep.world.hidden_fraction("mug"))
            assert fractions[-1] == ep.info["hidden_fraction"] <= 0.3 + 1e-3
            assert ep.info["same_category"] == sum(o.category == "mug" for n, o in ep.world.objects.items() if n != "mug")
            assert 1 <= ep.info["same_category"] <= 2
        finally:
            ep.world.close()


def test_hidden_fraction_measures_what_a_distractor_hides():
    from mt3.sim.objects.base import BOX, add_geom
    from mt3.sim.scene import TABLE_HEIGHT, SceneObject
    from mt3.sim.world import build_world

    def block(half):
        return lambda body, prefix: add_geom(body, f"{prefix}box", BOX, half, (0, 0, half[2]))

    def hidden(x_wall):
        world = build_world([SceneObject("target", block((0.03, 0.03, 0.03)), se3.make_4dof(0.62, 0, TABLE_HEIGHT, 0)),
                             SceneObject("distractor_0", block((0.01, 0.15, 0.15)),
                                         se3.make_4dof(x_wall, 0.0, TABLE_HEIGHT, 0))])
        try:
            return world.hidden_fraction("target")
        finally:
            world.close()

    assert hidden(0.52) > 0.9          # a wall between the camera and the target
    assert hidden(0.85) == 0.0         # the same wall behind it
