"""Procedural objects: determinism, distinct instances, splits, physics of the articulated ones."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from mt3.errors import UnknownTask
from mt3.sim.objects import CATEGORIES, make_distractor, make_instance, make_instances


def _world(*objs, free=None):
    """Plain MjSpec: ground plane + the given instances side by side (no robot)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    for k, inst in enumerate(objs):
        label = inst.category if inst.category != "distractor" else f"distractor_{inst.index}"
        body = spec.worldbody.add_body(name=label, pos=[0.5 * k, 0, 0])
        is_free = CATEGORIES[inst.category].free if inst.category in CATEGORIES else True
        if is_free:
            body.add_freejoint()
        inst.builder()(body, f"{label}/")
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_at_least_five_categories_with_five_distinct_instances():
    assert len(CATEGORIES) >= 5
    for cat in CATEGORIES:
        insts = make_instances(cat, 5)
        params = [dataclasses.astuple(i.params) for i in insts]
        assert len(set(params)) == 5, cat
        colours = {tuple(np.round(next(v for k, v in dataclasses.asdict(i.params).items() if "rgba" in k), 3))
                   for i in insts}
        assert len(colours) == 5, f"{cat} instances share colours"
        sizes = [i.footprint_radius for i in insts]
        assert max(sizes) - min(sizes) > 0.002, f"{cat} instances have the same size"


def test_instances_are_deterministic_and_seed_dependent():
    a, b = make_instance("mug", 3, seed=7), make_instance("mug", 3, seed=7)
    assert a.params == b.params and a.id == "mug-03"
    assert make_instance("mug", 3, seed=8).params != a.params
    assert make_instance("mug", 2, seed=7).params != a.params


def test_seen_unseen_split_is_deterministic():
    splits = [make_instance("bowl", i).split for i in range(10)]
    assert splits.count("unseen") == 2 and splits[4] == splits[9] == "unseen"
    assert all(i.split == "seen" for i in make_instances("bowl", 10, split="seen"))


def test_unknown_category_suggests_close_names():
    with pytest.raises(UnknownTask, match="mug"):
        make_instance("mugg", 0)


def test_every_instance_compiles_and_rests_on_the_ground():
    insts = [make_instance(c, i) for i in range(5) for c in CATEGORIES]
    for k in range(0, len(insts), len(CATEGORIES)):
        model, data = _world(*insts[k:k + len(CATEGORIES)])
        mujoco.mj_step(model, data, 300)
        for inst in insts[k:k + len(CATEGORIES)]:
            z = data.body(inst.category).xpos[2]
            assert abs(z) < 0.005, f"{inst.id} moved to z={z:.4f}"
            assert np.all(np.isfinite(data.qpos))


def test_distractors_are_varied_and_rest():
    rng = np.random.default_rng(0)
    ds = [make_distractor(k, rng) for k in range(12)]
    assert len({d.params.shape for d in ds}) >= 3
    model, data = _world(*ds)
    mujoco.mj_step(model, data, 400)
    for d in ds:
        assert abs(data.body(f"distractor_{d.index}").xpos[2]) < 0.01


def test_drawer_slides_within_its_travel():
    inst = make_instance("drawer", 1)
    model, data = _world(inst)
    j = model.joint("drawer/slide")
    assert np.allclose(j.range, [0, inst.params.travel])
    for _ in range(600):
        data.qfrc_applied[j.dofadr[0]] = 25.0
        mujoco.mj_step(model, data)
    assert data.joint("drawer/slide").qpos[0] == pytest.approx(inst.params.travel, abs=0.005)
    # The handle moved with the drawer, along +x of the object frame.
    hx = data.geom("drawer/handle").xpos[0]
    assert hx == pytest.approx(inst.params.handle_pos[0] + inst.params.travel, abs=0.006)


def test_button_latches_when_pressed_and_stays_until_reset():
    inst = make_instance("button", 2)
    model, data = _world(inst)
    mujoco.mj_step(model, data, 300)
    assert data.joint("button/latch").qpos[0] > -0.002
    press = model.joint("button/press").dofadr[0]
    for _ in range(300):
        data.qfrc_applied[press] = -10.0
        mujoco.mj_step(model, data)
    data.qfrc_applied[:] = 0
    mujoco.mj_step(model, data, 600)
    assert data.joint("button/press").qpos[0] > -0.002, "spring did not return the cap"
    assert data.joint("button/latch").qpos[0] < -0.5 * inst.params.travel, "latch did not stay down"


def test_peg_fits_its_hole_with_clearance():
    for i in range(5):
        peg, hole = make_instance("peg", i).params, make_instance("hole", i).params
        assert hole.hole_half - peg.half_side > 0.004
        assert peg.length > hole.depth + 0.03   # the grasp stays above the rim when inserted
