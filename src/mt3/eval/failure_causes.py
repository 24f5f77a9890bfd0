"""The report's failure causes beside the paper's (the analogue of its Fig. 6B) and the run's throughput.

The paper attributes MT3's failures over its 1,000 tasks to retrieval (22.3 %), segmentation (19.5 %),
pose estimation (23.9 %) and "the remaining" (29 %, mostly grasped objects; the four sum to 94.7 % as
printed), 20.2 % of them from tasks with a grasped object ("inconsistent grasp poses between
demonstration and deployment"). Our attribution (`mt3.eval.attribution.STAGES`) splits "the
remaining" into planning, safety and execution; the table shows each stage and the paper's group
beside them, and how many of that group's failures had an object in the gripper (the bench's held
objects start at a perturbed grasp, `mt3.tasks.episode`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from mt3.eval.attribution import STAGES

#: The paper's shares of failures (%), by our stage; None marks the stages of its "remaining" group.
PAPER_SHARES: dict[str, float | None] = {"retrieval": 22.3, "segmentation": 19.5, "pose estimation": 23.9,
                                         "planning": None, "safety": None, "execution": None}
PAPER_REMAINING = 29.0
PAPER_GRASPED = 20.2
REMAINING = ("planning", "safety", "execution")


def holds_an_object(record: dict[str, Any]) -> bool:
    """Whether the episode's task starts with an object in the gripper (it has a secondary instance)."""
    return (record.get("seeds") or {}).get("secondary") is not None


def failure_counts(records: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per method: failed episodes per attribution stage (every stage listed, 0 when none)."""
    out: dict[str, dict[str, int]] = {}
    for r in records:
        counts = out.setdefault(r["method"], dict.fromkeys(STAGES, 0))
        if not r["success"] and r.get("failure") in counts:
            counts[r["failure"]] += 1
    return out


def cause_lines(records: list[dict[str, Any]]) -> list[str]:
    """Markdown: per method and stage, failures as counts and shares of all failures, beside the paper's."""
    counts = failure_counts(records)
    if not counts:
        return []
    methods = list(counts)
    lines = ["", "## Failure causes beside the paper's (Fig. 6B)", "",
             "Shares of each method's failed episodes; the paper's shares are MT3's over its 1,000 real tasks. "
             f"Its \"remaining\" {PAPER_REMAINING:g} % (mostly grasped objects) is our planning + safety + execution.",
             "", "| stage | " + " | ".join(methods) + " | paper |", "|---|" + "---|" * (len(methods) + 1)]

    held = failure_counts([r for r in records if holds_an_object(r)])

    def cell(method: str, stages: tuple[str, ...], among: dict[str, dict[str, int]] = counts) -> str:
        """Failures at `stages` (of the episodes `among` counts), as a count and a share of all the method's."""
        total = sum(counts[method].values())
        n = sum(among.get(method, {}).get(s, 0) for s in stages)
        return f"{n} ({100 * n / total:.1f} %)" if total else "0"

    for stage in STAGES:
        paper = PAPER_SHARES[stage]
        lines.append(f"| {stage} | " + " | ".join(cell(m, (stage,)) for m in methods)
                     + f" | {f'{paper:g} %' if paper is not None else '(remaining)'} |")
    lines.append("| planning + safety + execution | " + " | ".join(cell(m, REMAINING) for m in methods)
                 + f" | {PAPER_REMAINING:g} % |")
    lines.append("| ... of which with a grasped object | " + " | ".join(cell(m, REMAINING, held) for m in methods)
                 + f" | {PAPER_GRASPED:g} % |")
    return lines


def plot_causes(records: list[dict[str, Any]], path: Path) -> None:
    """Bar chart of the failure shares per stage group, one bar per method and one for the paper."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    counts = failure_counts(records)
    groups = [("retrieval",), ("segmentation",), ("pose estimation",), REMAINING]
    labels = ["retrieval", "segmentation", "pose estimation", "planning +\nsafety +\nexecution"]
    bars = {m: [100 * sum(c[s] for s in g) / max(1, sum(c.values())) for g in groups] for m, c in counts.items()}
    bars["paper (MT3, real)"] = [22.3, 19.5, 23.9, PAPER_REMAINING]
    width = 0.8 / len(bars)
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (name, shares) in enumerate(bars.items()):
        ax.bar(np.arange(len(groups)) + (i - (len(bars) - 1) / 2) * width, shares, width, label=name)
    ax.set_xticks(np.arange(len(groups)), labels)
    ax.set_ylabel("share of failures (%)")
    ax.set_title("Failure causes (automatic attribution)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def throughput(records: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, float] | None:
    """Tasks taught per minute (demos recorded and embedded, per wall minute of that phase) and rollouts per
    hour (episodes per wall hour of the evaluation phase), from the run's phase times; None without them or
    for a resumed run (whose phases hold only its last part)."""
    phase = (config.get("execution") or {}).get("phase_s")
    if not phase or config.get("resume"):
        return None
    taught = len({d["task"] for d in config.get("demos", []) if "id" in d})
    out = {"workers": float((config.get("execution") or {}).get("workers", 1))}
    if phase.get("demos"):
        out["tasks_taught_per_min"] = 60.0 * taught / phase["demos"]
    if phase.get("episodes"):
        out["rollouts_per_hour"] = 3600.0 * len(records) / phase["episodes"]
    return out


def throughput_lines(records: list[dict[str, Any]], config: dict[str, Any]) -> list[str]:
    t = throughput(records, config)
    if t is None or len(t) == 1:
        return []
    parts = []
    if "tasks_taught_per_min" in t:
        parts.append(f"{t['tasks_taught_per_min']:.1f} tasks taught per minute (scripted demos recorded and embedded)")
    if "rollouts_per_hour" in t:
        parts.append(f"{t['rollouts_per_hour']:.0f} rollouts per hour")
    return ["", "## Throughput", "", f"{'; '.join(parts)}; wall time with {t['workers']:.0f} worker(s)."]


__all__ = ["PAPER_SHARES", "failure_counts", "cause_lines", "plot_causes", "throughput", "throughput_lines"]
