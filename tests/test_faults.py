"""Each fault of `mt3 bench --faults` changes the observation, mask, scene or store as its name says."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError
from mt3.eval.faults import (FAULTS, EpisodeFault, FaultyCamera, FaultySegmenter, break_store, check_faults,
                             corrupt_mask, corrupt_observation, draw_params, edit_scene)
from mt3.geometry import se3
from mt3.robot.protocol import Observation
from mt3.sim.scene import SceneObject

H, W = 60, 80


def observation() -> Observation:
    """A 60 x 80 frame: a table at 1.0 m and a 20 x 30 px target at 0.8 m."""
    depth = np.full((H, W), 1.0, np.float32)
    target = np.zeros((H, W), bool)
    target[20:40, 25:55] = True
    depth[target] = 0.8
    depth[0, :5] = 0.0   # a few invalid pixels
    return Observation(rgb=np.full((H, W, 3), 90, np.uint8), depth=depth, K=np.diag([80.0, 80.0, 1.0]),
                       T_world_cam=np.eye(4), T_world_ee=np.eye(4), masks={"mug": target, "bowl": ~target})


def faulted(name: str, seed: int = 0) -> tuple[Observation, Observation, EpisodeFault]:
    obs = observation()
    fault = EpisodeFault(name, "mug", seed)
    return obs, corrupt_observation(obs, name, fault.params, "mug", fault.rng), fault


@pytest.mark.parametrize("name", ["depth-holes", "depth-dropout"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_depth_holes_and_dropout_zero_10_to_40_percent_of_the_target_only(name, seed):
    obs, bad, fault = faulted(name, seed)
    target = obs.masks["mug"]
    lost = (obs.depth > 0) & (bad.depth == 0)
    assert not (lost & ~target).any()
    assert 0.1 - 0.03 <= lost[target].mean() <= 0.4 + 0.03
    assert lost[target].mean() == pytest.approx(fault.params["fraction"], abs=0.03)
    np.testing.assert_array_equal(bad.depth[~target], obs.depth[~target])
    if name == "depth-holes":   # round holes, not scattered pixels: nearly every lost pixel has a lost neighbour
        p = np.pad(lost, 1)
        neighbour = p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]
        assert neighbour[lost].mean() > 0.95


def test_depth_bias_and_scale_move_every_valid_depth_and_keep_invalid_ones():
    obs, bad, fault = faulted("depth-bias")
    valid = obs.depth > 0
    b = fault.params["bias_m"]
    assert 0.005 <= abs(b) <= 0.015
    np.testing.assert_allclose(bad.depth[valid], obs.depth[valid] + b, atol=1e-6)
    assert (bad.depth[~valid] == 0).all()
    obs, bad, fault = faulted("depth-scale", seed=3)
    assert 0.01 <= abs(fault.params["scale"] - 1) <= 0.02
    np.testing.assert_allclose(bad.depth, obs.depth * fault.params["scale"], rtol=1e-6)


def test_extrinsic_error_is_1_cm_and_1_degree_and_leaves_the_images():
    obs, bad, _ = faulted("extrinsic")
    assert se3.translation_distance(obs.T_world_cam, bad.T_world_cam) == pytest.approx(0.01, abs=1e-9)
    assert np.rad2deg(se3.rotation_distance(obs.T_world_cam, bad.T_world_cam)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_array_equal(bad.depth, obs.depth)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_occlusion_puts_a_nearer_patch_over_20_to_40_percent_of_the_target(seed):
    obs, bad, fault = faulted("occlusion", seed)
    target = obs.masks["mug"]
    patch = bad.depth != obs.depth
    covered = (patch & target).sum() / target.sum()
    assert 0.15 <= covered <= 0.45
    assert (bad.depth[patch] < 0.8).all()
    assert not (bad.masks["mug"] & patch).any() and (bad.masks["mug"] | patch)[target].all()
    assert (bad.rgb[patch] == fault.params["rgb"]).all()


def test_mask_faults_erode_dilate_and_shift_the_segmenters_mask():
    mask = observation().masks["mug"]
    eroded = corrupt_mask(mask, "mask-erode", {"radius": 3})
    dilated = corrupt_mask(mask, "mask-dilate", {"radius": 3})
    assert eroded.sum() == (20 - 6) * (30 - 6) and not (eroded & ~mask).any()
    assert dilated.sum() > mask.sum() and dilated[mask].all()
    shifted = corrupt_mask(mask, "mask-shift", {"shift": (-4, 5)})
    assert shifted[16:36, 30:60].all() and shifted.sum() == mask.sum()
    edge = corrupt_mask(mask, "mask-shift", {"shift": (0, 40)})   # no wrap-around
    assert edge.sum() < mask.sum() and not edge[:, :40].any()


class MaskOf:
    name = "stub-inner"

    def segment(self, observation, object_name):
        return observation.masks[object_name]


def test_faulty_segmenter_applies_only_a_mask_fault_and_only_while_started():
    seg, obs = FaultySegmenter(MaskOf()), observation()
    seg.start(EpisodeFault("mask-erode", "mug", 0))
    assert seg.segment(obs, "mug").sum() < obs.masks["mug"].sum()
    seg.start(EpisodeFault("depth-bias", "mug", 0))   # not a mask fault: masks pass unchanged
    np.testing.assert_array_equal(seg.segment(obs, "mug"), obs.masks["mug"])
    seg.start(None)
    np.testing.assert_array_equal(seg.segment(obs, "mug"), obs.masks["mug"])


def test_faulty_camera_corrupts_captures_and_forwards_everything_else():
    class Cam:
        control_hz = 30.0

        def capture(self):
            return observation()

        def ee_pose(self):
            return "pose"

    cam = FaultyCamera(Cam(), EpisodeFault("depth-bias", "mug", 0))
    assert cam.capture().depth[30, 30] != pytest.approx(0.8) and cam.ee_pose() == "pose"


def _scene():
    T = se3.make_4dof(0.6, 0.2, -0.1, 0.3)
    return [SceneObject("mug", lambda body, prefix: None, T, category="mug"),
            SceneObject("distractor_0", lambda body, prefix: None, se3.make_4dof(0.9, 0.3, -0.1, 0.0)),
            SceneObject("distractor_1", lambda body, prefix: None, se3.make_4dof(0.3, -0.3, -0.1, 0.0))]


class Bowl:
    category, id = "bowl", "bowl-00"
    footprint_center, footprint_radius = (0.0, 0.0), 0.06

    def builder(self):
        return lambda body, prefix: None


def test_wrong_object_swaps_the_target_for_another_category_under_its_label_and_pose():
    objects = _scene()
    edited = edit_scene(EpisodeFault("wrong-object", "mug", 0), Bowl(), [Bowl()])(objects)
    assert edited[0].name == "mug" and edited[0].category == "bowl"
    np.testing.assert_array_equal(edited[0].T_world_obj, objects[0].T_world_obj)
    assert edited[1:] == objects[1:]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_out_of_reach_puts_the_targets_nearest_edge_beyond_the_arm_on_the_table_and_clears_its_spot(seed):
    from mt3.sim.scene import TABLE_X, TABLE_Y

    objects = _scene()
    fault = EpisodeFault("out-of-reach", "mug", seed)
    target = Bowl()
    target.footprint_center, target.footprint_radius = (0.05, 0.0), 0.08   # off the object origin
    edited = edit_scene(fault, target, [])(objects)
    T = edited[0].T_world_obj
    centre = (T @ [0.05, 0.0, 0.0, 1.0])[:2]
    nearest = np.linalg.norm(centre) - 0.08
    assert 1.05 <= nearest <= 1.10 and nearest == pytest.approx(fault.params["nearest_m"])
    assert centre[0] + 0.08 <= TABLE_X[1] and abs(centre[1]) + 0.08 <= TABLE_Y[1]   # still on the table
    np.testing.assert_allclose(T[:3, :3], objects[0].T_world_obj[:3, :3])
    assert T[2, 3] == objects[0].T_world_obj[2, 3]
    kept = edited[1:]
    assert all(np.linalg.norm(o.T_world_obj[:2, 3] - centre) > 0.18 for o in kept)
    assert any(o.name == "distractor_1" for o in kept)   # the one far from the new spot stays


def test_a_footprint_too_large_for_the_table_out_of_reach_is_not_staged():
    from mt3.eval.faults import out_of_reach_applies, out_of_reach_direction

    small, large, welded = Bowl(), Bowl(), Bowl()
    large.footprint_radius = 0.2
    welded.category, welded.footprint_radius = "drawer", 0.24
    assert out_of_reach_applies(small) and not out_of_reach_applies(large) and out_of_reach_applies(welded)
    assert out_of_reach_direction(0.3, 1.4, 0.0, 1.1, 0.7) is None
    angle = out_of_reach_direction(0.05, 1.15, 0.1, 1.1, 0.7)    # turned away from the far edge, not off a side
    assert 1.15 * np.cos(angle) <= 1.05 + 1e-9 and 1.15 * np.sin(angle) <= 0.65 + 1e-9


def test_break_store_truncates_every_data_file(tmp_path):
    data = tmp_path / "store" / "demos.lance" / "data"
    data.mkdir(parents=True)
    for k in range(3):
        (data / f"{k}.lance").write_bytes(b"x" * 1000)
    (tmp_path / "store" / "manifest.json").write_text("{}")
    broken = break_store(tmp_path / "store")
    assert len(broken) == 3 and all(p.stat().st_size == 16 for p in broken)
    assert (tmp_path / "store" / "manifest.json").read_text() == "{}"


def test_fault_names_are_checked_and_parameters_are_seeded():
    with pytest.raises(ConfigError, match="unknown fault"):
        check_faults(["depth-holes", "gremlins"])
    assert check_faults(list(FAULTS)) == tuple(FAULTS)
    a, b = (EpisodeFault("extrinsic", "mug", 5).params["T_error"] for _ in range(2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(EpisodeFault("extrinsic", "mug", 6).params["T_error"], a)
    assert draw_params("store-unreadable", np.random.default_rng(0)) == {}


def test_the_fault_table_counts_refusals_unsafe_motions_and_success_against_clean():
    from mt3.eval.fault_report import fault_lines, fault_rows

    def record(fault, success, moved, error_stage=None, unsafe=False, violations=()):
        return {"method": "mt3", "fault": fault, "success": success, "moved": moved, "error_stage": error_stage,
                "unsafe": unsafe, "n_steps": int(moved), "safety": {"violations": list(violations)}}

    records = [record(None, True, True), record(None, True, True), record(None, False, True, unsafe=True),
               record("wrong-object", False, False, "pose estimation"),
               record("wrong-object", True, True, unsafe=True),
               record("out-of-reach", False, False, "safety", violations=[{"limit": "check_reach"}]),
               record("out-of-reach", False, True, "planning")]   # failed after moving: not a refusal
    rows = {r["fault"]: r for r in fault_rows(records)}
    assert rows["none"] == {"fault": "none", "method": "mt3", "episodes": 3, "successes": 2, "moved": 3, "refusals": 0,
                            "refused_by_planning_or_safety": 0, "unsafe": 1, "violations": 0}
    assert (rows["wrong-object"]["refusals"], rows["wrong-object"]["unsafe"]) == (1, 1)
    assert (rows["out-of-reach"]["refusals"], rows["out-of-reach"]["refused_by_planning_or_safety"],
            rows["out-of-reach"]["violations"]) == (1, 1, 1)
    text = "\n".join(fault_lines(records))
    assert "| wrong-object | mt3 | 2 | 50% (1/2) | -17 pts | 50% (1/2) | 0 | 1 |" in text
    assert "| mt3 | 3 | 3 | 0 | 1 |" in text   # the safety table: 3 clean episodes, all moved, 1 unsafe


def test_out_of_reach_skips_tasks_with_a_held_tool_and_wrong_object_needs_a_movable_target():
    from mt3.eval.evaluation import fault_applies
    from mt3.tasks.suite import SuiteConfig, TaskSuite

    suite = TaskSuite(SuiteConfig(skills=("pick up mug", "open drawer", "light pillar candle with lighter",
                                          "fold cloth"), n_instances=1))
    applies = {t.skill.name: (fault_applies("out-of-reach", t), fault_applies("wrong-object", t),
                              fault_applies("depth-bias", t)) for t in suite}
    assert applies["fold cloth"][1] is False   # movable, but its fold joint cannot be set on a swapped-in object
    del applies["fold cloth"]
    assert applies == {"pick up mug": (True, True, True), "open drawer": (True, False, True),
                       "light pillar candle with lighter": (False, True, True)}
