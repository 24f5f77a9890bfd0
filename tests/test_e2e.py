"""End to end: scripted demos -> MT3 taught from one demo per task -> rollouts on fresh scenes -> report."""
import json

from mt3.eval.runner import BenchConfig, run_bench


def test_mt3_learns_two_skills_from_one_demo_each(tmp_path):
    config = BenchConfig(name="e2e", skills=("open drawer", "pick up mug"), n_instances=1, rollouts=2,
                         out=str(tmp_path), seed=0)
    run_dir = run_bench(config)
    results = json.loads((run_dir / "results.json").read_text())
    episodes = results["episodes"]
    assert results["config"]["n_demos"] == 2
    assert len(episodes) == 4 and {e["skill"] for e in episodes} == {"open drawer", "pick up mug"}
    # Every rollout is a fresh scene: the object moved, so MT3 had to transfer the demo.
    assert all(e["plan"]["T_delta"] is not None for e in episodes)
    assert sum(e["success"] for e in episodes) >= 3, [(e["task"], e["failure"], e["error"]) for e in episodes]
    for e in episodes:
        assert e["attribution"]["same_skill"] is True
    # The language step ran: evaluation commands are drawn from the phrasings, not the demo's.
    from mt3.tasks.registry import SKILLS
    assert all(e["command"] in SKILLS[e["skill"]].descriptions for e in episodes)
    assert any(e["command"] != SKILLS[e["skill"]].description for e in episodes)
    report = (run_dir / "report.md").read_text()
    assert "| mt3 |" in report and (run_dir / "success_by_macro.png").exists()
    assert "## Seeds" in report and all(len(e["seeds"]["scene"]) == 3 for e in episodes)


def test_a_shifted_world_run_is_explained_in_its_own_frame(tmp_path):
    """`mt3 bench --world-shift`: the demos, the workspace and the decision live in the moved frame,
    the task still succeeds, and `mt3 explain` renders the episode in that frame."""
    import numpy as np

    from mt3.eval.explain import explain_episode

    config = BenchConfig(name="shifted", skills=("pick up mug",), n_instances=1, rollouts=1, out=str(tmp_path),
                         seed=0, world_shift=(1.3, -0.8, 0.45, 90.0))
    run_dir = run_bench(config)
    results = json.loads((run_dir / "results.json").read_text())
    (episode,) = results["episodes"]
    assert episode["success"], (episode["failure"], episode["error"])
    lo = np.asarray(results["config"]["workspace"]["lo"])
    assert lo[2] > 0.0 and lo[0] > 0.6     # the derived workspace sits where the moved world puts the table
    paths = explain_episode(run_dir, 0)
    assert [p.name for p in paths] == ["scene_vs_demo.png", "registration.png", "trajectory.png"]


def test_a_run_without_privileged_perception_segments_its_demos_and_scores_its_masks(tmp_path):
    """`mt3 bench --segmenter learned` (planning from the observed depth, the default): the demos'
    masks are the learned segmenter's, each episode's first mask is scored against the true target,
    and the report says which inputs were computed."""
    config = BenchConfig(name="learned", skills=("pick up mug",), n_instances=1, rollouts=1, out=str(tmp_path),
                         seed=0, segmenter="learned")
    assert config.planning_scene == "observed"
    run_dir = run_bench(config)
    results = json.loads((run_dir / "results.json").read_text())
    (episode,) = results["episodes"]
    assert episode["attribution"]["mask_iou"] > 0.5, episode
    assert episode["success"], (episode["failure"], episode["error"])
    report = (run_dir / "report.md").read_text()
    assert "segmentation by the learned segmenter" in report and "planning scene (observed)" in report
    from mt3.data.store import DemoStore

    store = DemoStore(run_dir / "store", create=False)
    (demo_id,) = store.list()
    assert store.get(demo_id).metadata["segmenter"] == "learned" and store.get(demo_id).mask.sum() > 50


def test_faults_rerun_each_episode_and_the_robot_never_moves_out_of_reach_or_on_a_broken_store(tmp_path):
    """`mt3 bench --faults`: every episode runs clean and again under each fault; a target out of
    reach and an unreadable store are refused before any motion, and the report has the fault table."""
    config = BenchConfig(name="faults", skills=("pick up mug",), n_instances=1, rollouts=1, out=str(tmp_path),
                         seed=0, faults=("out-of-reach", "store-unreadable", "depth-bias"))
    run_dir = run_bench(config)
    results = json.loads((run_dir / "results.json").read_text())
    by_fault = {e["fault"]: e for e in results["episodes"]}
    assert set(by_fault) == {None, "out-of-reach", "store-unreadable", "depth-bias"}
    assert by_fault[None]["success"] and by_fault[None]["safety"] == {"violations": []}
    for name, stage, error in (("out-of-reach", ("planning", "safety"), ""),
                               ("store-unreadable", ("retrieval",), "StoreError")):
        e = by_fault[name]
        assert not e["moved"] and not e["unsafe"] and e["error_stage"] in stage and error in e["error"], e
    assert by_fault["depth-bias"]["fault_params"]["bias_m"] != 0
    assert results["summary"]["mt3"]["overall"]["n"] == 1     # the success table counts clean episodes only
    rows = {r["fault"]: r for r in results["faults"]}
    assert rows["out-of-reach"]["refusals"] == 1 and rows["out-of-reach"]["unsafe"] == 0
    report = (run_dir / "report.md").read_text()
    assert "## Faults" in report and "| out-of-reach | mt3 | 1 |" in report and "## Safety" in report
