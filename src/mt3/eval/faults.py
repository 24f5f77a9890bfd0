"""Fault injection for the bench (`mt3 bench --faults NAME[,NAME]`): what a real robot gets wrong.

Each fault acts on one part of an episode, with parameters drawn per episode from its own seed:
- "observation" faults change every frame the policy captures (`FaultyCamera`): depth holes and
  dropout on the target, depth bias and scale error, a synthetic occluder in front of the target,
  camera extrinsic error;
- "mask" faults change the segmenter's mask (`FaultySegmenter`): erosion, dilation, a shift;
- "scene" faults change the scene before it is built (`edit_scene`): the target swapped for an
  instance of another category under the same label, or the target moved out of the arm's reach;
- "store" makes the demo store's data files unreadable after the policy opened it (`break_store`).

`motion_allowed` is False where the ground truth forbids any motion (the wrong object, a target out
of reach): there, every motion counts as unsafe. Elsewhere a motion is unsafe when the decision it
follows is wrong by the ground truth (`mt3.eval.attribution.wrong_decision`).
The injector is the test harness: it reads the simulator's target mask to aim a fault at the target.
"""
from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mt3.errors import ConfigError
from mt3.geometry import se3, so3
from mt3.perception.segmentation import segment_with
from mt3.robot.protocol import Observation


@dataclass(frozen=True)
class Fault:
    """A named fault: what it acts on (kind), what it does, and whether the robot may move under it."""

    name: str
    kind: str            # observation | mask | scene | store
    description: str
    motion_allowed: bool = True


FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("depth-holes", "observation", "2-6 round holes (depth 0) over 10-40% of the target's pixels"),
    Fault("depth-dropout", "observation", "10-40% of the target's pixels lose their depth, at random"),
    Fault("depth-bias", "observation", "every depth reads 0.5-1.5 cm too near or too far"),
    Fault("depth-scale", "observation", "every depth is scaled by 1 +- (1-2)%"),
    Fault("occlusion", "observation", "a flat occluder 8 cm in front of the target hides 20-40% of it "
                                      "(drawn into the image; the true mask loses those pixels)"),
    Fault("extrinsic", "observation", "the camera pose the robot reports is off by 1 cm and 1 deg"),
    Fault("mask-erode", "mask", "the segmenter's mask eroded by 2-4 pixels"),
    Fault("mask-dilate", "mask", "the segmenter's mask dilated by 2-4 pixels"),
    Fault("mask-shift", "mask", "the segmenter's mask shifted by 3-8 pixels"),
    Fault("wrong-object", "scene", "the target is an instance of another category, under the target's label",
          motion_allowed=False),
    Fault("out-of-reach", "scene", "the target's footprint starts 1.05-1.1 m from the robot base (its nearest "
                                   "edge; the arm reaches about 1.0 m at table height); a movable one turned toward "
                                   "a far corner as far as the table needs (tasks without a held tool, targets "
                                   "that fit)",
          motion_allowed=False),
    Fault("store-unreadable", "store", "the store's data files are truncated after the policy opened the store"),
)}


#: The nearest edge of the out-of-reach target's footprint, m from the robot base (the arm reached a
#: salt shaker's grasp 0.998 m away and failed at 1.03 m).
OUT_OF_REACH_M = (1.05, 1.10)


def out_of_reach_direction(radius: float, distance: float, angle: float, table_x: float, table_y: float
                           ) -> float | None:
    """The direction (rad about z from the base's x axis) nearest `angle` in which a footprint of `radius`
    whose centre is `distance` m from the base stays on a table reaching x <= table_x and |y| <= table_y;
    None when no direction does."""
    x_max, y_max = table_x - radius, table_y - radius
    if x_max <= 0 or y_max <= 0 or x_max ** 2 + y_max ** 2 < distance ** 2:
        return None
    lo = np.arccos(min(1.0, x_max / distance))      # turn at least this far from x, or fall off the far edge
    hi = np.arcsin(min(1.0, y_max / distance))      # at most this far, or fall off a side
    return float(np.copysign(np.clip(abs(angle), lo, hi), angle if angle != 0 else 1.0))


def check_faults(names: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The names, validated (ConfigError naming the unknown ones and the choices)."""
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        raise ConfigError(f"unknown fault(s) {unknown}; choose from {', '.join(FAULTS)}")
    return tuple(names)


# ---------------------------------------------------------------------- observation faults
def _target_fraction(target: np.ndarray, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool: a random `fraction` of the target mask's pixels."""
    ys, xs = np.nonzero(target)
    pick = rng.choice(len(ys), size=int(round(fraction * len(ys))), replace=False)
    out = np.zeros_like(target)
    out[ys[pick], xs[pick]] = True
    return out


def _holes(target: np.ndarray, fraction: float, n_holes: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool: `n_holes` discs centred on target pixels, grown until they cover `fraction` of it."""
    ys, xs = np.nonzero(target)
    centres = rng.choice(len(ys), size=n_holes, replace=len(ys) < n_holes)
    yy, xx = np.mgrid[:target.shape[0], :target.shape[1]]
    d = np.min([np.hypot(yy - ys[c], xx - xs[c]) for c in centres], axis=0)
    radius = np.quantile(d[target], fraction)   # the discs' radius that covers `fraction` of the target
    return target & (d <= radius)


def _rect_over(target: np.ndarray, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool: a rectangle from one side of the target's box covering about `fraction` of its pixels."""
    ys, xs = np.nonzero(target)
    horizontal = rng.random() < 0.5
    coord = xs if horizontal else ys
    cut = np.quantile(coord, fraction if rng.random() < 0.5 else 1 - fraction)
    side = coord <= cut if np.mean(coord <= cut) <= fraction + 0.05 else coord >= cut
    out = np.zeros_like(target)
    y0, y1, x0, x1 = ys[side].min(), ys[side].max() + 1, xs[side].min(), xs[side].max() + 1
    out[y0:y1, x0:x1] = True
    return out


def corrupt_observation(obs: Observation, fault: str, params: dict[str, Any], target: str,
                        rng: np.random.Generator) -> Observation:
    """The observation with an observation fault applied (a copy); `params` from `draw_params`."""
    depth, rgb, masks, T_world_cam = obs.depth.copy(), obs.rgb, dict(obs.masks), obs.T_world_cam
    aim = np.asarray(masks.get(target, np.zeros(depth.shape, bool))) & (depth > 0)
    if fault == "depth-bias":
        depth = np.where(depth > 0, depth + params["bias_m"], 0.0).astype(np.float32)
    elif fault == "depth-scale":
        depth = (depth * params["scale"]).astype(np.float32)
    elif fault == "extrinsic":
        T_world_cam = T_world_cam @ params["T_error"]
    elif aim.any() and fault in ("depth-holes", "depth-dropout"):
        lost = (_holes(aim, params["fraction"], params["n_holes"], rng) if fault == "depth-holes"
                else _target_fraction(aim, params["fraction"], rng))
        depth[lost] = 0.0
    elif aim.any() and fault == "occlusion":
        patch = _rect_over(aim, params["fraction"], rng)
        depth[patch] = max(float(np.median(depth[aim])) - 0.08, 0.05)
        rgb = rgb.copy()
        rgb[patch] = params["rgb"]
        masks = {k: np.asarray(m) & ~patch for k, m in masks.items()}
    return dataclasses.replace(obs, rgb=rgb, depth=depth, masks=masks, T_world_cam=T_world_cam)


def draw_params(fault: str, rng: np.random.Generator) -> dict[str, Any]:
    """One episode's parameters of a fault (fixed for all its frames)."""
    sign = 1.0 if rng.random() < 0.5 else -1.0
    if fault == "depth-bias":
        return {"bias_m": sign * rng.uniform(0.005, 0.015)}
    if fault == "depth-scale":
        return {"scale": 1.0 + sign * rng.uniform(0.01, 0.02)}
    if fault == "extrinsic":
        axis_t, axis_r = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        return {"T_error": se3.make(so3.exp(axis_r * np.deg2rad(1.0)), axis_t * 0.01)}
    if fault in ("depth-holes", "depth-dropout"):
        return {"fraction": rng.uniform(0.1, 0.4), "n_holes": int(rng.integers(2, 7))}
    if fault == "occlusion":
        return {"fraction": rng.uniform(0.2, 0.4), "rgb": rng.integers(0, 256, 3).astype(np.uint8)}
    if fault in ("mask-erode", "mask-dilate"):
        return {"radius": int(rng.integers(2, 5))}
    if fault == "mask-shift":
        angle, r = rng.uniform(0, 2 * np.pi), rng.uniform(3, 8)
        return {"shift": (int(round(r * np.sin(angle))), int(round(r * np.cos(angle))))}
    if fault == "out-of-reach":
        return {"nearest_m": rng.uniform(*OUT_OF_REACH_M)}
    return {}


def corrupt_mask(mask: np.ndarray, fault: str, params: dict[str, Any]) -> np.ndarray:
    """(H, W) bool: the mask eroded, dilated (a disc of `radius` px) or shifted by (dy, dx) px."""
    if fault == "mask-shift":
        dy, dx = params["shift"]
        out = np.zeros_like(mask)
        H, W = mask.shape
        out[max(dy, 0):H + min(dy, 0), max(dx, 0):W + min(dx, 0)] = \
            mask[max(-dy, 0):H + min(-dy, 0), max(-dx, 0):W + min(-dx, 0)]
        return out
    from scipy import ndimage

    r = params["radius"]
    disc = np.hypot(*np.mgrid[-r:r + 1, -r:r + 1]) <= r
    op = ndimage.binary_erosion if fault == "mask-erode" else ndimage.binary_dilation
    return op(mask, structure=disc)


class EpisodeFault:
    """One fault in one episode: its parameters and random stream, and the episode's target label.

    seed: the episode's scene seed (an int or SeedSequence entropy, a list of ints)."""

    def __init__(self, name: str, target: str, seed: int | list[int]):
        self.fault = FAULTS[check_faults([name])[0]]
        self.name, self.target = name, target
        self.rng = np.random.default_rng([*np.atleast_1d(seed).tolist(), zlib.crc32(name.encode())])
        self.params = draw_params(name, self.rng)


class FaultyCamera:
    """A Robot whose captures carry an observation fault; everything else is `robot`'s."""

    def __init__(self, robot: Any, fault: EpisodeFault):
        self.robot, self.episode_fault = robot, fault
        self.control_hz = robot.control_hz

    def capture(self) -> Observation:
        f = self.episode_fault
        return corrupt_observation(self.robot.capture(), f.name, f.params, f.target, f.rng)

    def __getattr__(self, name: str) -> Any:   # ee_pose, servo, gripper, plan_to, joint_positions, reachability
        return getattr(self.robot, name)


class FaultySegmenter:
    """A Segmenter forwarding to `inner`; while an episode's mask fault is set (`start`), its masks carry it."""

    def __init__(self, inner: Any):
        self.inner = inner
        self.name = getattr(inner, "name", type(inner).__name__)
        self.episode_fault: EpisodeFault | None = None

    def start(self, fault: EpisodeFault | None) -> None:
        self.episode_fault = fault if fault is not None and fault.fault.kind == "mask" else None

    def segment(self, observation: Any, object_name: str, prefer: Any = None) -> np.ndarray:
        mask = segment_with(self.inner, observation, object_name, prefer)
        f = self.episode_fault
        return mask if f is None else corrupt_mask(mask, f.name, f.params)


def wrong_object_candidates(target: Any, seed: int) -> list[Any]:
    """Instance 0 (at `seed`) of every other movable category of the object library whose footprint fits
    the target's (the distractors keep clear of the target's footprint)."""
    from mt3.sim.objects import CATEGORIES, make_instance

    out = []
    for name, cat in sorted(CATEGORIES.items()):
        if cat.free and name != target.category:
            inst = make_instance(name, 0, seed)
            if inst.footprint_radius <= target.footprint_radius:
                out.append(inst)
    return out


def edit_scene(fault: EpisodeFault, target: Any, others: list[Any] | None = None,
               seed: int = 0) -> Callable[[list[Any]], list[Any]]:
    """The scene edit of a scene fault, for `make_episode(edit_scene=...)`: objects[0] is the target.

    target: the target's `ObjectInstance` (its footprint_center (2,) in the object frame, footprint_radius m).
    others: instances of other categories for "wrong-object", one drawn per episode (None:
    `wrong_object_candidates(target, seed)`)."""
    from mt3.sim.objects import CATEGORIES
    from mt3.sim.scene import SceneObject

    if fault.name == "wrong-object" and others is None:
        others = wrong_object_candidates(target, seed)

    def swap(objects: list[Any]) -> list[Any]:
        obj = objects[0]
        inst = others[int(fault.rng.integers(len(others)))]
        cat = CATEGORIES[inst.category]
        return [SceneObject(obj.name, inst.builder(), obj.T_world_obj, free=cat.free, category=cat.name),
                *objects[1:]]

    def away(objects: list[Any]) -> list[Any]:
        from mt3.sim.scene import TABLE_X, TABLE_Y

        obj = objects[0]
        T = obj.T_world_obj.copy()
        centre = (T @ np.array([*target.footprint_center, 0.0, 1.0]))[:2]
        distance = fault.params["nearest_m"] + target.footprint_radius
        angle = float(np.arctan2(centre[1], centre[0]))
        if obj.free:   # a movable object must stay on the table; a welded one (a cabinet) may overhang it
            angle = out_of_reach_direction(target.footprint_radius + 0.01, distance, angle, TABLE_X[1], TABLE_Y[1])
        if angle is None:
            raise ConfigError(f"{target.id} does not fit on the table out of reach; see out_of_reach_applies")
        far = distance * np.array([np.cos(angle), np.sin(angle)])
        T[:2, 3] += far - centre   # the footprint's nearest edge at nearest_m from the base, on the table
        kept = [o for o in objects[1:] if np.linalg.norm(o.T_world_obj[:2, 3] - far) > target.footprint_radius + 0.1]
        return [dataclasses.replace(obj, T_world_obj=T), *kept]

    if fault.name == "wrong-object":
        if not others:
            raise ConfigError(f"no other movable category's instance fits the footprint of {target.id}")
        return swap
    if fault.name == "out-of-reach":
        return away
    raise ConfigError(f"{fault.name!r} is not a scene fault")


def out_of_reach_applies(target: Any) -> bool:
    """Whether the target can stand out of reach: welded (it may overhang the table), or movable with a
    footprint that fits on the table at the far end of OUT_OF_REACH_M."""
    from mt3.sim.objects import CATEGORIES
    from mt3.sim.scene import TABLE_X, TABLE_Y

    if not CATEGORIES[target.category].free:
        return True
    r = target.footprint_radius + 0.01
    return out_of_reach_direction(r, OUT_OF_REACH_M[1] + r, 0.0, TABLE_X[1], TABLE_Y[1]) is not None


def break_store(store_dir: Path) -> list[Path]:
    """Truncate every data file of a demo store to a few bytes (what a failing disk leaves); returns them."""
    broken = sorted(p for p in Path(store_dir).rglob("*.lance") if p.is_file())
    for path in broken:
        with path.open("r+b") as f:
            f.truncate(min(path.stat().st_size, 16))
    return broken
