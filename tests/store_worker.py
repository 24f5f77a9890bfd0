"""Subprocess helper for DemoStore tests: `python store_worker.py PATH TAG N [SIZE [AUTO_COMPACT_EVERY]]`.

Adds N synthetic demos (SIZE x SIZE*4/3 pixels, default 48) to the store at PATH, each with
metadata {"tag": TAG, "k": k} and an embedding, printing "begin <k>" before and "added <k> <id>"
after each commit.
N = 0 means: add until killed.
"""
from __future__ import annotations

import sys

import numpy as np

from mt3.data import DemoStore
from mt3.data.synthetic import synthetic_demo


def main() -> None:
    path, tag, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    height = int(sys.argv[4]) if len(sys.argv) > 4 else 48
    store = DemoStore(path, auto_compact_every=int(sys.argv[5]) if len(sys.argv) > 5 else 64)
    rng = np.random.default_rng(abs(hash(tag)) % 2**32)
    k = 0
    while n == 0 or k < n:
        demo = synthetic_demo(rng, skill="pick up mug" if k % 2 else "open drawer", height=height,
                              width=height * 4 // 3, n=30)
        demo.metadata.update(tag=tag, k=k)
        print(f"begin {k}", flush=True)
        demo_id = store.add(demo, embedding=rng.normal(size=16))
        print(f"added {k} {demo_id}", flush=True)
        k += 1


if __name__ == "__main__":
    main()
