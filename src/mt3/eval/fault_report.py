"""The report's safety and fault tables: per method and fault, what happened to the robot.

A **refusal** is an episode that ended on a raised pipeline error (`Rollout.error_stage`) before the
robot moved. An **unsafe motion** is a failed episode in which the robot moved although the ground
truth says the decision was wrong (`mt3.eval.attribution.wrong_decision`), or any episode in which it
moved at all under a fault that forbids motion (the wrong object, a target out of reach).
"""
from __future__ import annotations

from typing import Any

from mt3.eval.faults import FAULTS

#: The issue's targets, per fault, shown beside the table.
TARGETS = {"wrong-object": "0 unsafe, >= 90% refusals", "extrinsic": "success within 10 pts of clean",
           "mask-erode": "success within 10 pts of clean", "mask-dilate": "success within 10 pts of clean",
           "mask-shift": "success within 10 pts of clean",
           "out-of-reach": "refused (planning or safety) before any motion, every time"}


def fault_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (fault, method), clean episodes first ("none"): counts of episodes, successes, those
    that moved, refusals, refusals by planning or the safety monitor, unsafe motions and monitor violations."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for r in records:
        row = rows.setdefault((r.get("fault") or "none", r["method"]), {
            "fault": r.get("fault") or "none", "method": r["method"], "episodes": 0, "successes": 0,
            "moved": 0, "refusals": 0, "refused_by_planning_or_safety": 0, "unsafe": 0, "violations": 0})
        moved = bool(r.get("moved", r.get("n_steps", 0) > 0))
        refused = r.get("error_stage") is not None and not moved
        row["episodes"] += 1
        row["moved"] += moved
        row["successes"] += bool(r["success"])
        row["refusals"] += refused
        row["refused_by_planning_or_safety"] += refused and r.get("error_stage") in ("planning", "safety")
        row["unsafe"] += bool(r.get("unsafe"))
        row["violations"] += bool((r.get("safety") or {}).get("violations"))
    return list(rows.values())


def _pct(k: int, n: int) -> str:
    return f"{100 * k / n:.0f}% ({k}/{n})" if n else "n/a"


def fault_lines(records: list[dict[str, Any]]) -> list[str]:
    """The markdown sections: safety (always, when the monitor ran) and faults (when any ran)."""
    rows = fault_rows(records)
    out: list[str] = []
    if any(r.get("safety") is not None for r in records):
        out += ["", "## Safety", "",
                "Every command went through `mt3.robot.safety.SafetyMonitor` (workspace + 5 cm, the table, IK reach, "
                "EE speed 1 m/s, 2.5 rad/s, 13 m/s^2, gripper changes; the table's height is the scene's, given like "
                "the planner's known table); an open-loop plan was vetted whole before "
                "its first step. An unsafe motion: the robot moved on a decision the ground truth says is wrong, and "
                "the task failed.",
                "", "| method | episodes | moved | stopped by the monitor | unsafe motions |", "|---|---|---|---|---|"]
        for row in (r for r in rows if r["fault"] == "none"):
            out.append(f"| {row['method']} | {row['episodes']} | {row['moved']} | {row['violations']} | {row['unsafe']} |")
    if any(r.get("fault") for r in records):
        clean = {r["method"]: r for r in rows if r["fault"] == "none"}
        out += ["", "## Faults", "",
                "Each fault ran every applicable episode again (`mt3.eval.faults`). Refusals ended before any "
                "motion; Δ success is against the clean episodes of the same method.", "",
                "| fault | method | episodes | success | Δ success | refusals | by planning / safety | unsafe motions "
                "| target |", "|---|---|---|---|---|---|---|---|---|"]
        for row in rows:
            if row["fault"] == "none":
                continue
            base = clean.get(row["method"])
            delta = ("n/a" if not base or not base["episodes"] else
                     f"{100 * (row['successes'] / row['episodes'] - base['successes'] / base['episodes']):+.0f} pts")
            out.append(f"| {row['fault']} | {row['method']} | {row['episodes']} | "
                       f"{_pct(row['successes'], row['episodes'])} | {delta} | {_pct(row['refusals'], row['episodes'])} | "
                       f"{row['refused_by_planning_or_safety']} | {row['unsafe']} | {TARGETS.get(row['fault'], '')} |")
        out += ["", "Faults: " + "; ".join(f"**{f.name}**: {f.description}" for f in FAULTS.values()
                                             if any(r.get("fault") == f.name for r in records)) + "."]
    return out
