"""Subprocess helper for DemoStore tests: `python store_worker.py PATH TAG N [SIZE [AUTO_COMPACT_EVERY [BATCH]]]`.

Adds N trial demos (`mt3.data.durability.trial_demo`: SIZE x SIZE*4/3 pixels, default 48, metadata
{"tag": TAG, "k": k}, with an embedding) to the store at PATH in `add_many` calls of BATCH (default 1),
printing "begin <k> <n>" before and "added <k> <id>" after each commit. N = 0 means: add until killed.
"""
from __future__ import annotations

import sys

from mt3.data.durability import add_loop


def main() -> None:
    args = sys.argv[1:]
    add_loop(args[0], args[1], int(args[2]), height=int(args[3]) if len(args) > 3 else 48,
             auto_compact_every=int(args[4]) if len(args) > 4 else 64, batch=int(args[5]) if len(args) > 5 else 1,
             emit=lambda text: print(text, flush=True))


if __name__ == "__main__":
    main()
