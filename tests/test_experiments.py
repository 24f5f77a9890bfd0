"""The controlled experiments (Fig. 4): the statistics against hand-computed values, the claims' verdicts,
the protocols' sizes, and a two-regime, two-method miniature of each experiment end to end."""
from __future__ import annotations

import json
import math

import pytest

from mt3.errors import ConfigError
from mt3.eval.experiment_report import claims, decomposition, phases, pooled, z_test
from mt3.eval.experiments import PROTOCOLS, Regime, protocol, regime_config, run_experiment


def _row(x, success, regime=None, n_tasks=12, demos=None):
    return {"regime": regime or str(x), "x": x, "demos_per_task": demos or x, "n_tasks": n_tasks, "success": success}


def test_pooling_and_the_z_test_match_hand_computed_values():
    row = _row(1, {"mt3": {"seen": [9, 12], "unseen": [3, 8]}, "bc-bc": {"seen": [2, 12], "unseen": [0, 8]},
                   "mtact": {"seen": [1, 12], "unseen": [1, 8]}})
    p = pooled(row, ["mt3", "bc-bc"])
    assert (p.successes, p.n) == (14, 40)
    # Wilson by hand: p=0.35, z=1.959964, n=40
    z, n, ph = 1.959964, 40, 0.35
    centre = (ph + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert p.low == pytest.approx(centre - half, abs=1e-5) and p.high == pytest.approx(centre + half, abs=1e-5)
    assert pooled(row, ["mt3"], ["seen"]).rate == pytest.approx(0.75)
    # pooled z-test by hand: 14/40 against 2/20
    pp = 16 / 60
    z_hand = (14 / 40 - 2 / 20) / math.sqrt(pp * (1 - pp) * (1 / 40 + 1 / 20))
    test = z_test(p, pooled(row, ["mtact"]))
    assert test["z"] == pytest.approx(z_hand, abs=1e-3)
    assert test["p"] == pytest.approx(math.erfc(abs(z_hand) / math.sqrt(2)), abs=1e-4)
    assert pooled(row, ["ret-bc"]).n == 0   # a method that did not run counts nothing


def test_decomposition_pools_the_four_decomposed_methods_and_phases_group_by_what_each_phase_uses():
    cell = lambda s: {"seen": [s, 10], "unseen": [0, 10]}   # noqa: E731
    row = _row(5, {"mt3": cell(8), "ret-bc": cell(6), "bc-ret": cell(4), "bc-bc": cell(2), "mtact": cell(1)})
    dec = decomposition([row])[0]
    assert (dec["decomposed"].successes, dec["decomposed"].n) == (20, 80)
    assert (dec["monolithic"].successes, dec["monolithic"].n) == (1, 20)
    ph = phases([row])
    assert ph["alignment"][0]["Ret"].successes == 8 + 6 and ph["alignment"][0]["BC"].successes == 2 + 4
    assert ph["interaction"][0]["Ret"].successes == 8 + 4 and ph["interaction"][0]["BC"].successes == 2 + 6


def _verdicts(meta, rows):
    return {c: v for c, v, _ in claims(meta, rows)}


def test_claims_say_holds_does_not_hold_or_not_measured_from_the_numbers():
    strong = {"mt3": {"seen": [11, 12], "unseen": [7, 8]}}
    weak = {m: {"seen": [3, 12], "unseen": [1, 8]} for m in ("mtact", "bc-bc", "bc-ret", "ret-bc")}
    rows = [_row(x, {**strong, **weak}) for x in (1, 3, 50)]
    v = _verdicts({"experiment": "size"}, rows)
    assert v["MT3 with 3 demos per task beats every BC method given 50"] == "holds"
    assert v["decomposition beats monolithic BC (MT-ACT+) in every regime"] == "holds"
    # a BC method at 50 demos as good as MT3 at 3: the claim fails
    rows[2]["success"]["bc-bc"] = {"seen": [12, 12], "unseen": [8, 8]}
    assert _verdicts({"experiment": "size"}, rows)["MT3 with 3 demos per task beats every BC method given 50"] == \
        "does not hold"
    assert _verdicts({"experiment": "size"}, rows[:1])["MT3 with 3 demos per task beats every BC method given 50"] == \
        "not measured"
    div = [_row(10, {"mt3": {"seen": [9, 10], "unseen": [5, 20]}, "mtact": {"seen": [1, 10], "unseen": [1, 20]}},
                n_tasks=10),
           _row(50, {"mt3": {"seen": [30, 50], "unseen": [9, 20]}, "mtact": {"seen": [20, 50], "unseen": [5, 20]}},
                n_tasks=50)]
    v = _verdicts({"experiment": "diversity"}, div)
    assert v["with more tasks MT-ACT+ gains"] == "holds" and v["with more tasks MT3's seen success drops"] == "holds"


def test_the_protocols_have_the_papers_sizes():
    size, div = PROTOCOLS[("size", "full")], PROTOCOLS[("diversity", "full")]
    assert [r.demos_per_task for r in size.regimes] == [1, 3, 5, 10, 20, 50]
    assert len(size.skills) == 4 and all(r.tasks_per_skill == 3 for r in size.regimes) and len(size.unseen) == 2
    assert [div.n_tasks(r) for r in div.regimes] == [10, 30, 50]
    assert {div.n_tasks(r) * r.demos_per_task for r in div.regimes} == {150}
    assert size.yaw_range_deg == 180.0 and size.rollouts == 3
    for proto in PROTOCOLS.values():   # every regime's suite has the seen and unseen tasks the protocol says
        from mt3.tasks.suite import TaskSuite

        for regime in proto.regimes:
            suite = TaskSuite(regime_config(proto, regime, 0, __import__("pathlib").Path("unused")).suite_config())
            assert sum(t.split == "seen" for t in suite) == proto.n_tasks(regime)
            assert sum(t.split == "unseen" for t in suite) == len(proto.unseen) * len(proto.skills)
    with pytest.raises(ConfigError, match="unknown experiment"):
        protocol("speed")
    with pytest.raises(ConfigError, match="regime needs"):
        Regime(0, 3)


@pytest.mark.parametrize("name", ["size", "diversity"])
def test_a_two_regime_two_method_miniature_runs_end_to_end_and_resumes(name, tmp_path):
    bc = {"size": "tiny", "steps": 8, "trajectories_per_demo": 2, "batch_size": 8, "eval_every": 4}
    regimes = (Regime(1, 1), Regime(2, 1)) if name == "size" else (Regime(2, 1), Regime(1, 2))
    proto = protocol(name, "cpu", skills=("press button",), regimes=regimes, unseen=(4,), rollouts=1, bc=bc,
                     max_steps=120)
    exp_dir = run_experiment(proto, seed=3, out=tmp_path, methods=("mt3", "mtact"))
    data = json.loads((exp_dir / "results.json").read_text())
    rows = data["rows"]
    assert [r["regime"] for r in rows] == [r.label for r in regimes]
    # every method learnt from the regime's demos: size adds demos per task, diversity spreads a fixed budget
    assert [r["n_demos"] for r in rows] == ([1, 2] if name == "size" else [2, 2])
    assert [r["n_tasks"] for r in rows] == ([1, 1] if name == "size" else [1, 2])
    for r in rows:
        assert set(r["success"]) == {"mt3", "mtact"}
        assert all(r["success"][m]["unseen"][1] == 1 for m in ("mt3", "mtact"))
        assert all(r["success"][m]["seen"][1] == r["n_tasks"] for m in ("mt3", "mtact"))
    for f in ("fig4a.png", "fig4b.png", "fig4c.png", "pareto.png", "summary.md"):
        assert (exp_dir / f).stat().st_size > 0
    summary = (exp_dir / "summary.md").read_text()
    assert "## The paper's claims here" in summary and "decomposition beats monolithic" in summary
    # resumable: a second run re-reads the finished regimes (their journals) and writes the same rows
    again = json.loads((run_experiment(proto, seed=3, out=tmp_path, methods=("mt3", "mtact")) / "results.json")
                       .read_text())["rows"]
    assert [r["success"] for r in again] == [r["success"] for r in rows]
