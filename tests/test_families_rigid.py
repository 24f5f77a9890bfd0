"""The rigid macro families (stack, place next to, hang, push, pull, reorient, remove, shake,
sharpen, light, swipe): each predicate passes its scripted demonstration and fails a scripted
near-miss -- the same rollout with one thing wrong (3 cm short, not released, 2 cm from the
wick, stopped half way, ...). Rollouts run without rendering, one scene each."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from mt3.sim.objects import CATEGORIES, make_instance, special_library
from mt3.tasks.demonstrator import execute, go_to_start, world_keyframes
from mt3.tasks.episode import make_episode
from mt3.tasks.families.common import touched_geoms
from mt3.tasks.family import CLOSED, OPEN, Keyframe, shift
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite

MACROS = {"stack": 3, "hang": 2, "push": 2, "pull": 2, "reorient": 1, "remove": 8, "shake": 1,
          "sharpen": 1, "light": 1, "swipe": 1}


def rollout(name: str, edit=None, params=None, scene: int = 0):
    """Run skill `name`'s demonstration on instance 0 (keyframes changed by `edit(keys, target,
    held) -> keys`, target params by `params(p) -> p`); returns (episode, success after 1 s)."""
    task = TaskSuite(SuiteConfig(seed=0, n_instances=1, skills=(name,), distractors=(0, 3)))[0]
    if params is not None:
        task = dataclasses.replace(task, instance=dataclasses.replace(task.instance, params=params(task.instance.params)))
    if edit is not None:
        fam = task.skill.family
        demo = fam.demonstrator
        fam = dataclasses.replace(fam, demonstrator=lambda p, s, q: edit(demo(p, s, q), p, s))
        task = dataclasses.replace(task, skill=dataclasses.replace(task.skill, family=fam))
    ep = make_episode(task, np.random.default_rng(scene), render=False, phrasing=0)
    traj = world_keyframes(task, ep.world.object_pose(task.target), ep.T_tcp_held)
    go_to_start(ep, traj)
    execute(ep, traj)
    return ep, ep.settle_and_check()


def moved(keys, start: int, d) -> list[Keyframe]:
    """keys with those from index `start` on translated by d (target frame)."""
    return keys[:start] + [dataclasses.replace(k, T_obj_ee=shift(k.T_obj_ee, d)) for k in keys[start:]]


def never_open(keys, *_):
    return [dataclasses.replace(k, gripper=CLOSED) for k in keys]


def test_registry_has_the_rigid_micro_skills():
    count = {m: sum(s.macro == m for s in SKILLS.values()) for m in MACROS}
    assert all(count[m] >= n for m, n in MACROS.items()), count
    assert sum(s.family.name == "place_next_to" for s in SKILLS.values()) >= 3


def test_special_categories_are_deterministic_realistic_and_graspable():
    for name, cat in special_library.CATEGORIES.items():
        assert re.fullmatch(r"[a-z][a-z0-9_]*", name) and cat.n_instances >= 7
        a, b = make_instance(name, 3).params, make_instance(name, 3).params
        assert a == b and a != make_instance(name, 4).params
        p = make_instance(name, 0).params
        assert 0.0 < p.footprint_radius < 0.3 and 0.0 < p.height < 0.3
        if "graspable" in cat.tags or getattr(p, "handle", 0) or getattr(p, "base", "mat") != "mat":
            assert 0.0 < p.grasp_width <= 0.08


# ------------------------------------------------------------------ placements
@pytest.mark.parametrize("name", ["stack block on tea box", "place mug next to bowl"])
def test_placements_need_release(name):
    assert rollout(name)[1]
    assert not rollout(name, never_open)[1]          # still in the hand


def test_stack_needs_the_top():
    assert not rollout("stack block on tea box", lambda k, p, s: moved(k, 0, (0.0, 0.09, 0.0)))[1]  # beside it


def test_next_to_needs_to_be_near():
    assert not rollout("place mug next to bowl", lambda k, p, s: moved(k, 0, (0.0, 0.06, 0.0)))[1]  # 1 cm too far


# ------------------------------------------------------------------ hang
def test_hang_needs_the_hook_alone():
    assert rollout("hang ring on hook rack")[1]
    assert not rollout("hang ring on hook rack", never_open)[1]
    # released in front of the knob: it falls
    assert not rollout("hang ring on hook rack", lambda k, p, s: k[:1] + [dataclasses.replace(k[1], gripper=OPEN), k[-1]])[1]
    # a peg so low that the hanging ring also rests on the table (or the rack's base)
    ep, ok = rollout("hang ring on hook rack", params=lambda p: dataclasses.replace(p, peg_z=0.05, post_h=0.08))
    others = touched_geoms(ep.world, ep.task.secondary.category) - {"hook_rack/peg", "hook_rack/knob"}
    assert not ok and others


# ------------------------------------------------------------------ push / pull
def test_push_needs_the_zone():
    assert rollout("push box forward")[1]
    assert not rollout("push box forward", lambda k, p, s: moved(k, 2, (0.035, 0.0, 0.0)))[1]   # 3 cm short
    assert not rollout("push box forward", lambda k, p, s: moved(k, 2, (-0.04, 0.0, 0.0)))[1]   # past the zone


def test_pull_needs_the_distance():
    assert rollout("pull serving tray")[1]
    assert not rollout("pull serving tray", lambda k, p, s: moved(k, 2, (-0.05, 0.0, 0.0)))[1]  # 9 cm only


# ------------------------------------------------------------------ reorient / remove
def test_reorient_needs_upright_and_released():
    ep, ok = rollout("reorient lying can")
    assert ok
    assert not rollout("reorient lying can", never_open)[1]
    assert not rollout("reorient lying can", lambda k, p, s: k[:2])[1]          # picked, never turned


def test_remove_needs_the_item_lifted_clear_and_held():
    assert rollout("remove toast from toaster")[1]
    assert not rollout("remove toast from toaster", lambda k, p, s: moved(k, 2, (0.0, 0.0, -0.04)))[1]  # 1 cm over the rim
    assert not rollout("remove toast from toaster",
                       lambda k, p, s: k + [dataclasses.replace(k[-1], gripper=OPEN)])[1]   # let go: drops back


# ------------------------------------------------------------------ monitored skills
def test_shake_counts_full_cycles_of_enough_amplitude():
    assert rollout("shake salt shaker")[1]
    assert not rollout("shake salt shaker", lambda k, p, s: k[:3 + 5] + k[-1:])[1]     # 2 cycles only
    def small(keys, *_):   # swings scaled to +-3 cm about the lifted pose (keys[2])
        y0 = keys[2].T_obj_ee[1, 3]
        return keys[:3] + [moved([q], 0, (0.0, -0.4 * (q.T_obj_ee[1, 3] - y0), 0.0))[0] for q in keys[3:]]

    assert not rollout("shake salt shaker", small)[1]


def test_sharpen_needs_depth_and_a_half_turn():
    assert rollout("sharpen pencil with sharpener")[1]
    assert not rollout("sharpen pencil with sharpener", lambda k, p, s: moved(k, 0, (0.0, 0.0, 0.012)))[1]  # 1 cm in
    assert not rollout("sharpen pencil with sharpener", lambda k, p, s: k[:3] + [moved(k[2:3], 0, (0, 0, 0.1))[0]])[1]


def test_light_needs_the_tip_at_the_wick_for_a_second():
    assert rollout("light pillar candle with lighter")[1]
    assert not rollout("light pillar candle with lighter", lambda k, p, s: moved(k, 0, (0.0, 0.02, 0.0)))[1]   # 2 cm off
    assert not rollout("light pillar candle with lighter",
                       lambda k, p, s: k[:2] + [dataclasses.replace(k[2], wait=0.2)] + k[3:])[1]    # too brief


def test_swipe_needs_the_card_through_the_slot_from_end_to_end():
    assert rollout("swipe card through card reader")[1]

    def half_way(keys, p, card):   # slide only until the card's centre is over the reader's middle
        return moved(keys, 2, (0.0, -((p.ly + card.lx) / 2 + 0.015), 0.0))

    assert not rollout("swipe card through card reader", half_way)[1]
    assert not rollout("swipe card through card reader", lambda k, p, s: moved(k, 0, (0.0, 0.0, 0.013)))[1]  # 4 mm above
