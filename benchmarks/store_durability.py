"""DemoStore durability, measured: SIGKILLed writers, concurrent writers with a reader, damaged files.

Run: `.venv/bin/python benchmarks/store_durability.py` (about 2-3 minutes on 2 busy cores).
Targets (issue 14, item 5): 0 committed demos lost, 0 corrupt reads, a StoreError naming the damaged
file, and `mt3 demos repair` restoring the last good version.

(a) --trials writers (default 50) add `add_many` batches of 4 small demos (48x64 px, 30 poses) into
    one store, auto-compacting every 5 commits, and are SIGKILLed U(0, 0.4 s) after their first batch
    began (seeded). After each kill the store is reopened in this process: every demo whose commit
    was logged must be there, no batch in part, the new rows and 16 older ones read back exactly;
    every row is read back at the end.
(b) --writers processes (default 4) add --batches batches (default 60) each, auto-compacting every
    8 commits, so compactions race appends (LanceDB logs a WARN line for each compaction that lost
    the race; the writer retries), while a reader process lists, reads back and searches continuously.
(c) a store of 6 commits is copied --repeats times per damage kind: the newest fragment's data file
    or the newest manifest truncated at a random length or with 1-8 random bytes flipped; each copy
    is read in full (a StoreError must name the file and the repair command), then repaired
    (`mt3.data.repair.repair_store`) and every demo outside the damaged commit read back exactly.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from mt3.data.durability import DAMAGE_KINDS, concurrent_trial, corruption_trials, kill_trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50, help="SIGKILL trials (a)")
    parser.add_argument("--writers", type=int, default=4, help="concurrent writer processes (b)")
    parser.add_argument("--batches", type=int, default=60, help="add_many batches per concurrent writer (b)")
    parser.add_argument("--repeats", type=int, default=10, help="damaged copies per damage kind (c)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    console = Console(width=130)
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mt3-durability-") as tmp:
        root = Path(tmp)
        kill = kill_trials(root, args.trials, rng)
        print(f"  (a) kill trials done in {kill['seconds']:.0f} s", file=sys.stderr, flush=True)
        conc = concurrent_trial(root, rng, writers=args.writers, batches=args.batches)
        print(f"  (b) concurrent writers done in {conc['seconds']:.0f} s", file=sys.stderr, flush=True)
        damage = corruption_trials(root, rng, repeats=args.repeats)

    table = Table(title=f"DemoStore durability (seed {args.seed}; small 48x64 demos, 4 per add_many)")
    for column in ("trial", "cases", "committed", "lost committed", "corrupt reads", "detected, file named",
                   "repaired", "time"):
        table.add_column(column, justify="left" if column == "trial" else "right")
    table.add_row("(a) SIGKILL in an add_many loop", str(kill["trials"]), str(kill["committed"]), str(kill["lost"]),
                  str(kill["corrupt"]), "", "", f"{kill['seconds']:.0f} s")
    table.add_row(f"(b) {conc['writers']} writers + 1 reader", "1", f"{conc['committed']} / {conc['expected']}",
                  str(conc["lost"]), str(conc["corrupt"]), "", "", f"{conc['seconds']:.0f} s")
    for kind in DAMAGE_KINDS:
        r = damage[kind]
        table.add_row(f"(c) {kind} ({'newest fragment' if kind.endswith('data') else 'newest version'})",
                      str(r["cases"]), "", str(r["lost"]), f"{r['silent']} silent, {r['corrupt_after']} after repair",
                      f"{r['detected']} / {r['cases'] - r['harmless']}", f"{r['repaired']} / {r['cases']}",
                      f"{r['seconds']:.1f} s")
    console.print(table)
    console.print(f"(a) {kill['killed_in_add_many']} of {kill['trials']} kills landed inside add_many; {kill['read']} "
                  f"read-backs; {kill['rows']} rows at the end in {kill['fragments']} fragments (rows beyond the "
                  f"committed count: commits that finished just before the kill, unlogged); batches in part "
                  f"{kill['half_batches']}, duplicated demos {kill['duplicates']}")
    console.print(f"(b) reader: {conc['reader_reads']} exact read-backs and {conc['reader_searches']} searches while "
                  f"the writers ran {conc['write_seconds']:.0f} s; writer exit codes {sorted(set(conc['exit_codes']))}; "
                  f"batches in part {conc['half_batches']}, duplicated demos {conc['duplicates']}")
    console.print("(c) lost committed = demos outside the damaged commit missing after repair (the damaged commit's "
                  "own demos are gone with its file); harmless = a flipped manifest byte that changed no read: "
                  + ", ".join(f"{kind} {damage[kind]['harmless']}" for kind in DAMAGE_KINDS)
                  + "; unnamed (a StoreError not naming the file): "
                  + ", ".join(f"{kind} {damage[kind]['unnamed']}" for kind in DAMAGE_KINDS))
    problems = kill["problems"] + conc["problems"] + [p for kind in DAMAGE_KINDS for p in damage[kind]["problems"]]
    for problem in problems[:10]:
        console.print(f"[red]problem:[/red] {problem}", markup=True, highlight=False)
    console.print(f"total benchmark time {time.perf_counter() - t_start:.0f} s; {os.cpu_count()} CPUs, "
                  f"load average {load_start:.1f} at start, {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
