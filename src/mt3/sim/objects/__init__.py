"""Procedural object categories (registry `CATEGORIES`) and distractors.

`make_instance("mug", 3, seed=0)` gives a deterministic `ObjectInstance` whose
`params` hold its object-frame geometry (handle pose, opening size, ...) and whose
`builder()` fills a `SceneObject` body. Every fifth instance index is "unseen".
"""
from __future__ import annotations

import numpy as np

from mt3.sim.objects import (articulated_library, bowl, button, distractors, drawer, mug, particle_library, peg,
                              rigid_library, shape_sorter, special_library, surface_library)
from mt3.sim.objects import cloth_panels
from mt3.sim.objects.base import Category, ObjectInstance, instance_rng, lookup, split_of

CORE: dict[str, Category] = {
    "mug": Category("mug", mug.sample, mug.build, free=True, tags=frozenset({"graspable", "container"})),
    "bowl": Category("bowl", bowl.sample, bowl.build, free=True, tags=frozenset({"graspable", "container"})),
    "drawer": Category("drawer", drawer.sample, drawer.build, free=False, faces_robot=True,
                       tags=frozenset({"articulated"}), joints=("slide",)),
    "peg": Category("peg", peg.sample_peg, peg.build_peg, free=True, tags=frozenset({"graspable"})),
    "hole": Category("hole", peg.sample_hole, peg.build_hole, free=False),
    "button": Category("button", button.sample, button.build, free=False,
                       tags=frozenset({"articulated"}), joints=("press", "latch")),
}
#: Every category: the core six, the rigid, articulated, special, shape-sorter, particle and surface libraries.
CATEGORIES: dict[str, Category] = {**CORE, **rigid_library.CATEGORIES, **articulated_library.CATEGORIES,
                                   **special_library.CATEGORIES, **shape_sorter.CATEGORIES,
                                   **particle_library.CATEGORIES, **surface_library.CATEGORIES,
                                   **cloth_panels.CATEGORIES}


def builder_for(category: str):
    """The MjSpec body builder `build(body, prefix, params)` of a category (or "distractor")."""
    if category == "distractor":
        return distractors.build
    return lookup(CATEGORIES, category, "object category").build


def make_instance(category: str, index: int, seed: int = 0) -> ObjectInstance:
    """Instance `index` of `category`, deterministic from (seed, category, index)."""
    cat = lookup(CATEGORIES, category, "object category")
    params = cat.sample(instance_rng(category, index, seed))
    return ObjectInstance(category=category, index=int(index), seed=int(seed), params=params, split=split_of(index))


def make_instances(category: str, n: int, seed: int = 0, split: str | None = None) -> list[ObjectInstance]:
    """The first `n` instances of a category, optionally only one split ("seen"/"unseen")."""
    out = [make_instance(category, i, seed) for i in range(n)]
    return [o for o in out if split is None or o.split == split]


def make_distractor(k: int, rng: np.random.Generator) -> ObjectInstance:
    """A random clutter primitive; its label is f"distractor_{k}"."""
    return ObjectInstance(category="distractor", index=int(k), seed=-1, params=distractors.sample(rng))


__all__ = ["CATEGORIES", "Category", "ObjectInstance", "make_instance", "make_instances", "make_distractor"]
