"""Zip / unzip a zipper pouch: pinch the pull tab and slide it along the track (`articulated.drive_family`).

Joint `{label}/slider` (m): 0 zipped shut, `travel` fully open. Levels as fractions of the travel:
unzip: starts shut, the demo pulls the tab to 0.97, success at >= 0.9 (90% toward the open end);
zip: starts open (1.0), the demo pulls it to 0.03, success at <= 0.1 (90% toward the closed end).
"""
from __future__ import annotations

from mt3.tasks.families.articulated import drive_family

FAMILIES = (
    drive_family("unzip", "unzip", ("unzip the {target}", "pull the {target}'s zipper open",
                                    "slide the {target}'s zip open"), start=0.0, goal=0.97, done=0.9),
    drive_family("zip", "zip", ("zip the {target}", "zip up the {target}", "pull the {target}'s zipper shut"),
                 start=1.0, goal=0.03, done=0.1),
)
