"""Validation of every registered object category (any author): physics, affordances, variety.

Parametrized over `mt3.sim.objects.CATEGORIES` at collection time, so categories added later
are checked too. Each check builds instances 0..n_instances-1 (seed 0) side by side on a plane.
"""
from __future__ import annotations

import dataclasses
import re

import mujoco
import numpy as np
import pytest

from mt3.sim.objects import CATEGORIES, make_instance, make_instances
from mt3.sim.objects.base import TAGS
from mt3.sim.objects.rigid_library import TABLE
from mt3.sim.objects.shapes import PAD_HALF

NAMES = sorted(CATEGORIES)
PROMISES = {"graspable": ("grasp_pose", "grasp_width"), "container": ("inner_radius", "floor_height"),
            "surface": ("top_height", "top_radius"), "articulated": (), "mesh": ()}
COMMON = ("footprint_radius", "height", "rgba")
#: Core params that predate the common attributes (owned elsewhere; xfail until retrofitted).
LEGACY = {"drawer", "button"}


def _legacy(names):
    mark = pytest.mark.xfail(strict=False, reason="core params without height/rgba yet")
    return [pytest.param(n, marks=mark) if n in LEGACY else n for n in names]


def _world(insts):
    """Ground plane + the instances on a row along x, free ones dropped from 2 mm (no robot)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    gap = 2 * max(i.footprint_radius for i in insts) + 0.1
    free = CATEGORIES[insts[0].category].free
    for k, inst in enumerate(insts):
        body = spec.worldbody.add_body(name=f"o{k}", pos=[gap * k, 0, 0.002 if free else 0.0])
        if free:
            body.add_freejoint(name=f"o{k}/root")
        inst.builder()(body, f"o{k}/")
    model = spec.compile()
    return model, mujoco.MjData(model)


def _subtree_geoms(model, root: int) -> np.ndarray:
    """Geom ids of the object whose body (a child of the world) is `root`."""
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


@pytest.mark.parametrize("name", NAMES)
def test_instances_compile_and_come_to_rest(name):
    cat = CATEGORIES[name]
    insts = make_instances(name, cat.n_instances)
    model, data = _world(insts)
    for k in range(len(insts)):
        geoms = _subtree_geoms(model, model.body(f"o{k}").id)
        assert len(geoms), f"{insts[k].id} has no geoms"
        names = [model.geom(g).name for g in geoms]
        assert all(n.startswith(f"o{k}/") for n in names), f"{insts[k].id}: geom names {names} lack the prefix"
        for j in cat.joints:
            model.joint(f"o{k}/{j}")   # the joints the category lists exist
        if "mesh" in cat.tags:
            assert any(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in geoms), f"{insts[k].id}: no mesh"
    mujoco.mj_step(model, data, 500)   # 1 s
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    if not cat.free:
        return
    for k, inst in enumerate(insts):
        j = data.joint(f"o{k}/root")
        speed = np.linalg.norm(j.qvel[:3])
        z_axis = data.body(f"o{k}").xmat.reshape(3, 3)[:, 2]
        tilt = np.degrees(np.arccos(np.clip(z_axis[2], -1, 1)))
        assert speed < 0.01, f"{inst.id} still moving at {speed:.3f} m/s"
        assert tilt < 10, f"{inst.id} tilted {tilt:.1f} deg"
        assert abs(j.qpos[2]) < 0.004, f"{inst.id} rests at z={j.qpos[2]:.4f} (origin should be on the table)"
    assert data.ncon == 0 or data.contact.dist[:data.ncon].min() > -0.004, "deep penetration"


def _pinch_world(inst):
    """The instance on a plane and a two-pad proxy of the 2F-85 (pads 22 x 20 mm, 85 mm stroke, the
    scene's finger contact settings) hovering 12 cm above its `grasp_pose`, on x/y/z slides."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    body = spec.worldbody.add_body(name="obj")
    body.add_freejoint()
    inst.builder()(body, "obj/")
    T = np.asarray(inst.params.grasp_pose)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, T[:3, :3].flatten())
    hand = spec.worldbody.add_body(name="base", pos=T[:3, 3])
    for axis, name in (([1, 0, 0], "x"), ([0, 1, 0], "y"), ([0, 0, 1], "z")):
        hand = hand.add_body(name=f"slide_{name}", gravcomp=1)
        hand.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], mass=0.5, contype=0, conaffinity=0)
        hand.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, damping=[300, 0, 0])
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          forcerange=[-150, 150], forcelimited=True).set_to_position(kp=20000)
    hand = hand.add_body(name="hand", quat=quat, gravcomp=1)
    half_open = 0.0425
    for side, name in ((1, "left"), (-1, "right")):
        finger = hand.add_body(name=name, gravcomp=1)
        finger.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, -side, 0], range=[0, half_open],
                         damping=[400, 0, 0])   # closes at ~0.1 m/s
        finger.add_geom(name=f"{name}_pad", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.011, 0.004, PAD_HALF],
                        pos=[0, side * (half_open + 0.004), 0], mass=0.05, friction=[2.0, 0.05, 0.001], condim=4,
                        solref=[0.01, 1.0], solimp=[0.95, 0.99, 0.001, 0.5, 2])
        finger.add_geom(name=f"{name}_link", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.011, 0.006, 0.02],
                        pos=[0, side * (half_open + 0.016), -0.03], mass=0.05)   # recessed, above the pad
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          forcerange=[-40, 40], forcelimited=True).set_to_position(kp=3000)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[model.joint("z").qposadr[0]] = data.ctrl[2] = 0.12
    return model, data, T


@pytest.mark.parametrize("name", [n for n in NAMES if "graspable" in CATEGORIES[n].tags and CATEGORIES[n].free])
def test_graspables_survive_a_top_down_pinch_and_lift(name):
    """Descend onto `grasp_pose` without touching the object, close, lift 12 cm: the grasp point rises with it."""
    for index in (0, 4):   # a seen and an unseen instance
        inst = make_instance(name, index)
        model, data, T = _pinch_world(inst)
        obj = model.body("obj").id
        fingers = {model.geom(f"{s}_{g}").id for s in ("left", "right") for g in ("pad", "link")}

        def touching():
            return any({c.geom1, c.geom2} & fingers and obj in (model.body_rootid[model.geom_bodyid[c.geom1]],
                                                                 model.body_rootid[model.geom_bodyid[c.geom2]])
                       for c in data.contact[:data.ncon])

        def grasp_z():
            return (data.body("obj").xpos + data.body("obj").xmat.reshape(3, 3) @ T[:3, 3])[2]

        mujoco.mj_step(model, data, 100)
        for k in range(500):   # descend
            data.ctrl[2] = 0.12 * max(0.0, 1 - k / 400)
            mujoco.mj_step(model, data)
            assert not touching(), f"{inst.id}: the fingers hit the object on the way down"
        data.ctrl[3:] = 0.0425   # close
        mujoco.mj_step(model, data, 400)
        z0 = grasp_z()
        for k in range(500):   # lift
            data.ctrl[2] = 0.12 * min(1.0, k / 400)
            mujoco.mj_step(model, data)
        assert touching() and grasp_z() - z0 > 0.08, f"{inst.id}: not held ({grasp_z() - z0:.3f} m lifted)"


@pytest.mark.parametrize("name", _legacy(NAMES))
def test_tags_keep_their_promises(name):
    cat = CATEGORIES[name]
    assert set(cat.tags) <= TAGS
    for inst in make_instances(name, cat.n_instances):
        p = inst.params
        for attr in COMMON + tuple(a for t in cat.tags for a in PROMISES[t]):
            assert hasattr(p, attr), f"{inst.id}: {sorted(cat.tags)} promise `{attr}`"
            assert np.all(np.isfinite(np.asarray(getattr(p, attr), dtype=float))), f"{inst.id}.{attr} not finite"
        assert p.footprint_radius > 0 and p.height > 0 and len(p.rgba) == 4
        if "graspable" in cat.tags:
            T = np.asarray(p.grasp_pose)
            assert T.shape == (4, 4) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
            assert np.allclose(T[:3, 2], (0, 0, -1)), f"{inst.id}: grasp is not top-down"
            assert 0 < p.grasp_width <= 0.080, f"{inst.id}: grasp_width {p.grasp_width:.3f} beyond the gripper"
            z = T[2, 3]
            # Inside the object's height range; for objects lower than the pads, the pads overlap
            # it by >= 2 mm while the fingertips stay clear of the table.
            assert PAD_HALF <= z + 1e-9 and z - PAD_HALF <= p.height - 0.002, f"{inst.id}: grasp z {z:.3f}"
            if p.height >= 2 * PAD_HALF + 0.002:
                assert z <= p.height, f"{inst.id}: grasp z {z:.3f} above the top {p.height:.3f}"
            centre = np.asarray(getattr(p, "footprint_center", (0.0, 0.0)), dtype=float)
            assert np.linalg.norm(T[:2, 3] - centre) <= p.footprint_radius, f"{inst.id}: grasp point off the object"
        if "container" in cat.tags:
            assert p.inner_radius > 0 and 0 <= p.floor_height <= p.height + 1e-9
        if "surface" in cat.tags:
            assert p.top_radius > 0 and 0 < p.top_height <= p.height + 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_instances_are_distinct_and_deterministic(name):
    cat = CATEGORIES[name]
    assert cat.n_instances >= 7
    insts = make_instances(name, cat.n_instances)
    assert len({repr(dataclasses.astuple(i.params)) for i in insts}) == len(insts)
    sizes = [i.footprint_radius for i in insts]
    assert max(sizes) - min(sizes) > 0.002, f"{name}: instance footprints differ by < 2 mm"
    colours = {tuple(np.round(next(v for k, v in dataclasses.asdict(i.params).items() if "rgba" in k), 3))
               for i in insts}
    assert len(colours) == len(insts), f"{name}: instances share colours"
    assert make_instance(name, 3).params == insts[3].params


def test_names_are_spoken_nouns():
    for name in CATEGORIES:
        assert re.fullmatch(r"[a-z][a-z0-9_]*", name), name


@pytest.mark.parametrize("name", sorted(TABLE))
def test_rigid_library_is_realistic(name):
    for inst in make_instances(name, CATEGORIES[name].n_instances):
        p = inst.params
        assert 0.003 <= p.mass <= 3.0, f"{inst.id}: {p.mass:.3f} kg"
        assert 0.4 <= p.friction <= 1.3
        assert p.height <= 0.4 and p.footprint_radius <= 0.3, f"{inst.id} is furniture-sized"


def test_rigid_library_names_are_not_shadowed():
    from mt3.sim.objects import rigid_library

    shadowed = [n for n in TABLE if CATEGORIES[n] is not rigid_library.CATEGORIES[n]]
    assert not shadowed, f"another library registers the same names: {shadowed}"


def test_rigid_library_size():
    rigid = [n for n in TABLE if "mesh" not in CATEGORIES[n].tags]
    assert len(rigid) >= 45 and len(TABLE) - len(rigid) >= 4
    assert all(CATEGORIES[n].n_instances >= 7 for n in TABLE)


def test_registry_has_sixty_categories_and_four_hundred_instances():
    assert len(CATEGORIES) >= 60
    assert sum(c.n_instances for c in CATEGORIES.values()) >= 400
