"""What a controlled experiment (`mt3.eval.experiments`) writes: results.json, the Fig. 4 analogues and a
summary of which of the paper's claims hold here.

    results.json       the protocol and one row per regime: {method: {seen|unseen: [successes, episodes]}}
    fig4a.png          success against the regime axis per method, seen and unseen (95% Wilson intervals)
    fig4b.png          decomposition (MT3, Ret-BC, BC-Ret, BC-BC pooled) against MT-ACT+, with z-test p-values
    fig4c.png          retrieval against BC for alignment and for interaction (pooled as the paper does)
    pareto.png         MT-ACT+ and BC-BC: success against demos per task, marker area ~ tasks (every
                       experiment found beside this one is drawn too, as the paper combines both)
    summary.md         the tables and the claims, each "holds", "does not hold" or "not measured"
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

from mt3.eval.stats import Proportion, two_proportion_z_test, wilson_interval

DECOMPOSED = ("mt3", "ret-bc", "bc-ret", "bc-bc")
MONOLITHIC = "mtact"
#: Fig. 4C: which methods use retrieval (Ret) or BC in each phase.
PHASE_GROUPS = {"alignment": {"Ret": ("ret-bc", "mt3"), "BC": ("bc-bc", "bc-ret")},
                "interaction": {"Ret": ("bc-ret", "mt3"), "BC": ("bc-bc", "ret-bc")}}
SPLITS = ("seen", "unseen")


def success_counts(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, list[int]]]:
    """{method: {"seen" | "unseen": [successes, episodes]}} over a bench run's clean (fault-free) episodes."""
    out: dict[str, dict[str, list[int]]] = {}
    for e in episodes:
        if e.get("fault"):
            continue
        cell = out.setdefault(e["method"], {"seen": [0, 0], "unseen": [0, 0]})[e["split"]]
        cell[0] += bool(e["success"])
        cell[1] += 1
    return out


def pooled(row: dict[str, Any], methods: Iterable[str], splits: Iterable[str] = SPLITS) -> Proportion:
    """Successes over episodes of `methods` on `splits` in one regime row, with its Wilson interval."""
    s = n = 0
    for m in methods:
        for split in splits:
            cell = row["success"].get(m, {}).get(split, [0, 0])
            s, n = s + cell[0], n + cell[1]
    return wilson_interval(s, n)


def z_test(a: Proportion, b: Proportion) -> dict[str, float]:
    """Two-proportion z-test of a against b: {"z", "p"}."""
    z, p = two_proportion_z_test(a.successes, a.n, b.successes, b.n)
    return {"z": round(z, 3), "p": round(p, 4)}


def decomposition(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per regime, the decomposed methods pooled against MT-ACT+ (seen and unseen together) and the z-test."""
    out = []
    for row in rows:
        dec, mono = pooled(row, [m for m in DECOMPOSED if m in row["success"]]), pooled(row, [MONOLITHIC])
        out.append({"regime": row["regime"], "x": row["x"], "decomposed": dec, "monolithic": mono, **z_test(dec, mono)})
    return out


def phases(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Per phase and regime, retrieval pooled against BC (seen and unseen together) and the z-test."""
    out: dict[str, list[dict[str, Any]]] = {}
    for phase, groups in PHASE_GROUPS.items():
        for row in rows:
            ret, bc = pooled(row, groups["Ret"]), pooled(row, groups["BC"])
            out.setdefault(phase, []).append({"regime": row["regime"], "x": row["x"], "Ret": ret, "BC": bc,
                                              **z_test(ret, bc)})
    return out


def percent(p: Proportion) -> str:
    return f"{100 * p.rate:.0f}% [{100 * p.low:.0f}, {100 * p.high:.0f}] ({p.successes}/{p.n})" if p.n else "n/a"


def claims(meta: dict[str, Any], rows: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) for the paper's Fig. 4 claims that this experiment can test."""
    out: list[tuple[str, str, str]] = []
    by_x = {r["x"]: r for r in rows}
    bc_methods = [m for m in ("mtact", "bc-bc", "bc-ret", "ret-bc") if any(m in r["success"] for r in rows)]
    if meta["experiment"] == "size":
        claim = "MT3 with 3 demos per task beats every BC method given 50"
        if 3 in by_x and 50 in by_x and "mt3" in by_x[3]["success"]:
            mt3 = pooled(by_x[3], ["mt3"])
            best = max((pooled(by_x[50], [m]) for m in bc_methods), key=lambda p: p.rate, default=None)
            holds = best is not None and mt3.rate > best.rate
            out.append((claim, "holds" if holds else "does not hold",
                        f"MT3 at 3: {percent(mt3)}; best BC at 50: {percent(best) if best else 'n/a'}"))
        else:
            out.append((claim, "not measured", "this preset has no 3- and 50-demo regimes"))
    dec = decomposition(rows)
    if dec and all(d["monolithic"].n for d in dec):
        wins = [d for d in dec if d["decomposed"].rate > d["monolithic"].rate]
        gaps = [d["decomposed"].rate - d["monolithic"].rate for d in dec]
        verdict = "holds" if len(wins) == len(dec) else "does not hold"
        evidence = "; ".join(f"{d['regime']}: {percent(d['decomposed'])} vs {percent(d['monolithic'])}, p={d['p']}" for d in dec)
        out.append(("decomposition beats monolithic BC (MT-ACT+) in every regime", verdict, evidence))
        if meta["experiment"] == "size" and len(dec) > 1:
            out.append(("... most of all with the fewest demos", "holds" if gaps[0] >= max(gaps) else "does not hold",
                        "gaps " + ", ".join(f"{d['regime']}: {100 * g:+.0f} pts" for d, g in zip(dec, gaps))))
    for phase, entries in phases(rows).items():
        if not all(e["BC"].n and e["Ret"].n for e in entries):
            continue
        wins = sum(e["Ret"].rate > e["BC"].rate for e in entries)
        out.append((f"retrieval beats BC for {phase}", "holds" if wins == len(entries) else "does not hold",
                    "; ".join(f"{e['regime']}: Ret {percent(e['Ret'])} vs BC {percent(e['BC'])}, p={e['p']}" for e in entries)))
    if meta["experiment"] == "diversity" and len(rows) > 1:
        first, last = rows[0], rows[-1]
        if "mtact" in first["success"]:
            a, b = pooled(first, ["mtact"]), pooled(last, ["mtact"])
            out.append(("with more tasks MT-ACT+ gains", "holds" if b.rate > a.rate else "does not hold",
                        f"{first['n_tasks']} tasks: {percent(a)}; {last['n_tasks']} tasks: {percent(b)}"))
        if "mt3" in first["success"]:
            a, b = pooled(first, ["mt3"], ["seen"]), pooled(last, ["mt3"], ["seen"])
            out.append(("with more tasks MT3's seen success drops", "holds" if b.rate < a.rate else "does not hold",
                        f"{first['n_tasks']} tasks: {percent(a)}; {last['n_tasks']} tasks: {percent(b)}"))
    return out


def summary_markdown(meta: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    methods = meta["methods"]
    lines = [f"# Controlled experiment: {meta['experiment']} ({meta['preset']} preset, seed {meta['seed']})", "",
             f"Regimes along {meta['axis']}; {meta['protocol']['rollouts']} evaluations per task, target yaw "
             f"+-{meta['protocol']['yaw_range_deg']:.0f} deg; every method trained and evaluated on the same demos. "
             f"BC recipe: {json.dumps(meta['protocol']['bc'])}.", ""]
    for split in SPLITS:
        lines += [f"## Success on {split} tasks (95% Wilson intervals)", "",
                  "| regime | tasks | demos/task | " + " | ".join(methods) + " |",
                  "|---|---|---|" + "---|" * len(methods)]
        for r in rows:
            cells = [percent(pooled(r, [m], [split])) for m in methods]
            lines.append(f"| {r['regime']} | {r['n_tasks']} | {r['demos_per_task']} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## The paper's claims here", "", "| claim | here | evidence |", "|---|---|---|"]
    lines += [f"| {c} | **{v}** | {e} |" for c, v, e in claims(meta, rows)]
    times = [f"{r['regime']}: {r['wall_time_s'] / 60:.1f} min" for r in rows if r.get("wall_time_s")]
    lines += ["", "Run time per regime (wall, this machine): " + (", ".join(times) or "n/a"), ""]
    return "\n".join(lines)


def _plot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def errorbar(ax, xs, props: list[Proportion], **style) -> None:
    """Success (%) against xs with Wilson error bars (n/a points left out)."""
    ys = [100 * p.rate if p.n else float("nan") for p in props]
    lo = [max(0.0, 100 * (p.rate - p.low)) if p.n else 0 for p in props]
    hi = [max(0.0, 100 * (p.high - p.rate)) if p.n else 0 for p in props]
    ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, **style)


def _axes(ax, meta: dict[str, Any], rows: list[dict[str, Any]], title: str) -> None:
    ax.set_xscale("log")
    ax.set_xticks([r["x"] for r in rows], [str(r["x"]) for r in rows])
    ax.set(xlabel=meta["axis"], ylabel="success (%)", ylim=(-5, 105), title=title)


def plot_fig4a(meta: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> None:
    plt = _plot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, split in zip(axes, SPLITS):
        for m in meta["methods"]:
            errorbar(ax, [r["x"] for r in rows], [pooled(r, [m], [split]) for r in rows], label=m)
        _axes(ax, meta, rows, f"{split} tasks")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_fig4b(meta: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> None:
    plt = _plot()
    dec = decomposition(rows)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    xs = [d["x"] for d in dec]
    errorbar(ax, xs, [d["decomposed"] for d in dec], label="decomposition (MT3, Ret-BC, BC-Ret, BC-BC)")
    errorbar(ax, xs, [d["monolithic"] for d in dec], label="monolithic (MT-ACT+)")
    for d in dec:
        ax.annotate(f"p={d['p']:.2g}", (d["x"], 100), ha="center", fontsize=7)
    _axes(ax, meta, rows, "decomposition vs monolithic BC")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_fig4c(meta: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> None:
    plt = _plot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, (phase, entries) in zip(axes, phases(rows).items()):
        for group in ("Ret", "BC"):
            members = ", ".join(PHASE_GROUPS[phase][group])
            errorbar(ax, [e["x"] for e in entries], [e[group] for e in entries], label=f"{group} ({members})")
        _axes(ax, meta, rows, phase)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_pareto(experiments: list[tuple[dict[str, Any], list[dict[str, Any]]]], path: Path) -> None:
    """MT-ACT+ and BC-BC over every experiment given: success against demos per task, marker area ~ tasks."""
    plt = _plot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, split in zip(axes, SPLITS):
        for i, method in enumerate(("mtact", "bc-bc")):
            for meta, rows in experiments:
                pts = [(r["demos_per_task"], pooled(r, [method], [split]), r["n_tasks"]) for r in rows
                       if method in r["success"]]
                if not pts:
                    continue
                xs, ps, ns = zip(*pts)
                ax.plot(xs, [100 * p.rate for p in ps], color=f"C{i}", ls="-" if meta["experiment"] == "size" else "--",
                        label=f"{method} ({meta['experiment']})")
                ax.scatter(xs, [100 * p.rate for p in ps], s=[8 * n for n in ns], color=f"C{i}", alpha=0.6)
        ax.set_xscale("log")
        ax.set(xlabel="demos per task", ylabel="success (%)", ylim=(-5, 105), title=f"{split} tasks")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _siblings(exp_dir: Path) -> list[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """(meta, rows) of every experiment under exp_dir's parent with a results.json (this one included)."""
    out = []
    for path in sorted(exp_dir.parent.glob("*/results.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict) and {"meta", "rows"} <= set(data):   # an experiment's, not a bench run's
            out.append((data["meta"], data["rows"]))
    return out


def write_experiment(exp_dir: Path, meta: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, Path]:
    """Write results.json, the plots and summary.md into exp_dir; returns their paths."""
    exp_dir = Path(exp_dir)
    paths = {name: exp_dir / name for name in ("results.json", "fig4a.png", "fig4b.png", "fig4c.png", "pareto.png",
                                               "summary.md")}
    paths["results.json"].write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    plot_fig4a(meta, rows, paths["fig4a.png"])
    plot_fig4b(meta, rows, paths["fig4b.png"])
    plot_fig4c(meta, rows, paths["fig4c.png"])
    plot_pareto(_siblings(exp_dir), paths["pareto.png"])
    paths["summary.md"].write_text(summary_markdown(meta, rows))
    return paths
