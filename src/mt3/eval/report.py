"""Turn episode records into `results.json`, `report.md` and a success-by-macro-skill plot.

An episode record is a flat dict with at least: method, task, skill, macro, split ("seen"|"unseen"),
success (bool), failure (stage or None), timings {decision_s, planning_s, motion_s, episode_s}; an
episode under an injected fault has `fault` set and counts only in the fault table (`fault_report`).
"""
from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from mt3.config import json_default
from mt3.eval.attribution import STAGES
from mt3.eval.failure_causes import cause_lines, failure_counts, plot_causes, throughput, throughput_lines
from mt3.eval.fault_report import fault_lines, fault_rows
from mt3.eval.stats import Proportion, two_proportion_z_test, wilson_interval


def proportion(records: Iterable[dict[str, Any]]) -> Proportion:
    records = list(records)
    return wilson_interval(sum(bool(r["success"]) for r in records), len(records))


def _methods(records: list[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(r["method"] for r in records))


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per method: overall / seen / unseen / per-macro success with Wilson CIs, failures, timings."""
    out: dict[str, Any] = {}
    for method in _methods(records):
        mine = [r for r in records if r["method"] == method]
        timing = {
            key: _quantiles([r["timings"][key] for r in mine if key in r["timings"]])
            for key in ("decision_s", "planning_s", "motion_s", "episode_s")
        }
        out[method] = {
            "overall": proportion(mine).__dict__,
            "seen": proportion(r for r in mine if r["split"] == "seen").__dict__,
            "unseen": proportion(r for r in mine if r["split"] == "unseen").__dict__,
            "macro": {m: proportion(r for r in mine if r["macro"] == m).__dict__ for m in _macros(mine)},
            "macro_split": {m: {split: proportion(r for r in mine if r["macro"] == m and r["split"] == split).__dict__
                                for split in ("seen", "unseen")} for m in _macros(mine)},
            "failures": dict(Counter(r["failure"] for r in mine if not r["success"])),
            "timings": timing,
        }
    return out


def _macros(records: list[dict[str, Any]]) -> list[str]:
    return sorted({r["macro"] for r in records})


def _quantiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "p90": float(np.quantile(v, 0.9)), "mean": float(v.mean())}


def _fmt(p: dict[str, Any]) -> str:
    return str(Proportion(**p))


def _inputs(config: dict[str, Any]) -> str:
    """Which perception inputs the methods computed and which the simulator handed them (privileged)."""
    seg = config.get("segmenter", "truth")
    planning = config.get("planning_scene", "truth")
    privileged = []
    if seg == "truth":
        privileged.append("the target's segmentation mask (demos and rollouts)")
    if planning == "truth":
        privileged.append("the planner's collision geometry of every object, occluded ones included (planning scene: truth)")
    else:   # mt3.sim.observed_scene: what its observed scene still takes from the simulator
        privileged.append("for the observed planning scene, the simulator's labels of the held object's pixels and "
                          "the true shape of a held object the camera does not see (attached to the gripper)")
    own = ([f"segmentation by the {seg} segmenter, demos included"] if seg != "truth" else []) + (
        ["the planning scene (observed): the head camera's depth cloud at each plan, the robot's own pixels removed "
         "(by the simulator's geom labels, as a self-filter rendering the robot's model at its joints would), "
         "voxelised, plus the known table; unseen space counts as free"] if planning != "truth" else [])
    return ((f" Computed by the methods: {'; '.join(own)}." if own else "")
            + (f" Privileged inputs (simulator ground truth): {'; '.join(privileged)}." if privileged else
               " No privileged simulator input."))


#: The decision stages a plan times (`Plan.timings`, seconds), in pipeline order, and the checks mt3 adds to
#: the paper's pipeline (the camera drift check, the shape recognizer).
DECISION_STAGES = ("language", "segment", "embed", "retrieve", "camera", "recognize", "pose")
ADDED_CHECKS = ("camera", "recognize")


def decision_stage_lines(records: list[dict[str, Any]]) -> list[str]:
    """Median / p90 (ms) of each decision stage, per method whose plans time them, and of the paper's
    pipeline alone (the decision less the `ADDED_CHECKS`), over the plans that reached a pose."""
    rows = []
    for m in _methods(records):
        timed = [t for r in records if r["method"] == m
                 for t in [((r.get("plan") or {}).get("timings") or {})] if "pose" in t and "decision" in t]
        if not timed:
            continue
        cells = [_ms(_quantiles([t[k] for t in timed if k in t])) for k in DECISION_STAGES]
        core = _quantiles([t["decision"] - sum(t.get(k, 0.0) for k in ADDED_CHECKS) for t in timed])
        cpu = [t["decision_cpu"] for t in timed if "decision_cpu" in t]
        rows.append(f"| {m} | {len(timed)} | " + " | ".join(cells) + f" | {_ms(core)} | "
                    + (_ms(_quantiles(cpu)) if cpu else "-") + " |")
    if not rows:
        return []
    return ["", "Decision stages (median / p90, ms of wall time, over the plans that reached a pose estimate); "
            "*without checks*: the decision less the camera drift check and the shape recognizer, which the paper's "
            "pipeline has not; *CPU*: the whole decision's CPU time in its process, which other jobs on the machine "
            "do not inflate as they do the wall times.",
            "", "| method | plans | " + " | ".join(DECISION_STAGES) + " | without checks | CPU |",
            "|---|---|" + "---|" * (len(DECISION_STAGES) + 2), *rows]


def ambiguity_lines(records: list[dict[str, Any]]) -> list[str]:
    """Success per method in scenes that hold other instances of the target's category (`same_category`
    > 0: the command's noun names them too) and in those that hold none; [] when no record says."""
    known = [r for r in records if r.get("same_category") is not None]
    if not any(r["same_category"] for r in known):
        return []
    lines = ["", "## Scenes where the noun names several objects", "",
             "A scene may hold other instances of the target's category; the command names them too, and the "
             "success check counts only the target (for a seen task, the demonstrated instance). With "
             "ground-truth masks a method is told which one it is.", "",
             "| method | with another instance of the target's category | without |", "|---|---|---|"]
    for m in _methods(known):
        mine = [r for r in known if r["method"] == m]
        lines.append(f"| {m} | {proportion(r for r in mine if r['same_category'])} | "
                     f"{proportion(r for r in mine if not r['same_category'])} |")
    return lines


def _ms(q: dict[str, float] | None) -> str:
    return "n/a" if q is None else f"{1000 * q['median']:.0f} / {1000 * q['p90']:.0f}"


def clean(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The episodes without an injected fault (the success, attribution and timing tables are theirs)."""
    return [r for r in records if not r.get("fault")]


def render_markdown(records: list[dict[str, Any]], config: dict[str, Any]) -> str:
    everything, records = records, clean(records)
    summary = summarise(records)
    methods = list(summary)
    lines = [
        f"# mt3 benchmark: {config.get('name', '')}",
        "",
        (f"**Partial run: {config['partial']} journaled so far** (they run in a shuffled order, so these are a "
         "uniform sample; `mt3 bench --resume` finishes the run).\n\n" if config.get("partial") else "")
        + f"Methods: {', '.join(methods)}. Episodes: {len(records)}. "
        f"Suite: {json.dumps(config.get('suite', {}))}."
        + (f" Perception: {config['encoder']} encoder, {config['estimator']} pose estimator"
           f"{', shape recognizer' if config.get('recognizer') == 'shape' else ''}"
           f"{', camera drift check against the demos' if config.get('camera_check') == 'demo' else ''}."
           if "estimator" in config else "")
        + (f" Workspace (derived from the demos, world frame, m): lo {_xyz(config['workspace']['lo'])}, "
           f"hi {_xyz(config['workspace']['hi'])}." if "workspace" in config else "")
        + (_fallbacks(records) if config.get("estimator") == "learned" else "")
        + _inputs(config),
        "",
        "Success rates are percentages with 95% Wilson intervals and (successes/episodes).",
        "",
        "## Success",
        "",
        "| method | overall | seen instances | unseen instances |",
        "|---|---|---|---|",
    ]
    for m in methods:
        s = summary[m]
        lines.append(f"| {m} | {_fmt(s['overall'])} | {_fmt(s['seen'])} | {_fmt(s['unseen'])} |")
    lines += ["", "## Success by macro skill (Fig. 6A)", "",
              "| macro skill | " + " | ".join(f"{m} | {m} seen | {m} unseen" for m in methods) + " |",
              "|---|" + "---|" * (3 * len(methods))]
    for macro in _macros(records):
        cells = [" | ".join(_fmt(p) for p in (summary[m]["macro"][macro], *summary[m]["macro_split"][macro].values()))
                 if macro in summary[m]["macro"] else "n/a | n/a | n/a" for m in methods]
        lines.append(f"| {macro} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Failure attribution",
        "",
        "Each failed episode is classed by the first stage that went wrong, against simulator ground "
        "truth: **retrieval** (wrong micro skill or object category retrieved, or no demo), "
        "**segmentation**, **pose estimation** (alignment pose off the true transferred pose, or the "
        "estimator refused to move), **planning** (no collision-free motion), **safety** (the safety "
        "monitor refused a motion of an otherwise right decision) or **execution** "
        "(everything upstream was right, yet the interaction failed).",
        "",
        "| method | " + " | ".join(STAGES) + " |",
        "|---|" + "---|" * len(STAGES),
    ]
    for m in methods:
        f = summary[m]["failures"]
        lines.append(f"| {m} | " + " | ".join(str(f.get(s, 0)) for s in STAGES) + " |")
    lines += cause_lines(records)
    lines += ambiguity_lines(records)
    lines += ["", "## Timings (median / p90, ms)", "",
              "| method | decision | planning | motion | episode |", "|---|---|---|---|---|"]
    for m in methods:
        t = summary[m]["timings"]
        lines.append(f"| {m} | {_ms(t['decision_s'])} | {_ms(t['planning_s'])} | {_ms(t['motion_s'])} | {_ms(t['episode_s'])} |")
    lines += decision_stage_lines(records)
    lines += throughput_lines(records, config)
    lines += fault_lines(everything)
    lines += _seed_lines(records)
    if len(methods) > 1:
        ref = methods[0]
        lines += ["", f"## Comparison against {ref} (two-proportion z-test, overall)", "",
                  "| method | difference | z | p |", "|---|---|---|---|"]
        r = summary[ref]["overall"]
        for m in methods[1:]:
            o = summary[m]["overall"]
            z, p = two_proportion_z_test(o["successes"], o["n"], r["successes"], r["n"])
            diff = 100 * (o["successes"] / max(o["n"], 1) - r["successes"] / max(r["n"], 1))
            lines.append(f"| {m} | {diff:+.1f} pts | {z:.2f} | {p:.3g} |")
    return "\n".join(lines) + "\n"


def plot_by_macro(records: list[dict[str, Any]], path: Path) -> None:
    """Grouped bar chart of success per macro skill (the analogue of Fig. 6A): per method a bar for the seen
    and one (hatched) for the unseen instances, with Wilson error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarise(records)
    methods, macros = list(summary), _macros(records) + ["overall"]
    bars = [(m, split) for m in methods for split in ("seen", "unseen")]
    width = 0.8 / len(bars)
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(macros) * max(1, len(bars) / 2)), 4))
    for i, (m, split) in enumerate(bars):
        props = [summary[m][split] if k == "overall" else summary[m]["macro_split"].get(k, {}).get(split)
                 for k in macros]
        rates = [100 * p["successes"] / p["n"] if p and p["n"] else 0 for p in props]
        lo = [max(0.0, r - 100 * p["low"]) if p and p["n"] else 0 for r, p in zip(rates, props)]
        hi = [max(0.0, 100 * p["high"] - r) if p and p["n"] else 0 for r, p in zip(rates, props)]
        x = np.arange(len(macros)) + (i - (len(bars) - 1) / 2) * width
        ax.bar(x, rates, width, yerr=[lo, hi], capsize=2, label=f"{m} {split}", color=f"C{i // 2}",
               hatch="//" if split == "unseen" else None, edgecolor="white" if split == "unseen" else None)
    ax.set_xticks(np.arange(len(macros)), macros, rotation=30, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.set_title("Success by macro skill (95% Wilson intervals)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _seed_lines(records: list[dict[str, Any]]) -> list[str]:
    """Every task's instance seeds and evaluation scene seeds (numpy SeedSequence entropy)."""
    tasks: dict[str, dict[str, Any]] = {}
    for r in records:
        if "seeds" not in r:
            continue
        t = tasks.setdefault(r["task"], {"split": r["split"], "seeds": r["seeds"], "scenes": []})
        if r["seeds"]["scene"] not in t["scenes"]:
            t["scenes"].append(r["seeds"]["scene"])
    if not tasks:
        return []
    out = ["", "## Seeds", "",
           "Instance i of category c is drawn from `numpy.random.default_rng([seed, crc32(c), i])`, scene k of "
           "task t from `default_rng([seed, crc32(t), k])` (demonstrations k = 0, 1, ...; evaluations 1000 + k).",
           "", "| task | split | instance seed | held-object seed | evaluation scene seeds |", "|---|---|---|---|---|"]
    for task, t in tasks.items():
        sec = t["seeds"]["secondary"]
        scenes = "; ".join(str(s) for s in t["scenes"])
        out.append(f"| {task} | {t['split']} | {t['seeds']['instance']} | {sec if sec else '-'} | {scenes} |")
    return out


def write_report(run_dir: Path, records: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, Path]:
    """Write results.json, report.md and success_by_macro.png into `run_dir`; return their paths."""
    run_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "results": run_dir / "results.json",
        "report": run_dir / "report.md",
        "plot": run_dir / "success_by_macro.png",
        "causes": run_dir / "failure_causes.png",
    }
    payload = {"config": config, "summary": summarise(clean(records)), "faults": fault_rows(records),
               "failure_causes": failure_counts(clean(records)), "throughput": throughput(clean(records), config),
               "episodes": records}
    paths["results"].write_text(json.dumps(payload, indent=1, default=json_default))
    paths["report"].write_text(render_markdown(records, config))
    plot_by_macro(clean(records), paths["plot"])
    plot_causes(clean(records), paths["causes"])
    return paths



def _xyz(v) -> str:
    return "(" + ", ".join(f"{float(x):.2f}" for x in v) + ")"


def _fallbacks(records: list[dict]) -> str:
    """" Pose estimates from the registration fallback: k of n." over the episodes that estimated a pose."""
    sources = [(r.get("plan") or {}).get("extras", {}).get("pose_source") for r in records]
    sources = [s for s in sources if s]
    if not sources:
        return ""
    return (f" Pose estimates answered by the registration fallback (the learned proposals failed the "
            f"overlap check): {sources.count('registration')} of {len(sources)}.")
