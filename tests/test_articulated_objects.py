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


def _drive_force(model, dof: int, lo: float, hi: float, p) -> float:
    """A generalized force that beats friction (and gravity, < friction by design), the toggle's
    over-centre barrier, and damping at about one range per second."""
    f = 2.0 * model.dof_frictionloss[dof] + model.dof_damping[dof] * (hi - lo) + 0.02
    if hasattr(p, "spring"):
        f += p.spring * p.throw
    return float(f)


def _run(model, data, seconds: float, qadr: int, dof: int = -1, force: float = 0.0, stop=None):
    """Step `seconds` with `force` on `dof`; returns the q trace. `stop(q)` ends early."""
    trace = []
    for _ in range(int(round(seconds / model.opt.timestep))):
        if dof >= 0:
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
    # Scripted force through >= 80% of the range (the toggle: past the centre), then release.
    f = _drive_force(model, dof, lo, hi, inst.params)
    target = lo + (0.55 if toggle else 0.85) * span
    trace = _run(model, data, 4.0, qadr, dof, f, stop=lambda q: q >= target)
    assert trace[-1] >= target, f"{inst.id}: reached only {(trace[-1] - lo) / span:.2f} of the range"
    q1 = _run(model, data, 0.3, qadr)[-1]
    q2 = _run(model, data, 1.0, qadr)[-1]
    if toggle:
        assert abs(q2 - hi) <= 0.02 * span, f"{inst.id} did not snap to the upper stop ({q2:.3f})"
    else:
        assert q1 >= lo + 0.8 * span and abs(q2 - q1) <= 0.01 * span, f"{inst.id} did not stay ({q1:.3f}, {q2:.3f})"
    # Limits hold under twice the force, both ways; the toggle snaps back to its lower stop.
    up = _run(model, data, 1.0, qadr, dof, 2 * f)
    assert up.max() <= hi + 0.01 * span and up[-1] >= hi - 0.02 * span, f"{inst.id} upper limit"
    down = _run(model, data, 4.0, qadr, dof, -2 * f, stop=lambda q: q <= lo + 0.01 * span)
    down = np.concatenate([down, _run(model, data, 0.3, qadr, dof, -2 * f)])
    assert down.min() >= lo - 0.01 * span and down[-1] <= lo + 0.02 * span, f"{inst.id} lower limit"
    if toggle:
        assert abs(_run(model, data, 0.5, qadr)[-1] - lo) <= 0.02 * span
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
        if hasattr(p, "handle_grasp_pose"):
            T = p.handle_grasp_pose(0.0)
            assert np.allclose(T[:3, 3], p.handle_pos + [0, 0, 0.004]) and np.allclose(T[:3, 2], [0, 0, -1])
