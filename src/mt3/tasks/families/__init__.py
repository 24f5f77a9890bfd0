"""The macro families (`FAMILIES`, by name): one module per family, each exposing `FAMILIES`."""
from __future__ import annotations

from mt3.tasks.families import drawer, insert, pick_up, place, press
from mt3.tasks.families import hang, light, push_pull, remove, reorient, shake, sharpen, stack, swipe
from mt3.tasks.families import hinged, rotary, zipper
from mt3.tasks.families import fill, iron, pour, scoop, stir, wash, wipe
from mt3.tasks.families import fold
from mt3.tasks.family import Family

_MODULES = (pick_up, place, drawer, insert, press,
            stack, hang, push_pull, reorient, remove, shake, sharpen, light, swipe,
            hinged, rotary, zipper, pour, scoop, fill, wash, stir, wipe, iron, fold)

FAMILIES: dict[str, Family] = {f.name: f for m in _MODULES for f in m.FAMILIES}
