"""Articulated object library: every category's instances 0..6 compile, rest, move through their
range under a scripted joint force, stay (or snap to an end stop) when released, respect their
limits, and their script-facing params match the simulated geometry."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from mt3.sim.objects import CATEGORIES, make_instance
from mt3.sim.objects.articulated_library import CATEGORIES as ARTICULATED

N_INSTANCES = 7
CASES = [(c, i) for c in ARTICULATED for i in range(N_INSTANCES)]


def _world(inst):
    """Plain MjSpec (degrees, like tests/test_objects.py): a ground plane and the welded instance."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    body = spec.worldbody.add_body(name=inst.category)
    inst.builder()(body, f"{inst.category}/")
    model = spec.compile()
    return model, mujoco.MjData(model)


def _joint(model, inst):
    suffix = CATEGORIES[inst.category].joints[0]
    j = model.joint(f"{inst.category}/{suffix}")
    return j, int(j.qposadr[0]), int(j.dofadr[0])


def _static_force(model, dof: int, span: float, p) -> float:
    """Generalized force that beats the joint's friction (gravity is below friction by design),
    damping at the servo speed and, for the toggle, its over-centre barrier."""
    f = 1.2 * model.dof_frictionloss[dof] + model.dof_damping[dof] * span / 1.5 + 0.005
    if hasattr(p, "spring"):
        f += 0.6 * p.spring * p.throw
    return float(f)


def _run(model, data, seconds: float, qadr: int, dof: int = -1, force: float = 0.0, stop=None, servo=0.0):
    """Step `seconds` with a generalized force on `dof`: a constant `force`, or with `servo` (speed,
    signed) a speed servo force(1 + 2 (1 - v / servo)) clipped to [0, 4 force] in the servo's sense,
    like a robot turning the part at that speed. `stop(q)` ends early; returns the q trace."""
    trace = []
    for _ in range(int(round(seconds / model.opt.timestep))):
        if dof >= 0:
            if servo:
                v = data.qvel[dof] / servo
                data.qfrc_applied[dof] = np.sign(servo) * np.clip(force * (1 + 2 * (1 - v)), 0.0, 4 * force)
            else:
                data.qfrc_applied[dof] = force
        mujoco.mj_step(model, data)
        q = float(data.qpos[qadr])
        trace.append(q)
        if stop is not None and stop(q):
            break
    data.qfrc_applied[:] = 0.0
    return np.array(trace)


def test_articulated_categories_are_registered_welded_and_tagged():
    assert len(ARTICULATED) >= 8
    for name in (*ARTICULATED, "drawer", "button"):
        cat = CATEGORIES[name]
        assert "articulated" in cat.tags and cat.joints, name
        assert cat.free is False and cat.n_instances >= 7, name


@pytest.mark.parametrize("category", list(ARTICULATED))
def test_instances_differ_and_expose_the_common_params(category):
    insts = [make_instance(category, i) for i in range(N_INSTANCES)]
    assert len({dataclasses.astuple(i.params) for i in insts}) == N_INSTANCES
    assert len({i.params.rgba for i in insts}) == N_INSTANCES
    assert make_instance(category, 3).params == insts[3].params          # deterministic
    for inst in insts:
        p = inst.params
        assert 0.03 < p.footprint_radius < 0.5 and 0.02 < p.height < 0.4
        assert len(p.rgba) == 4 and np.asarray(inst.footprint_center).shape == (2,)


def test_realistic_sizes_and_graspable_features():
    for i in range(N_INSTANCES):
        d = make_instance("cabinet_door", i).params
        assert 0.20 <= d.panel_height <= 0.35 and d.handle_length <= 0.12
        j = make_instance("jar", i).params
        assert 0.06 <= 2 * j.body_radius <= 0.08 and 0.03 <= 2 * j.cap_radius <= 0.04
        k = make_instance("knob", i).params
        assert 0.03 <= 2 * k.knob_radius <= 0.05
        t = make_instance("toggle_switch", i).params
        assert 0.02 <= t.lever_length <= 0.03
        z = make_instance("zipper_pouch", i).params
        assert z.tab_width <= 0.02 and z.travel > 0.1
        f = make_instance("faucet", i).params
        assert f.lever_width + 0.004 <= 0.08
        for cat in ("cabinet_door", "microwave", "box_lid"):
            h = make_instance(cat, i).params
            assert h.handle_radius > 0.05 and 0.06 <= h.handle_length <= 0.12


@pytest.mark.parametrize("category,index", CASES)
def test_joint_rests_moves_stays_and_respects_its_limits(category, index):
    inst = make_instance(category, index)
    model, data = _world(inst)
    j, qadr, dof = _joint(model, inst)
    lo, hi = (float(v) for v in j.range)
    span = hi - lo
    toggle = category == "toggle_switch"
    q0 = float(data.qpos[qadr])
    # At rest: nothing flops open by itself.
    rest = _run(model, data, 1.0, qadr)
    assert np.max(np.abs(rest - q0)) <= 0.01 * span, f"{inst.id} drifted at rest"
    # Scripted force (a speed servo, a range in 1.5 s) through >= 80% of the range (the toggle: past
    # its centre), then release: it stays (the toggle snaps to its upper stop).
    f, speed = _static_force(model, dof, span, inst.params), span / 1.5
    target = lo + (0.55 if toggle else 0.85) * span
    trace = _run(model, data, 4.0, qadr, dof, f, stop=lambda q: q >= target, servo=speed)
    assert trace[-1] >= target, f"{inst.id}: reached only {(trace[-1] - lo) / span:.2f} of the range"
    q1 = _run(model, data, 0.3, qadr)[-1]
    q2 = _run(model, data, 1.0, qadr)[-1]
    if toggle:
        assert abs(q2 - hi) <= 0.02 * span, f"{inst.id} did not snap to the upper stop ({q2:.3f})"
    else:
        assert q1 >= lo + 0.8 * span and abs(q2 - q1) <= 0.01 * span, f"{inst.id} did not stay ({q1:.3f}, {q2:.3f})"
    # Limits hold: driven into each stop, then pushed on with twice the static force.
    for sense, stop_q in ((1, hi), (-1, lo)):
        drive = _run(model, data, 4.0, qadr, dof, f, stop=lambda q: abs(q - stop_q) <= 0.005 * span,
                     servo=sense * speed)
        hold = _run(model, data, 0.5, qadr, dof, sense * 2 * f)
        beyond = sense * (np.concatenate([drive, hold]) - stop_q)
        assert beyond.max() <= 0.03 * span, f"{inst.id}: overshot the {'upper' if sense > 0 else 'lower'} stop"
        assert np.all(np.abs(hold[-100:] - stop_q) <= 0.01 * span), f"{inst.id}: stop {stop_q:.3f} gave way"
    if toggle:
        assert abs(_run(model, data, 0.5, qadr)[-1] - lo) <= 0.02 * span, f"{inst.id} did not snap back off"
    assert np.all(np.isfinite(data.qpos))


def _feature(category: str, p, q: float) -> tuple[str, np.ndarray]:
    """(geom suffix, its expected world centre with the joint at q) from the script-facing params."""
    if category in ("cabinet_door", "microwave", "box_lid"):
        return "handle", p.handle_pos_at(q)
    if category == "jar":
        return "cap_mark", np.array([0, 0, p.cap_top]) + 0.5 * p.cap_radius * p.mark_dir_at(q)
    if category == "knob":
        return "pointer", (np.array([p.knob_x, 0, p.knob_top + 0.0006]) + 0.8 * p.knob_radius * p.pointer_at(q))
    if category in ("faucet", "toggle_switch"):
        return "lever_tip", p.tip_pos_at(q)
    if category == "zipper_pouch":
        return "zip_tab", p.tab_pos_at(q) + np.array([0, 0, 0.008 - p.tab_height / 2])
    raise KeyError(category)


@pytest.mark.parametrize("category", list(ARTICULATED))
def test_script_facing_geometry_matches_the_simulation(category):
    for index in (0, 1):
        inst = make_instance(category, index)
        p = inst.params
        model, data = _world(inst)
        j, qadr, _ = _joint(model, inst)
        lo, hi = (float(v) for v in j.range)
        for frac in (0.0, 0.5, 1.0):
            q = lo + frac * (hi - lo)
            data.qpos[qadr] = q
            mujoco.mj_forward(model, data)
            name, want = _feature(category, p, q)
            got = data.geom(f"{category}/{name}").xpos
            assert np.allclose(got, want, atol=1e-4), f"{inst.id} {name} at q={q:.2f}: {got} vs {want}"
            # The whole swept object stays inside the advertised footprint circle.
            c = np.asarray(inst.footprint_center)
            ids = [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0]
            assert np.all(np.linalg.norm(data.geom_xpos[ids, :2] - c, axis=1) <= p.footprint_radius), inst.id
        # No contact between the moving part and its welded base anywhere in the range.
        for q in np.linspace(lo, hi, 9):
            data.qpos[qadr] = q
            mujoco.mj_forward(model, data)
            assert data.ncon == 0, f"{inst.id}: {data.ncon} contacts at q={q:.2f}"
        # The common grasp interface: top-down at the start, <= 8 cm across, riding on the part.
        assert np.allclose(p.grasp_pose_at(p.joint.ref)[:3, 2], [0, 0, -1]) and 0 < p.grasp_width <= 0.08
        part = data.body(f"{category}/{p.part_name}")
        local = []
        for q in (lo, 0.5 * (lo + hi), hi):
            data.qpos[qadr] = q
            mujoco.mj_forward(model, data)
            R, x = part.xmat.reshape(3, 3), part.xpos
            T = p.grasp_pose_at(q)
            local.append(np.concatenate([R.T @ (T[:3, 3] - x), R.T @ T[:3, 1], R.T @ T[:3, 2]]))
        assert np.allclose(local[0], local[1], atol=1e-6) and np.allclose(local[0], local[2], atol=1e-6), inst.id
        if hasattr(p, "handle_grasp_pose"):
            T = p.handle_grasp_pose(0.0)
            assert np.allclose(T[:3, 3], p.handle_pos + [0, 0, 0.004]) and np.allclose(T[:3, 2], [0, 0, -1])


# ---------------------------------------------------------------- a pinch gripper drives each joint
PAD_HALF = (0.011, 0.004, 0.019)   # like the 2F-85's pads: 22 mm wide, 38 mm long; TCP at the pad centre
OPEN_HALF = 0.0465                 # pad centre offset with the fingers open (85 mm between the pads)


def _gripper_world(inst):
    """The instance (radian spec) plus a free "hand" welded to a mocap target, with two position-
    controlled pads closing along the hand's y axis (25 N each)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.compiler.degree = False
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    inst.builder()(spec.worldbody.add_body(name=inst.category), f"{inst.category}/")
    spec.worldbody.add_body(name="target", mocap=True, pos=[0, 0, 1])
    hand = spec.worldbody.add_body(name="hand", pos=[0, 0, 1], gravcomp=1)
    hand.add_freejoint(name="hand")
    hand.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.05, 0.01], pos=[0, 0, -0.05], mass=1.0,
                  contype=0, conaffinity=0)
    weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="target", name2="hand",
                             objtype=mujoco.mjtObj.mjOBJ_BODY)
    weld.solref = [0.004, 1.0]
    for k, s in enumerate((-1, 1)):
        finger = hand.add_body(name=f"finger{k}", pos=[0, s * OPEN_HALF, 0], gravcomp=1)
        j = finger.add_joint(name=f"finger{k}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, -s, 0], range=[0, 0.05])
        j.damping = [20.0, 0.0, 0.0]
        finger.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PAD_HALF), mass=0.3, friction=[2, 0.05, 0.001],
                        condim=4, solref=[0.01, 1], solimp=[0.95, 0.99, 0.001, 0.5, 2])
        act = spec.add_actuator(name=f"finger{k}", target=f"finger{k}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=800)
        act.forcerange = [-25, 25]
        act.forcelimited = 1
    model = spec.compile()
    return model, mujoco.MjData(model)


def _hand_to(model, data, T, snap=False):
    from mt3.sim.objects.articulated_common import quat_of

    data.mocap_pos[0], data.mocap_quat[0] = T[:3, 3], quat_of(T[:3, :3])
    if snap:
        a = model.joint("hand").qposadr[0]
        data.qpos[a:a + 3], data.qpos[a + 3:a + 7] = T[:3, 3], quat_of(T[:3, :3])
        data.qvel[:] = 0.0


@pytest.mark.parametrize("category", list(ARTICULATED))
def test_a_pinch_at_grasp_pose_at_drives_the_joint(category):
    """Descend onto `grasp_pose_at(start)`, close, carry the hand along `grasp_pose_at(q)` to 85% of
    the range (the toggle: to its upper stop): the joint follows, and the pads touch only the part."""
    for index in range(N_INSTANCES):
        inst = make_instance(category, index)
        p = inst.params
        model, data = _gripper_world(inst)
        j, qadr, _ = _joint(model, inst)
        lo, hi = (float(v) for v in j.range)
        q0 = p.joint.ref
        q_goal = hi if category == "toggle_switch" else lo + 0.85 * (hi - lo)
        grasp = p.grasp_pose_at(q0)
        above = grasp.copy()
        above[:3, 3] -= 0.08 * grasp[:3, 2]
        _hand_to(model, data, above, snap=True)
        for t in np.linspace(0.0, 1.0, 250):
            T = grasp.copy()
            T[:3, 3] = (1 - t) * above[:3, 3] + t * grasp[:3, 3]
            _hand_to(model, data, T)
            mujoco.mj_step(model, data)
        data.ctrl[:] = 0.05
        mujoco.mj_step(model, data, 200)
        part = model.body(f"{category}/{p.part_name}").id
        pads = {model.body(f"finger{k}").id for k in (0, 1)}
        for c in data.contact[:data.ncon]:
            bodies = {int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])}
            if bodies & pads:
                assert bodies - pads <= {part}, f"{inst.id}: a pad touches {model.geom(c.geom1).name}"
        assert data.ncon > 0, f"{inst.id}: the pads hold nothing"
        for q in np.linspace(q0, q_goal, 1000):
            _hand_to(model, data, p.grasp_pose_at(q))
            mujoco.mj_step(model, data)
        mujoco.mj_step(model, data, 100)
        frac = (data.qpos[qadr] - lo) / (hi - lo)
        assert frac >= (0.98 if category == "toggle_switch" else 0.7), f"{inst.id}: joint at {frac:.2f} of its range"
