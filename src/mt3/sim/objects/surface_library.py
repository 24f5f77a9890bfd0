"""Surfaces with a marked region and the held pad tools that wipe, dust and iron them: registry
`CATEGORIES`.

Object frame as everywhere: origin on the table under the object, z up. Sizes in metres, masses
in kg.

* `Surface` (welded): a flat top of `sx` x `sy` whose upper face is at `top_height`, with a marked
  region (dirt, dust, marker scribble, creases: a visual-only patch) of half extents `rx` x `ry`
  centred over the origin. The colliding top is the geom f"{label}/top" (`region_geom`); the families
  judge coverage from the contacts on it. Kinds: "board" (flat on the table: whiteboard), "plate" (a
  round plate drawn as a disc, its flat well colliding as the inscribed square), "tray" (a top with
  rim walls `rim` high around it), "shelf" (a board on two side legs `lift` above the table) and
  "garment" (a 3 mm cloth layer lying flat, optionally with sleeves: the ironing target, a rigid
  stand-in for a garment already laid flat).
* `PadTool` (held): a pad `lx` x `ly` x `pt` (sponge, folded towel, duster head, eraser felt, iron
  sole) with a grip block `gx` x `gy` x `gh` standing on its middle (handle, bunched towel ridge,
  stick). Working frame = object frame: the pad's contact face centred at the origin, z up. It is
  held top-down across the grip (fingers along y), high enough that the fingertips stay above the
  pad for any +-1 cm grasp shift. The pad geom is f"{label}/pad".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.sim.objects.base import BOX, CYLINDER, Category, add_geom, sample_rgba, topdown
from mt3.sim.objects.special_library import GRIP, Held

RGBA = tuple[float, float, float, float]
GARMENT_T = 0.003          # m, thickness of a laid-out garment
MARK_T = 0.0002            # m, the marked patch's (visual) thickness over the top
#: solref of a compliant pad face (a sponge, a towel, bristles) and of a garment on its padded board:
#: it yields a few mm under a press, so a pad tilted by a degree still touches with its whole face.
SOFT = (0.03, 1.0)
#: A glazed / lacquered / ironed-cloth top: a pad (friction 0.4-0.5, the larger one counts) slides on it.
TOP = dict(friction=(0.35, 0.005, 0.0001))
#: A rubber-coated grip: its torsional friction (m) keeps a dragged pad from pivoting in the fingers.
RUBBER = dict(GRIP, friction=(1.5, 0.04, 0.002))
KINDS = ("board", "plate", "tray", "shelf", "garment")


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class Surface:
    """A welded flat top with a marked region (see module doc)."""

    kind: str
    sx: float
    sy: float
    thick: float
    rx: float
    ry: float
    rgba: RGBA
    mark_rgba: RGBA
    lift: float = 0.0
    rim: float = 0.0
    sleeve: float = 0.0     # garment: sleeve length along y beyond each side (0: none)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"surface kind {self.kind!r} is not one of {KINDS}")

    @property
    def top_height(self) -> float:
        return self.lift + self.thick

    @property
    def height(self) -> float:
        return self.top_height + self.rim

    @property
    def top_radius(self) -> float:
        return min(self.sx, self.sy) / 2

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.sx, self.sy + 2 * self.sleeve)) / 2 + 0.01

    @property
    def region_geom(self) -> str:
        """Suffix of the colliding geom whose contacts count for coverage."""
        return "top"

    @property
    def region(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (2,) xy corners of the marked region (object frame)."""
        return np.array([-self.rx, -self.ry]), np.array([self.rx, self.ry])


def build_surface(body, prefix: str, p: Surface) -> None:
    z = p.lift + p.thick / 2
    if p.kind == "plate":   # the disc drawn, its flat well colliding as the inscribed square
        add_geom(body, f"{prefix}dish", CYLINDER, (p.sx / 2, p.thick / 2), (0, 0, z), p.rgba, contype=0, conaffinity=0)
        s = p.sx / 2 / np.sqrt(2)
        add_geom(body, f"{prefix}top", BOX, (s, s, p.thick / 2), (0, 0, z), p.rgba, group=3, **TOP)
        add_geom(body, f"{prefix}rim", CYLINDER, (p.sx / 2, 0.003), (0, 0, p.top_height + 0.003),
                 tuple(0.85 * c for c in p.rgba[:3]) + (1.0,), contype=0, conaffinity=0)
        add_geom(body, f"{prefix}well", CYLINDER, (0.8 * p.sx / 2, 0.0031), (0, 0, p.top_height + 0.0031), p.rgba,
                 contype=0, conaffinity=0)
    else:
        add_geom(body, f"{prefix}top", BOX, (p.sx / 2, p.sy / 2, p.thick / 2), (0, 0, z), p.rgba,
                 **TOP, **(dict(solref=SOFT) if p.kind == "garment" else {}))
    if p.kind == "tray" and p.rim:
        w, hz = 0.006, p.top_height + p.rim / 2
        for k, s in enumerate((1, -1)):
            add_geom(body, f"{prefix}rim_x{k}", BOX, (w / 2, p.sy / 2, p.rim / 2), (s * (p.sx / 2 - w / 2), 0, hz),
                     p.rgba)
            add_geom(body, f"{prefix}rim_y{k}", BOX, (p.sx / 2, w / 2, p.rim / 2), (0, s * (p.sy / 2 - w / 2), hz),
                     p.rgba)
    if p.kind == "shelf":
        for k, s in enumerate((1, -1)):
            add_geom(body, f"{prefix}leg{k}", BOX, (p.sx / 2, 0.008, p.lift / 2),
                     (0, s * (p.sy / 2 - 0.008), p.lift / 2), p.rgba)
    if p.kind == "garment" and p.sleeve:
        for k, s in enumerate((1, -1)):
            add_geom(body, f"{prefix}sleeve{k}", BOX, (0.3 * p.sx / 2, p.sleeve / 2, p.thick / 2),
                     (0.35 * p.sx, s * (p.sy + p.sleeve) / 2, z), p.rgba)
    mark_z = p.top_height + (0.0062 if p.kind == "plate" else 0.0) + MARK_T / 2
    add_geom(body, f"{prefix}mark", BOX, (p.rx, p.ry, MARK_T / 2), (0, 0, mark_z), p.mark_rgba,
             contype=0, conaffinity=0)


def _surface(kind: str, sx, sy, thick, margin, lift=(0.0, 0.0), rim=(0.0, 0.0), sleeve=(0.0, 0.0), square=False,
             mark=(0.35, 0.3, 0.2)):
    """A Surface sampler: the region is the top less `margin` (m) on every side (a plate: its
    well); `mark` is the marking's base colour, jittered per instance."""
    def sample(rng) -> Surface:
        x = _u(rng, *sx)
        y = x if square else _u(rng, *sy)
        free_x, free_y = (x / 2 / np.sqrt(2), x / 2 / np.sqrt(2)) if kind == "plate" else (x / 2, y / 2)
        m = _u(rng, *margin)
        tint = np.clip(np.asarray(mark) + rng.uniform(-0.08, 0.08, 3), 0.0, 1.0)
        return Surface(kind=kind, sx=x, sy=y, thick=_u(rng, *thick), rx=free_x - m, ry=free_y - m,
                       rgba=sample_rgba(rng), mark_rgba=(*map(float, tint), 1.0), lift=_u(rng, *lift),
                       rim=_u(rng, *rim), sleeve=_u(rng, *sleeve))
    return sample


@dataclass(frozen=True)
class PadTool(Held):
    """A pad with a grip block on top (see module doc)."""

    lx: float
    ly: float
    pt: float
    gx: float
    gy: float
    gh: float
    rgba: RGBA
    grip_rgba: RGBA
    mass: float
    friction: float = 0.5

    @property
    def height(self) -> float:
        return self.pt + self.gh

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.lx, self.ly)) / 2 + 0.005

    @property
    def work(self) -> np.ndarray:
        return np.eye(4)

    @property
    def work_grasp(self) -> np.ndarray:
        """Pads 1.5 cm below the grip's top, fingers closing across it (along y): the fingertips end
    >= 1.6 cm over the pad (grips are >= 6 cm tall), room for a +-1 cm grasp shift and the
    creep of a pressed tool."""
        return topdown((0.0, 0.0, self.height - 0.015), np.pi / 2)

    @property
    def grasp_pose(self) -> np.ndarray:
        return self.hold_pose

    @property
    def grasp_width(self) -> float:
        return self.gy


def build_pad_tool(body, prefix: str, p: PadTool) -> None:
    add_geom(body, f"{prefix}pad", BOX, (p.lx / 2, p.ly / 2, p.pt / 2), (0, 0, p.pt / 2), p.rgba,
             mass=0.3 * p.mass, friction=(p.friction, 0.005, 0.0001), condim=3, solref=SOFT)
    add_geom(body, f"{prefix}grip", BOX, (p.gx / 2, p.gy / 2, p.gh / 2), (0, 0, p.pt + p.gh / 2), p.grip_rgba,
             mass=0.7 * p.mass, **RUBBER)


def _tool(lx, ly, pt, gx, gy, gh, mass, friction=0.5, pad_hue=None):
    def sample(rng) -> PadTool:
        rgba = sample_rgba(rng)
        if pad_hue is not None:
            import colorsys
            rgba = (*colorsys.hsv_to_rgb(_u(rng, *pad_hue), _u(rng, 0.5, 0.9), _u(rng, 0.7, 0.95)), 1.0)
        return PadTool(lx=_u(rng, *lx), ly=_u(rng, *ly), pt=_u(rng, *pt), gx=_u(rng, *gx), gy=_u(rng, *gy),
                       gh=_u(rng, *gh), rgba=rgba, grip_rgba=sample_rgba(rng), mass=_u(rng, *mass), friction=friction)
    return sample


_W = dict(free=False, tags=frozenset({"surface"}))
_T = dict(tags=frozenset({"graspable"}))
CATEGORIES: dict[str, Category] = {c.name: c for c in (
    # wipe / dust targets
    Category("dinner_plate", _surface("plate", (0.22, 0.27), (0.0, 0.0), (0.012, 0.018), (0.0, 0.005), square=True),
             build_surface, **_W),
    Category("baking_tray", _surface("tray", (0.26, 0.32), (0.2, 0.24), (0.008, 0.012), (0.02, 0.03),
                                     rim=(0.012, 0.018)), build_surface, **_W),
    Category("shelf", _surface("shelf", (0.2, 0.26), (0.3, 0.36), (0.015, 0.02), (0.02, 0.03),
                               lift=(0.08, 0.14), mark=(0.55, 0.5, 0.45)), build_surface, **_W),
    Category("whiteboard", _surface("board", (0.22, 0.28), (0.3, 0.38), (0.01, 0.015), (0.03, 0.04),
                                    mark=(0.15, 0.2, 0.55)), build_surface, **_W),
    Category("chest_of_drawers", _surface("shelf", (0.22, 0.26), (0.3, 0.36), (0.018, 0.022), (0.02, 0.03),
                                          lift=(0.14, 0.18), mark=(0.55, 0.5, 0.45)), build_surface, **_W),
    # iron targets (garments laid flat)
    Category("shirt", _surface("garment", (0.26, 0.32), (0.2, 0.24), (GARMENT_T, GARMENT_T), (0.01, 0.02),
                               sleeve=(0.05, 0.07), mark=(0.8, 0.8, 0.75)), build_surface, **_W),
    Category("shorts", _surface("garment", (0.22, 0.28), (0.22, 0.28), (GARMENT_T, GARMENT_T), (0.01, 0.02),
                                mark=(0.8, 0.8, 0.75)), build_surface, **_W),
    Category("trousers", _surface("garment", (0.32, 0.38), (0.16, 0.2), (GARMENT_T, GARMENT_T), (0.01, 0.02),
                                  mark=(0.8, 0.8, 0.75)), build_surface, **_W),
    Category("hand_towel", _surface("garment", (0.3, 0.36), (0.2, 0.24), (GARMENT_T, GARMENT_T), (0.01, 0.02),
                                    mark=(0.8, 0.8, 0.75)), build_surface, **_W),
    # held pad tools
    Category("dish_sponge", _tool((0.09, 0.11), (0.06, 0.07), (0.025, 0.035), (0.05, 0.07), (0.025, 0.03),
                                  (0.06, 0.07), (0.04, 0.07), 0.4, pad_hue=(0.12, 0.35)), build_pad_tool, **_T),
    Category("towel", _tool((0.1, 0.13), (0.07, 0.09), (0.012, 0.018), (0.07, 0.09), (0.025, 0.035),
                            (0.06, 0.07), (0.06, 0.1), 0.5), build_pad_tool, **_T),
    Category("duster", _tool((0.12, 0.15), (0.05, 0.065), (0.025, 0.035), (0.02, 0.03), (0.02, 0.025),
                             (0.07, 0.09), (0.05, 0.08), 0.4, pad_hue=(0.0, 1.0)), build_pad_tool, **_T),
    Category("dust_brush", _tool((0.1, 0.13), (0.045, 0.06), (0.02, 0.028), (0.08, 0.11), (0.02, 0.025),
                                 (0.06, 0.07), (0.08, 0.12), 0.4), build_pad_tool, **_T),
    Category("board_eraser", _tool((0.12, 0.15), (0.05, 0.06), (0.012, 0.016), (0.1, 0.13), (0.028, 0.035),
                                   (0.06, 0.065), (0.06, 0.09), 0.5, pad_hue=(0.55, 0.7)), build_pad_tool, **_T),
    Category("iron", _tool((0.19, 0.23), (0.09, 0.11), (0.025, 0.03), (0.12, 0.15), (0.025, 0.03),
                           (0.06, 0.07), (0.6, 0.9), 0.25), build_pad_tool, **_T),
)}
