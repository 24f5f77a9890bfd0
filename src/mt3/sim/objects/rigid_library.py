"""Rigid object categories (graspables, containers, surfaces, robosuite meshes): registry `CATEGORIES`.

Every category is one `Row` of `TABLE`: a shape kind (`shapes`, `meshes`), its affordance tags, a
material density (kg/m^3; mass = density * volume of the colliding parts, so hollow things come out
lighter; filled ones use the density of their contents), a sliding friction, its parameters in
metres and a hue range for its colour. A parameter is a constant, a (lo, hi) range drawn
uniformly, or a function (drawn-so-far, rng) -> value.
"""
from __future__ import annotations

import colorsys
import dataclasses
from typing import Any, NamedTuple

import mujoco
import numpy as np

from mt3.sim.objects.base import Category
from mt3.sim.objects.meshes import Mesh
from mt3.sim.objects.shapes import Box, Container, Cylinder, Disc, Ellipsoid, Handled, Key, Shape, Shoe, Tool

G, C, S, M = "graspable", "container", "surface", "mesh"


def _same(key: str, k: float = 1.0):
    """A parameter equal to k times an already drawn one."""
    return lambda v, rng: k * v[key]


def _rel(key: str, lo: float, hi: float):
    """A parameter drawn as a fraction in [lo, hi] of an already drawn one."""
    return lambda v, rng: v[key] * float(rng.uniform(lo, hi))


def _teeth(v, rng) -> tuple[float, ...]:
    return tuple(float(d) for d in rng.uniform(0.001, 0.003, int(rng.integers(4, 7))))


class Row(NamedTuple):
    """One category: shape kind, tags, density (kg/m^3), sliding friction, parameters, hue range."""

    kind: type
    tags: tuple[str, ...]
    density: Any
    friction: float
    params: dict
    hue: tuple[float, float] | None = None   # None: any hue


R = dict   # a row's parameters
TABLE: dict[str, Row] = {
    # -- upright cylinders (filled ones: the density of their contents)
    "can": Row(Cylinder, (G,), (850, 1000), 0.8, R(radius=(0.026, 0.038), body_height=(0.095, 0.125),
                                                     cap_height=0.003)),
    "bottle": Row(Cylinder, (G,), (700, 950), 0.7, R(radius=(0.03, 0.038), body_height=(0.14, 0.2),
                                                      neck_radius=_rel("radius", 0.38, 0.5), neck_height=(0.04, 0.07),
                                                      cap_height=(0.012, 0.018))),
    "thermos": Row(Cylinder, (G,), (450, 650), 0.7, R(radius=(0.03, 0.04), body_height=(0.18, 0.24),
                                                       cap_height=(0.03, 0.05))),
    "candle": Row(Cylinder, (G,), 900, 0.6, R(radius=(0.02, 0.035), body_height=(0.06, 0.15))),
    "salt_shaker": Row(Cylinder, (G,), (1100, 1500), 0.7, R(radius=(0.018, 0.026), body_height=(0.07, 0.1),
                                                            cap_height=(0.012, 0.02))),
    "pepper_grinder": Row(Cylinder, (G,), (600, 800), 0.7, R(radius=(0.022, 0.03), body_height=(0.11, 0.17),
                                                             cap_height=(0.02, 0.03)), hue=(0.05, 0.1)),
    "cocktail_shaker": Row(Cylinder, (G,), (350, 450), 0.6, R(radius=(0.03, 0.04), body_height=(0.15, 0.19),
                                                              neck_radius=_rel("radius", 0.55, 0.65),
                                                              neck_height=(0.03, 0.045), cap_height=0.015)),
    "spray_can": Row(Cylinder, (G,), (600, 900), 0.6, R(radius=(0.026, 0.033), body_height=(0.15, 0.2),
                                                         cap_height=(0.03, 0.045))),
    "glue_stick": Row(Cylinder, (G,), (900, 1100), 0.7, R(radius=(0.009, 0.017), body_height=(0.07, 0.1),
                                                          cap_height=(0.02, 0.03))),
    # -- cuboids
    "cereal_box": Row(Box, (G, S), (70, 110), 0.6, R(sx=(0.18, 0.22), sy=(0.055, 0.075), sz=(0.25, 0.31))),
    "book": Row(Box, (S,), (600, 800), 0.6, R(sx=(0.13, 0.17), sy=(0.2, 0.24), sz=(0.015, 0.04))),
    "toy_block": Row(Box, (G, S), (500, 700), 0.8, R(sx=(0.03, 0.05), sy=_same("sx"), sz=_same("sx"))),
    "lego_brick": Row(Box, (G,), (400, 500), 0.7, R(sx=(0.03, 0.065), sy=(0.015, 0.032), sz=0.0115)),
    "soap": Row(Box, (G,), (1000, 1100), 0.5, R(sx=(0.08, 0.1), sy=(0.05, 0.065), sz=(0.025, 0.035))),
    "phone": Row(Box, (G,), (1900, 2300), 0.7, R(sx=(0.14, 0.165), sy=(0.066, 0.078), sz=(0.007, 0.01),
                                                  accent_frac=0.1)),
    "remote": Row(Box, (G,), (500, 700), 0.8, R(sx=(0.15, 0.2), sy=(0.04, 0.055), sz=(0.018, 0.025),
                                                 accent_frac=0.15)),
    "sponge": Row(Box, (G,), (25, 40), 1.1, R(sx=(0.09, 0.11), sy=(0.06, 0.075), sz=(0.025, 0.04),
                                               accent_frac=(0.2, 0.3))),
    "eraser": Row(Box, (G,), (1200, 1400), 1.0, R(sx=(0.04, 0.06), sy=(0.018, 0.025), sz=(0.009, 0.013))),
    "notepad": Row(Box, (G, S), (650, 750), 0.7, R(sx=(0.1, 0.15), sy=(0.07, 0.08), sz=(0.008, 0.015),
                                                    accent_frac=0.2)),
    "tea_box": Row(Box, (G, S), (100, 200), 0.6, R(sx=(0.12, 0.16), sy=(0.06, 0.075), sz=(0.06, 0.08))),
    "tissue_box": Row(Box, (S,), (40, 60), 0.6, R(sx=(0.22, 0.25), sy=(0.11, 0.125), sz=(0.07, 0.1))),
    "lunchbox": Row(Box, (S,), (250, 400), 0.7, R(sx=(0.18, 0.22), sy=(0.12, 0.16), sz=(0.06, 0.08),
                                                   accent_frac=(0.15, 0.25))),
    "cutting_board": Row(Box, (S,), (650, 750), 0.8, R(sx=(0.25, 0.35), sy=(0.18, 0.25), sz=(0.012, 0.02)),
                         hue=(0.06, 0.11)),
    "mousepad": Row(Box, (S,), (250, 350), 1.2, R(sx=(0.2, 0.25), sy=(0.17, 0.21), sz=(0.003, 0.005))),
    # -- open containers (density of the wall material)
    "cup": Row(Container, (G, C), (900, 1200), 0.7, R(sx=(0.065, 0.08), sy=_same("sx"), depth=(0.08, 0.11),
                                                       wall=0.003, floor=0.004)),
    "glass": Row(Container, (G, C), 2500, 0.6, R(sx=(0.06, 0.078), sy=_same("sx"), depth=(0.09, 0.14),
                                                  wall=(0.003, 0.004), floor=(0.008, 0.015)), hue=(0.45, 0.6)),
    "vase": Row(Container, (G, C), 2300, 0.7, R(sx=(0.07, 0.08), sy=_same("sx"), depth=(0.18, 0.26), wall=0.006,
                                                 floor=0.015)),
    "pencil_holder": Row(Container, (G, C), 1200, 0.7, R(sx=(0.065, 0.08), sy=(0.065, 0.08), depth=(0.09, 0.11),
                                                          wall=0.003, floor=0.005, round=False)),
    "flower_pot": Row(Container, (G, C), (1600, 1900), 0.8, R(sx=(0.1, 0.14), sy=_same("sx"), depth=(0.09, 0.13),
                                                               wall=(0.008, 0.012), floor=0.012), hue=(0.03, 0.07)),
    "colander": Row(Container, (G, C), (600, 900), 0.6, R(sx=(0.2, 0.26), sy=_same("sx"), depth=(0.08, 0.11),
                                                           wall=0.004, floor=0.004)),
    "trash_bin": Row(Container, (G, C), 950, 0.7, R(sx=(0.22, 0.28), sy=_same("sx"), depth=(0.25, 0.32),
                                                     wall=(0.003, 0.004), floor=0.008)),
    "basket": Row(Container, (G, C), (350, 500), 0.9, R(sx=(0.3, 0.38), sy=(0.2, 0.26), depth=(0.1, 0.14),
                                                         wall=(0.008, 0.012), floor=0.008, round=False),
                  hue=(0.06, 0.12)),
    "storage_box": Row(Container, (G, C), 700, 0.7, R(sx=(0.28, 0.35), sy=(0.18, 0.22), depth=(0.1, 0.15),
                                                       wall=0.004, floor=0.004, round=False)),
    "tray": Row(Container, (C, S), (600, 800), 0.8, R(sx=(0.32, 0.42), sy=(0.24, 0.3), depth=(0.02, 0.035),
                                                       wall=(0.008, 0.012), floor=(0.006, 0.01), round=False)),
    # -- vessels with a handle (closed ones: mean density of shell, air and some water)
    "kettle": Row(Handled, (G,), (250, 450), 0.7, R(radius=(0.075, 0.095), body_height=(0.16, 0.2), wall=0.003,
                                                     floor=0.003, handle="top", handle_reach=(0.05, 0.07),
                                                     handle_r=(0.008, 0.011), spout=(0.07, 0.1), open=False)),
    "teapot": Row(Handled, (G,), (500, 800), 0.7, R(radius=(0.06, 0.08), body_height=(0.1, 0.14), wall=0.004,
                                                     floor=0.004, handle="side", handle_reach=(0.03, 0.04),
                                                     handle_r=(0.006, 0.009), spout=(0.08, 0.11), open=False)),
    "watering_can": Row(Handled, (G,), (150, 300), 0.7, R(radius=(0.07, 0.09), body_height=(0.15, 0.2), wall=0.003,
                                                           floor=0.003, handle="top", handle_reach=(0.05, 0.07),
                                                           handle_r=0.01, spout=(0.16, 0.22), open=False)),
    "jug": Row(Handled, (G, C), (1800, 2400), 0.7, R(radius=(0.055, 0.07), body_height=(0.16, 0.22), wall=0.004,
                                                      floor=0.008, handle="side", handle_reach=(0.03, 0.04),
                                                      handle_r=(0.007, 0.01), spout=(0.04, 0.06))),
    "pan": Row(Handled, (G, C), (2400, 2800), 0.7, R(radius=(0.1, 0.14), body_height=(0.04, 0.055), wall=0.004,
                                                      floor=0.005, handle="long", handle_reach=(0.16, 0.2),
                                                      handle_r=(0.01, 0.013)), hue=(0.0, 0.1)),
    "saucepan": Row(Handled, (G, C), (2400, 2800), 0.7, R(radius=(0.07, 0.09), body_height=(0.08, 0.11),
                                                           wall=0.004, floor=0.005, handle="long",
                                                           handle_reach=(0.14, 0.18), handle_r=0.01)),
    "cooking_pot": Row(Handled, (G, C), (2400, 2800), 0.7, R(radius=(0.1, 0.13), body_height=(0.12, 0.16),
                                                              wall=0.004, floor=0.005, handle="lugs",
                                                              handle_reach=(0.025, 0.035), handle_r=0.005)),
    # -- round solids (fruit and vegetables ~ water, natural hues)
    "apple": Row(Ellipsoid, (G,), 830, 0.8, R(rx=(0.034, 0.039), ry=_rel("rx", 0.95, 1.0), rz=_rel("rx", 0.85, 0.95),
                                               stem=0.012), hue=(0.0, 0.25)),
    "orange": Row(Ellipsoid, (G,), 900, 0.9, R(rx=(0.032, 0.039), ry=_rel("rx", 0.96, 1.0),
                                                rz=_rel("rx", 0.92, 0.98)), hue=(0.06, 0.1)),
    "peach": Row(Ellipsoid, (G,), 950, 0.9, R(rx=(0.03, 0.037), ry=_rel("rx", 0.93, 1.0), rz=_rel("rx", 0.9, 1.0)),
                 hue=(0.02, 0.08)),
    "plum": Row(Ellipsoid, (G,), 1050, 0.8, R(rx=(0.02, 0.027), ry=_rel("rx", 0.9, 1.0), rz=_rel("rx", 1.0, 1.15)),
                hue=(0.75, 0.95)),
    "tomato": Row(Ellipsoid, (G,), 950, 0.8, R(rx=(0.025, 0.035), ry=_rel("rx", 0.95, 1.0),
                                                rz=_rel("rx", 0.75, 0.85), stem=0.005), hue=(0.0, 0.04)),
    "egg": Row(Ellipsoid, (G,), 1030, 0.7, R(rx=(0.027, 0.033), ry=_rel("rx", 0.7, 0.76), rz=_same("ry"), flat=0.3),
               hue=(0.06, 0.11)),
    "potato": Row(Ellipsoid, (G,), 1080, 0.9, R(rx=(0.04, 0.055), ry=(0.026, 0.034), rz=(0.022, 0.03)),
                  hue=(0.07, 0.12)),
    "ball": Row(Ellipsoid, (G,), (150, 400), 0.9, R(rx=(0.025, 0.039), ry=_same("rx"), rz=_same("rx"), flat=0.0)),
    # -- elongated tools lying along x (thin metal modelled solid: a lower density)
    "spoon": Row(Tool, (G,), (3000, 4000), 0.6, R(handle_length=(0.1, 0.13), handle_w=(0.01, 0.014), handle_t=0.004,
                                                   head="bowl", head_length=(0.04, 0.055), head_w=(0.028, 0.04),
                                                   head_t=0.008)),
    "fork": Row(Tool, (G,), (3500, 4500), 0.6, R(handle_length=(0.1, 0.12), handle_w=(0.01, 0.014), handle_t=0.004,
                                                  head="tines", head_length=(0.05, 0.065), head_w=(0.022, 0.028),
                                                  head_t=0.003)),
    "knife": Row(Tool, (G,), (2500, 3500), 0.6, R(handle_length=(0.09, 0.11), handle_w=(0.014, 0.02),
                                                   handle_t=(0.008, 0.012), head="blade", head_length=(0.1, 0.13),
                                                   head_w=(0.015, 0.022), head_t=0.002)),
    "spatula": Row(Tool, (G,), (1000, 1300), 0.7, R(handle_length=(0.14, 0.18), handle_w=(0.018, 0.024),
                                                     handle_t=(0.01, 0.014), head="blade", head_length=(0.07, 0.09),
                                                     head_w=(0.06, 0.08), head_t=0.003)),
    "scrub_brush": Row(Tool, (G,), (500, 700), 0.9, R(handle_length=(0.1, 0.14), handle_w=(0.025, 0.035),
                                                       handle_t=(0.015, 0.02), head="bristles",
                                                       head_length=(0.06, 0.08), head_w=(0.04, 0.06),
                                                       head_t=(0.03, 0.04))),
    "toothbrush": Row(Tool, (G,), (900, 1100), 0.8, R(handle_length=(0.11, 0.13), handle_w=(0.011, 0.014),
                                                       handle_t=(0.008, 0.011), head="bristles",
                                                       head_length=(0.025, 0.03), head_w=(0.011, 0.013),
                                                       head_t=(0.018, 0.022))),
    "pen": Row(Tool, (G,), (1000, 1300), 0.7, R(handle_length=(0.1, 0.12), handle_t=(0.009, 0.012),
                                                 handle_w=_same("handle_t"), head="cap", head_length=(0.03, 0.045),
                                                 head_t=_same("handle_t"), head_w=_same("handle_t"),
                                                 round_handle=True)),
    "marker": Row(Tool, (G,), (700, 900), 0.7, R(handle_length=(0.09, 0.11), handle_t=(0.014, 0.02),
                                                  handle_w=_same("handle_t"), head="cap", head_length=(0.035, 0.05),
                                                  head_t=_same("handle_t"), head_w=_same("handle_t"),
                                                  round_handle=True)),
    "screwdriver": Row(Tool, (G,), (1100, 1500), 0.8, R(handle_length=(0.08, 0.11), handle_t=(0.025, 0.032),
                                                         handle_w=_same("handle_t"), head="blade",
                                                         head_length=(0.08, 0.15), head_w=0.006, head_t=0.006,
                                                         round_handle=True)),
    # -- flat discs (plate rims are thin sloped shells modelled as solid rings: below stoneware's 2400)
    "plate": Row(Disc, (S,), (1400, 1800), 0.7, R(radius=(0.1, 0.13), thickness=(0.004, 0.006),
                                                   rim_height=(0.01, 0.016), rim_width=(0.018, 0.03))),
    "saucer": Row(Disc, (S,), (1400, 1800), 0.7, R(radius=(0.065, 0.08), thickness=(0.004, 0.006),
                                                    rim_height=(0.006, 0.01), rim_width=(0.012, 0.018))),
    "coaster": Row(Disc, (S,), (600, 900), 0.9, R(radius=(0.045, 0.055), thickness=(0.004, 0.007))),
    "pot_lid": Row(Disc, (G,), (2200, 2600), 0.7, R(radius=(0.08, 0.12), thickness=(0.004, 0.006),
                                                     knob_r=(0.012, 0.016), knob_h=(0.022, 0.03))),
    # -- small asymmetric things
    "key": Row(Key, (G,), (2500, 3500), 0.6, R(bow_r=(0.011, 0.016), bow_t=(0.006, 0.009),
                                                blade_length=(0.03, 0.045), blade_w=(0.006, 0.009),
                                                blade_t=(0.002, 0.0025), teeth=_teeth)),
    "shoe": Row(Shoe, (G,), (220, 330), 1.0, R(length=(0.22, 0.3), width=(0.08, 0.105), sole_t=(0.02, 0.03),
                                                toe_h=(0.05, 0.07), collar_h=(0.09, 0.12), wall=(0.008, 0.012))),
    # -- robosuite meshes (source file), scaled per instance
    "soda_can": Row(Mesh, (G, M), (850, 1000), 0.8, R(source="can", scale=(1.05, 1.35))),
    "bread": Row(Mesh, (G, M), (200, 300), 0.9, R(source="bread", scale=(0.85, 1.15)), hue=(0.06, 0.1)),
    "milk_carton": Row(Mesh, (G, M), (900, 1000), 0.7, R(source="milk", scale=(0.85, 1.15))),
    "lemon": Row(Mesh, (G, M), 950, 0.8, R(source="lemon", scale=(0.85, 1.15)), hue=(0.13, 0.17)),
    "glass_bottle": Row(Mesh, (G, M), (900, 1100), 0.7, R(source="bottle", scale=(0.9, 1.2)), hue=(0.25, 0.5)),
}


def _draw(spec, v: dict, rng: np.random.Generator):
    if callable(spec):
        return spec(v, rng)
    if isinstance(spec, tuple):
        return float(rng.uniform(*spec))
    return spec


def _colour(rng: np.random.Generator, hue) -> tuple[float, float, float, float]:
    h = float(rng.uniform(*hue)) % 1.0 if hue else float(rng.uniform(0.0, 1.0))
    r, g, b = colorsys.hsv_to_rgb(h, float(rng.uniform(0.55, 0.95)), float(rng.uniform(0.45, 0.95)))
    return (r, g, b, 1.0)


def sampler(name: str):
    """`sample(rng)` for a table row: colours first, then the parameters in order, then the mass."""
    row = TABLE[name]

    def sample(rng: np.random.Generator):
        v: dict = {"rgba": _colour(rng, row.hue), "accent_rgba": _colour(rng, None), "mass": 1.0,
                   "friction": float(row.friction)}
        for key, spec in row.params.items():
            v[key] = _draw(spec, v, rng)
        shape = row.kind(**v)
        return dataclasses.replace(shape, mass=_draw(row.density, v, rng) * shape.volume)

    return sample


def build(body: mujoco.MjsBody, prefix: str, p: Shape) -> None:
    """Fill `body` with the shape `p` (a table row's params)."""
    p.build(body, prefix)


CATEGORIES: dict[str, Category] = {name: Category(name, sampler(name), build, free=True, tags=frozenset(row.tags))
                                   for name, row in TABLE.items()}
