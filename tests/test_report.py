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
