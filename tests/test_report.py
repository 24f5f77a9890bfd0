import json

from mt3.eval.report import render_markdown, summarise, write_report


def _records():
    recs = []
    for i in range(10):
        recs.append({"method": "mt3", "task": "open drawer/drawer-00", "skill": "open drawer", "macro": "open",
                     "split": "seen" if i < 6 else "unseen", "success": i % 5 != 0,
                     "failure": None if i % 5 else "pose estimation",
                     "timings": {"decision_s": 0.02, "planning_s": 0.3, "motion_s": 1.0, "episode_s": 2.0}})
        recs.append({"method": "mtact", "task": "pick up mug/mug-01", "skill": "pick up mug", "macro": "pick up",
                     "split": "seen", "success": i < 3, "failure": None if i < 3 else "execution",
                     "timings": {"decision_s": 0.01, "motion_s": 1.0, "episode_s": 2.0}})
    return recs


def test_summary_counts_and_failures():
    s = summarise(_records())
    assert s["mt3"]["overall"]["successes"] == 8 and s["mt3"]["overall"]["n"] == 10
    assert s["mt3"]["seen"]["n"] == 6 and s["mt3"]["unseen"]["n"] == 4
    assert s["mt3"]["failures"] == {"pose estimation": 2}
    assert s["mtact"]["failures"] == {"execution": 7}
    assert s["mtact"]["timings"]["planning_s"] is None


def test_report_files(tmp_path):
    paths = write_report(tmp_path, _records(), {"name": "unit"})
    md = paths["report"].read_text()
    assert "| mt3 | 80.0%" in md and "z-test" in md
    assert json.loads(paths["results"].read_text())["summary"]["mtact"]["overall"]["successes"] == 3
    assert paths["plot"].stat().st_size > 1000
    assert "pose estimation" in render_markdown(_records(), {})


def test_the_report_names_its_privileged_inputs():
    text = render_markdown(_records(), {"suite": {}, "encoder": "voxel", "estimator": "learned"})
    assert "Privileged inputs" in text and "segmentation mask" in text and "collision geometry" in text


def test_failure_causes_sit_beside_the_papers_and_sum_to_the_failures(tmp_path):
    from mt3.eval.failure_causes import failure_counts

    counts = failure_counts(_records())
    assert counts["mt3"]["pose estimation"] == 2 and counts["mtact"]["execution"] == 7
    assert sum(counts["mtact"].values()) == 7 and counts["mtact"]["retrieval"] == 0
    md = render_markdown(_records(), {})
    rows = {line.split("|")[1].strip(): line for line in md.splitlines() if line.startswith("| ")}
    assert "2 (100.0 %)" in rows["pose estimation"] and "23.9 %" in rows["pose estimation"]
    assert "7 (100.0 %)" in rows["planning + safety + execution"] and "29 %" in rows["planning + safety + execution"]
    assert "| 0 (0.0 %) | 0 (0.0 %) | 20.2 % |" in rows["... of which with a grasped object"]
    held = _records()
    # Three of mtact's 7 execution failures hold an object; neither its success nor mt3's pose failure
    # holding one counts.
    for i in (0, 1, 7, 9, 11):
        held[i]["seeds"] = {"instance": [0, 1, 2], "secondary": [0, 1, 3], "scene": [i]}
    md = render_markdown(held, {})
    rows = {line.split("|")[1].strip(): line for line in md.splitlines() if line.startswith("| ")}
    assert "| 0 (0.0 %) | 3 (42.9 %) | 20.2 % |" in rows["... of which with a grasped object"]
    paths = write_report(tmp_path, _records(), {"name": "unit"})
    assert paths["causes"].stat().st_size > 1000


def test_macro_table_splits_seen_and_unseen():
    s = summarise(_records())
    assert s["mt3"]["macro_split"]["open"]["seen"]["n"] == 6 and s["mt3"]["macro_split"]["open"]["unseen"]["n"] == 4
    assert s["mt3"]["macro_split"]["open"]["unseen"]["successes"] == 4   # i = 6..9, none a multiple of 5
    row = next(line for line in render_markdown(_records(), {}).splitlines() if line.startswith("| open |"))
    assert "(8/10)" in row and "(4/6)" in row and "(4/4)" in row


def test_throughput_from_the_phase_times_and_not_for_a_resumed_run():
    from mt3.eval.failure_causes import throughput

    config = {"demos": [{"task": "a", "id": "1"}, {"task": "b", "attempt": 0, "rejected": "x"},
                        {"task": "b", "id": "2"}],
              "execution": {"workers": 2, "phase_s": {"demos": 30.0, "episodes": 36.0}}}
    t = throughput(_records(), config)
    assert t["tasks_taught_per_min"] == 4.0 and t["rollouts_per_hour"] == 2000.0
    assert "4.0 tasks taught per minute" in render_markdown(_records(), config)
    assert throughput(_records(), {**config, "resume": True}) is None and throughput(_records(), {}) is None


def test_decision_stages_per_method_and_without_the_added_checks():
    from mt3.eval.report import decision_stage_lines

    recs = _records()
    stages = {"language": 0.002, "segment": 0.010, "embed": 0.003, "retrieve": 0.015, "camera": 0.100,
              "recognize": 0.040, "pose": 0.030}
    for i, r in enumerate(r for r in recs if r["method"] == "mt3"):
        t = {**stages, "pose": 0.030 + 0.01 * i}
        r["plan"] = {"timings": {**t, "decision": sum(t.values()), "decision_cpu": 0.1 + 0.01 * i}}
    recs.append({**recs[0], "plan": {"timings": {"language": 0.5}}})   # refused at the language step: no pose
    lines = decision_stage_lines(recs)
    row = next(line for line in lines if line.startswith("| mt3 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "10"                       # the plan without a pose is left out
    assert cells[2] == "2 / 2" and cells[6] == "100 / 100" and cells[7] == "40 / 40"
    assert cells[8] == "75 / 111"                 # pose: 30..120 ms
    assert cells[9] == "105 / 141"                # decision less camera and recognizer
    assert cells[10] == "145 / 181"               # CPU: 100..190 ms
    assert not any(line.startswith("| mtact |") for line in lines)   # it times no stages
    assert "without checks" in render_markdown(recs, {})


def test_success_is_split_by_scenes_whose_noun_names_several_objects():
    from mt3.eval.report import ambiguity_lines

    recs = _records()
    assert ambiguity_lines(recs) == []                      # older records do not say
    for i, r in enumerate(recs):
        r["same_category"] = 1 if i % 4 == 0 else 0
    lines = ambiguity_lines(recs)
    row = next(line for line in lines if line.startswith("| mt3 |"))
    mt3 = [r for r in recs if r["method"] == "mt3"]
    with_kin = [r for r in mt3 if r["same_category"]]
    assert f"({sum(r['success'] for r in with_kin)}/{len(with_kin)})" in row.split("|")[2]
    assert f"({sum(r['success'] for r in mt3 if not r['same_category'])}/{len(mt3) - len(with_kin)})" in row.split("|")[3]
    assert "several objects" in render_markdown(recs, {})
    for r in recs:
        r["same_category"] = 0
    assert ambiguity_lines(recs) == []                      # no scene was ambiguous
