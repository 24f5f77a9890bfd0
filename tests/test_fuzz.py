"""Fuzzing every entry point that takes user data: only `mt3.errors.MT3Error` may escape.

Hypothesis draws odd demos, observations, point clouds, commands and files (NaN, inf, empty, huge,
wrong dtype and shape, 0-d and 4-d arrays, unicode, control characters, lone surrogates, 100k-character
text, corrupted stores and npz files) and feeds them through `Demo`, `MT3.add_demo`, `MT3.plan`, the
point-cloud functions, the encoders, the pose estimators and the CLI. A numpy, Open3D, LanceDB or torch
exception fails the test. Each property runs the bounded, deterministic "mt3-fuzz" profile (see
conftest.py); "mt3-fuzz-long" (500 examples, random) runs the same property under the slow marker.
"""
from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import shutil
import sys
from pathlib import Path
from typing import Any, Callable

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import SPACE, box_object, make_demo, make_observation  # noqa: E402

from mt3 import MT3, DemoStore  # noqa: E402
from mt3.data.demo import Demo  # noqa: E402
from mt3.data.io import load_demo_npz, save_demo_npz  # noqa: E402
from mt3.data.synthetic import synthetic_demo  # noqa: E402
from mt3.errors import MT3Error  # noqa: E402
from mt3.geometry import pointcloud as pc  # noqa: E402
from mt3.geometry import se3  # noqa: E402
from mt3.robot.protocol import Observation  # noqa: E402

PROFILES = [pytest.param("mt3-fuzz", id="ci"), pytest.param("mt3-fuzz-long", id="long", marks=pytest.mark.slow)]
DRAWER = box_object((0.10, 0.20, 0.12))
MUG = box_object((0.08, 0.08, 0.10))
T_DRAWER = se3.make_4dof(0.62, 0.0, 0.0, 0.1)
T_MUG = se3.make_4dof(0.55, 0.25, 0.0, -0.4)


def fuzz(profile: str, strategy: st.SearchStrategy, check: Callable[[Any], Any]) -> dict[str, int]:
    """Run `check` on values drawn from `strategy` under the Hypothesis `profile`. An MT3Error is an
    accepted refusal; any other exception fails. Returns how many values were accepted and refused
    (both must occur, or the strategy does not probe the boundary)."""
    outcomes = {"accepted": 0, "refused": 0}

    @settings(settings.get_profile(profile))
    @given(strategy)
    def run(value):
        try:
            check(value)
        except MT3Error:
            outcomes["refused"] += 1
        else:
            outcomes["accepted"] += 1

    run()
    assert outcomes["accepted"] > 0 and outcomes["refused"] > 0, outcomes
    return outcomes


# ---------------------------------------------------------------------------------------- strategies
FLOATS = st.floats(allow_nan=True, allow_infinity=True)
TEXT = st.one_of(
    st.text(max_size=40),                                                        # any unicode
    st.text(st.characters(categories=["Cs", "Cc", "Zs", "Zl", "Mn"]), max_size=8),  # surrogates, control, marks
    st.sampled_from(["", " ", "\t\n", "\x00", "open the drawer", "OPEN THE DRAWER!!!", "ｏｐｅｎ ｔｈｅ ｄｒａｗｅｒ",
                     "open\x00the\x1bdrawer", "open the drawer\ud800", "\u202eopen the drawer", "🤖 open the 🗄️",
                     "open the drawer; DROP TABLE demos; --", "pick up mug'", "ouvre le tiroir"]),
    st.builds(lambda s, n: s * n, st.sampled_from(["a", "open the drawer ", "é", "\u202e", "🤖", "\x00"]),
              st.integers(1_000, 100_000)),                                       # very long
)
ODD_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), FLOATS, st.complex_numbers(),
                        st.text(max_size=4), st.binary(max_size=4), st.just(object()),
                        st.just([[1.0, 2.0], [3.0]]), st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))
ODD_DTYPES = st.sampled_from([np.float16, np.float32, np.float64, np.int8, np.uint16, np.int64, np.bool_,
                              np.complex64, np.dtype("U3"), np.dtype("S2"), np.dtype("M8[s]")])


def odd_arrays(max_dims: int = 4) -> st.SearchStrategy:
    shapes = hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=4)
    objects = st.one_of(st.none(), FLOATS, st.text(max_size=2))
    return st.one_of(hnp.arrays(ODD_DTYPES, shapes), hnp.arrays(object, shapes, elements=objects))


_SPECIAL = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf, "huge": 1e300, "-huge": -1e300, "f32max": 3.4e38,
            "tiny": 1e-320}


@st.composite
def perturbed(draw, base: Any) -> Any:
    """`base` (an array) made odd in one way: special values, scale, dtype, shape, or as a list."""
    a = np.array(base, copy=True)
    how = draw(st.sampled_from([*_SPECIAL, "all_nan", "scale", "dtype", "drop_row", "drop_col", "transpose",
                                "add_axis", "flatten", "empty", "scalar", "list"]))
    if how in _SPECIAL and a.size:
        a = a.astype(np.float64)
        where = draw(st.lists(st.integers(0, a.size - 1), min_size=1, max_size=8))
        a.reshape(-1)[where] = _SPECIAL[how]
    elif how == "all_nan":
        a = np.full(a.shape, np.nan)
    elif how == "scale":
        a = a * draw(st.sampled_from([0.0, -1.0, 1e-12, 1000.0, 1e30]))
    elif how == "dtype":
        a = a.astype(draw(st.sampled_from([np.float16, np.int32, np.uint16, np.bool_, np.complex128, "U8", object])))
    elif how == "drop_row" and a.ndim:
        a = a[:-1]
    elif how == "drop_col" and a.ndim:
        a = a[..., :-1]
    elif how == "transpose":
        a = a.T
    elif how == "add_axis":
        a = a[None]
    elif how == "flatten":
        a = a.reshape(-1)
    elif how == "empty" and a.ndim:
        a = a[:0]
    elif how == "scalar" and a.size:
        a = a.reshape(-1)[0]
    elif how == "list":
        return a.tolist()
    return a


def odd_value(base: Any) -> st.SearchStrategy:
    """A replacement for one field whose valid value is `base`."""
    if isinstance(base, str):
        return st.one_of(TEXT, ODD_SCALARS)
    if isinstance(base, dict):
        return st.one_of(st.dictionaries(TEXT, st.one_of(FLOATS, TEXT, st.none(), st.lists(FLOATS, max_size=3)),
                                         max_size=3),
                         st.just({1: "int key", "b": 2}), st.just({"nan": float("nan")}), ODD_SCALARS)
    return st.one_of(perturbed(base), perturbed(base), odd_arrays(), ODD_SCALARS)


def fresh(value: Any) -> Any:
    return value.copy() if isinstance(value, np.ndarray) else copy.copy(value)


@st.composite
def mutated_fields(draw, base: dict[str, Any], names: list[str]) -> dict[str, Any]:
    """The fields of a valid object with one to three of `names` replaced by odd values."""
    fields = {k: fresh(v) for k, v in base.items()}
    for name in draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True)):
        fields[name] = draw(odd_value(base[name]))
    return fields


def shifted_world(fields: dict[str, Any], offset: float) -> dict[str, Any]:
    """Valid but extreme: the whole scene (camera and end effector) `offset` metres away."""
    G = se3.make(np.eye(3), [offset, -offset, offset])
    out = dict(fields)
    for name in ("T_world_cam", "T_world_ee"):
        if name in out:
            out[name] = G @ np.asarray(out[name])
    return out


# ---------------------------------------------------------------------------------------- shared data
DEMO = synthetic_demo(0)
DEMO_FIELDS = {f.name: getattr(DEMO, f.name) for f in dataclasses.fields(Demo)}
DEMO_ARRAYS = ["rgb", "depth", "mask", "K", "T_world_cam", "T_world_ee", "gripper", "timestamps", "sim_state"]
DEMO_NAMES = [*DEMO_ARRAYS, "description", "skill", "object_name", "rate_hz", "metadata"]
LIVE = make_observation({"drawer": (DRAWER, se3.make_4dof(0.03, -0.02, 0.0, 0.2) @ T_DRAWER),
                         "mug": (MUG, T_MUG)})
OBS_FIELDS = {f.name: getattr(LIVE, f.name) for f in dataclasses.fields(Observation) if f.init}
OBS_ARRAYS = ["rgb", "depth", "K", "T_world_cam", "T_world_ee"]
CLOUD = DEMO.points_world()


def demo_fields() -> st.SearchStrategy:
    return st.one_of(mutated_fields(DEMO_FIELDS, DEMO_NAMES),
                     st.builds(shifted_world, st.just(DEMO_FIELDS), st.sampled_from([1e3, 1e8, 1e15, 1e300])))


def observation_fields() -> st.SearchStrategy:
    masks = OBS_FIELDS["masks"]
    odd_masks = st.one_of(
        st.builds(lambda m: {"drawer": m}, perturbed(masks["drawer"])),
        st.dictionaries(st.one_of(TEXT, st.integers(), st.none()), st.just(masks["drawer"]), max_size=2),
        st.just({"drawer": ~masks["drawer"]}), st.just({"drawer": np.zeros_like(masks["drawer"])}), ODD_SCALARS)
    gripper = st.one_of(FLOATS, ODD_SCALARS, odd_arrays(2))
    return st.one_of(
        mutated_fields(OBS_FIELDS, OBS_ARRAYS),
        st.builds(lambda f, m: {**f, "masks": m}, st.just(OBS_FIELDS), odd_masks),
        st.builds(lambda f, g, t: {**f, "gripper": g, "timestamp": t}, st.just(OBS_FIELDS), gripper, FLOATS),
        st.builds(shifted_world, st.just(OBS_FIELDS), st.sampled_from([1e3, 1e8, 1e15, 1e300])))


def clouds() -> st.SearchStrategy:
    n = st.integers(0, 12)
    moved = st.builds(lambda x, yaw: se3.apply(se3.make_4dof(x, -x, 0.0, yaw), CLOUD).astype(np.float32),
                      st.floats(-0.05, 0.05), st.floats(-np.pi, np.pi))                       # valid
    return st.one_of(
        moved, perturbed(CLOUD), perturbed(CLOUD), odd_arrays(3), ODD_SCALARS,
        n.flatmap(lambda k: hnp.arrays(np.float32, (k, 3), elements=st.floats(-2.0, 2.0, width=32))),  # tiny
        st.builds(lambda k: np.repeat(CLOUD[:1], k, axis=0), st.integers(1, 3000)),             # one point, repeated
        st.builds(lambda k: np.stack([np.linspace(0, 0.2, k)] * 3, 1).astype(np.float32), st.integers(1, 500)),  # a line
        st.builds(lambda s: (CLOUD + np.float32(s)), st.sampled_from([1e3, 1e6, 1e12, 3e38])),  # far away
        st.builds(lambda seed: np.random.default_rng(seed).normal(0.6, 0.1, (20_000, 3)).astype(np.float32),
                  st.integers(0, 3)))                                                            # many points


def commands() -> st.SearchStrategy:
    phrased = st.sampled_from(["open the drawer", "Please open the drawer.", "pick up the mug", "grab the mug!"])
    junk = st.text(max_size=6)
    return st.one_of(phrased, st.builds(lambda a, c, b: f"{a} {c} {b}", junk, phrased, junk),
                     st.builds(lambda a, b: f"{a}open the drawer{b}", TEXT, TEXT), TEXT, ODD_SCALARS,
                     st.just(b"open the drawer"), st.just(["open the drawer"]))


# ---------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def planner(tmp_path_factory) -> MT3:
    """An MT3 (default components) over two synthetic demos: open drawer and pick up mug."""
    mt3 = MT3(DemoStore(tmp_path_factory.mktemp("fuzz") / "store"))
    mt3.add_demos([make_demo("open drawer", "drawer", DRAWER, T_DRAWER, description="open the drawer"),
                   make_demo("pick up mug", "mug", MUG, T_MUG, description="pick up the mug")])
    mt3.plan(dataclasses.replace(LIVE), "open the drawer")  # warm: models loaded
    return mt3


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Callable[[], Path]:
    """Fresh empty directories, one per call (Hypothesis examples share the module's temporary root)."""
    root, counter = tmp_path_factory.mktemp("fuzz-files"), itertools.count()
    return lambda: root / str(next(counter))


# ---------------------------------------------------------------------------------------- Demo, add_demo
@pytest.mark.parametrize("profile", PROFILES)
def test_demo_validation_refuses_with_invalid_demo_only(profile):
    def check(fields):
        demo = Demo(**fields)
        assert demo.depth.dtype == np.float32 and np.all(np.isfinite(demo.depth)) and demo.depth.min() >= 0
        assert demo.rgb.dtype == np.uint8 and demo.mask.dtype == bool and demo.mask.any()
        assert np.all((demo.gripper >= 0) & (demo.gripper <= 1)) and np.all(np.diff(demo.timestamps) > 0)
        demo.validate()

    fuzz(profile, demo_fields(), check)


@pytest.mark.parametrize("profile", PROFILES)
def test_add_demo_refuses_bad_demos_and_edited_ones(profile, tmp_path_factory):
    mt3 = MT3(DemoStore(tmp_path_factory.mktemp("fuzz-add") / "store"))

    def check(args):
        fields, edit_after = args
        if edit_after:  # a valid demo whose arrays were edited after construction
            demo = copy.copy(DEMO)
            for name, value in fields.items():
                setattr(demo, name, value)
        else:
            demo = Demo(**fields)
        demo_id = mt3.add_demo(demo)
        assert demo_id in mt3.store and mt3.store.get(demo_id).n == demo.n

    fuzz(profile, st.tuples(demo_fields(), st.booleans()), check)
    with pytest.raises(MT3Error):
        mt3.add_demo({"skill": "open drawer"})


# ---------------------------------------------------------------------------------------- Observation, plan
@pytest.mark.parametrize("profile", PROFILES)
def test_observation_validation_refuses_with_invalid_observation_only(profile):
    def check(fields):
        obs = Observation(**fields)
        assert obs.depth.dtype == np.float32 and np.all(np.isfinite(obs.depth)) and obs.depth.min() >= 0
        assert obs.rgb.dtype == np.uint8 and 0.0 <= obs.gripper <= 1.0
        assert all(isinstance(k, str) and m.dtype == bool for k, m in obs.masks.items())

    fuzz(profile, observation_fields(), check)


@pytest.mark.parametrize("profile", PROFILES)
def test_plan_on_odd_observations(profile, planner):
    def check(args):
        fields, edit_after = args
        if edit_after:  # arrays edited after construction: plan validates again
            obs = dataclasses.replace(LIVE)
            for name, value in fields.items():
                setattr(obs, name, value)
        else:
            obs = Observation(**fields)
        plan = planner.plan(obs, "open the drawer")
        assert plan.skill == "open drawer" and np.all(np.isfinite(plan.T_world_ee_align))

    fuzz(profile, st.tuples(observation_fields(), st.booleans()), check)


@pytest.mark.parametrize("profile", PROFILES)
def test_plan_on_odd_commands(profile, planner):
    def check(command):
        plan = planner.plan(dataclasses.replace(LIVE), command)
        assert plan.skill in ("open drawer", "pick up mug")

    fuzz(profile, commands(), check)


# ---------------------------------------------------------------------------------------- point clouds
@pytest.mark.parametrize("profile", PROFILES)
def test_point_cloud_functions(profile):
    voxel = st.one_of(st.sampled_from([0.005, 0.02]), FLOATS, ODD_SCALARS)
    box = st.one_of(st.just(((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))), st.tuples(odd_value(np.zeros(3)), odd_value(np.ones(3))))
    count = st.one_of(st.integers(-2, 3000), ODD_SCALARS)

    def check(args):
        points, voxel_size, (lo, hi), n = args
        valid = pc.validate_points(points)
        assert valid.dtype == np.float32 and valid.ndim == 2 and valid.shape[1] == 3 and np.isfinite(valid).all()
        for step in (lambda: pc.voxel_downsample(points, voxel_size), lambda: pc.remove_outliers(points),
                     lambda: pc.crop(points, lo, hi), lambda: pc.farthest_point_sample(points, n, rng=0)):
            try:
                out = step()
            except MT3Error:
                continue
            assert out.dtype == np.float32 and out.ndim == 2 and out.shape[1] == 3

    fuzz(profile, st.tuples(clouds(), voxel, box, count), check)


@pytest.mark.parametrize("profile", PROFILES)
def test_depth_back_projection(profile):
    base = {"depth": DEMO.depth, "K": DEMO.K, "T_world_cam": DEMO.T_world_cam, "mask": DEMO.mask}
    strategy = st.one_of(mutated_fields(base, list(base)), st.builds(lambda f: {**f, "mask": None}, st.just(base)))

    def check(f):
        points = pc.depth_to_points_world(f["depth"], f["K"], f["T_world_cam"], f["mask"])
        assert points.dtype == np.float32 and points.shape[1] == 3 and np.isfinite(points).all()

    fuzz(profile, strategy, check)


@pytest.fixture(scope="module")
def perception():
    from mt3.perception.encoders import VoxelOccupancyEncoder
    from mt3.perception.learned import LearnedGeometryEncoder, LearnedPoseEstimator
    from mt3.perception.pose import RegistrationPoseEstimator

    return {"encoders": [VoxelOccupancyEncoder(SPACE), LearnedGeometryEncoder()],
            "estimators": [RegistrationPoseEstimator(), LearnedPoseEstimator()]}


@pytest.mark.parametrize("profile", PROFILES)
def test_encoders(profile, perception, torch_one_thread):
    def check(points):
        for encoder in perception["encoders"]:
            z = encoder.encode(points)
            assert z.shape == (encoder.dim,) and np.isfinite(z).all() and abs(np.linalg.norm(z) - 1) < 1e-4

    fuzz(profile, clouds(), check)


@pytest.mark.parametrize("profile", PROFILES)
def test_pose_estimators(profile, perception, torch_one_thread):
    center = st.one_of(st.none(), st.just(CLOUD.mean(axis=0)), odd_value(np.zeros(3)))

    def check(args):
        points, live_side, rotation_center = args
        demo, live = (CLOUD, points) if live_side else (points, CLOUD)
        refusals = 0
        for estimator in perception["estimators"]:
            try:
                estimate = estimator.estimate(demo, live, rotation_center)
            except MT3Error:
                refusals += 1
                continue
            assert estimate.T_delta.shape == (4, 4) and np.isfinite(estimate.T_delta).all()
        if refusals:
            raise MT3Error("refused")  # counts as refused

    fuzz(profile, st.tuples(clouds(), st.booleans(), center), check)


# ---------------------------------------------------------------------------------------- files and the CLI
@pytest.fixture(scope="module")
def good_store(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz-store") / "store"
    DemoStore(path).add(synthetic_demo(1))
    return path


_CORRUPTIONS = ["truncate", "garbage", "flip", "delete", "empty", "json"]


@st.composite
def corrupted_store(draw, good: Path, scratch: Callable[[], Path]) -> Path:
    """A copy of a valid store with one of its files damaged, or not a store at all."""
    kind = draw(st.sampled_from(["damaged", "damaged", "missing", "file", "foreign"]))
    path = scratch()
    if kind == "missing":
        return path / "nowhere"
    if kind in ("file", "foreign"):
        path.mkdir(parents=True)
        target = path / "store" if kind == "file" else path / "notes.txt"
        target.write_bytes(draw(st.binary(max_size=64)))
        return target if kind == "file" else path
    shutil.copytree(good, path)
    files = sorted(p for p in path.rglob("*") if p.is_file())
    victim = draw(st.sampled_from(files))
    how = draw(st.sampled_from(_CORRUPTIONS))
    data = victim.read_bytes()
    if how == "truncate":
        victim.write_bytes(data[: draw(st.integers(0, max(0, len(data) - 1)))])
    elif how == "garbage":
        victim.write_bytes(draw(st.binary(min_size=1, max_size=256)))
    elif how == "flip" and data:
        at = draw(st.integers(0, len(data) - 1))
        victim.write_bytes(data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1:])
    elif how == "delete":
        victim.unlink()
    elif how == "empty":
        victim.write_bytes(b"")
    elif how == "json":
        victim.write_text(json.dumps(draw(st.one_of(st.none(), st.integers(), st.lists(st.integers(), max_size=2),
                                                    st.dictionaries(st.text(max_size=8), st.integers(), max_size=2)))))
    return path


@st.composite
def odd_npz(draw, scratch: Callable[[], Path]) -> Path:
    """A demo .npz file with garbage bytes, a bad header, or odd arrays."""
    path = scratch()
    path.mkdir(parents=True)
    target = save_demo_npz(DEMO, path / "demo.npz")
    kind = draw(st.sampled_from(["bytes", "header", "arrays", "truncate"]))
    if kind == "bytes":
        target.write_bytes(draw(st.binary(max_size=128)))
    elif kind == "truncate":
        data = target.read_bytes()
        target.write_bytes(data[: draw(st.integers(0, len(data) - 1))])
    else:
        with np.load(target) as npz:
            arrays = {k: npz[k] for k in npz.files}
        header = json.loads(str(arrays["header"]))
        if kind == "header":
            key = draw(st.sampled_from([*header, "format", "version", "description"]))
            arrays["header"] = np.array(draw(st.one_of(
                st.builds(lambda v: json.dumps({**header, key: v}), st.one_of(TEXT, FLOATS.filter(np.isfinite),
                                                                                st.none(), st.lists(st.integers(), max_size=2))),
                st.builds(lambda: json.dumps({k: v for k, v in header.items() if k != key})),
                st.builds(json.dumps, st.one_of(st.none(), st.integers(), st.lists(st.integers(), max_size=2))),
                st.text(max_size=20))))
        else:
            name = draw(st.sampled_from(sorted(k for k in arrays if k != "header")))
            value = draw(st.one_of(perturbed(arrays[name]), hnp.arrays(ODD_DTYPES, hnp.array_shapes(max_dims=3))))
            if isinstance(value, np.ndarray) and value.dtype != object:
                arrays[name] = value
            else:
                del arrays[name]
        np.savez(target, **arrays)
    return target


@pytest.mark.parametrize("profile", PROFILES)
def test_demo_npz_files(profile, scratch):
    def check(path):
        demo = load_demo_npz(path)
        assert isinstance(demo, Demo)
        demo.validate()

    fuzz(profile, odd_npz(scratch), check)


def cli(*args: Any):
    """The `mt3` command run in process (typer's CliRunner); an exception other than SystemExit propagates."""
    from typer.testing import CliRunner

    from mt3.cli import app

    result = CliRunner().invoke(app, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


@pytest.mark.parametrize("profile", PROFILES)
def test_cli_store_inputs(profile, good_store, scratch):
    def check(args):
        path, command = args
        if command == "train" and (path / "mt3_store.json").is_file():
            DemoStore(path, create=False).list()  # a store that still opens would start training: open it only
            return
        result = cli("demos", "list", "--store", path) if command == "list" else \
            cli("train", "--method", "mtact", "--store", path, "--out", scratch(), "--steps", 1)
        if result.exit_code != 0:
            assert result.exit_code == 2 and "error:" in result.output, result.output
            raise MT3Error(result.output)  # refused, with a message

    fuzz(profile, st.tuples(corrupted_store(good_store, scratch), st.sampled_from(["list", "train"])), check)


@pytest.mark.parametrize("value", ["mtact", "=runs/x", "mtact=", "", "mtact=/no/such/dir"])
def test_cli_checkpoint_option_is_checked_before_any_work(value, tmp_path):
    def bench(checkpoint: str):  # an unknown suite stops the command should the checkpoint pass
        return cli("bench", "--checkpoint", checkpoint, "--methods", "mt3,mtact", "--suite", "no-such-suite",
                   "--out", tmp_path)

    result = bench(value)
    assert result.exit_code == 2 and "METHOD=DIR" in result.output, result.output
    passed = bench(f"mtact={tmp_path}")
    assert passed.exit_code == 2 and "METHOD=DIR" not in passed.output and "no-such-suite" in passed.output


@pytest.mark.parametrize("results", [None, "garbage", '{"episodes": [{"plan": {"demo_id": "x"}}]}'])
def test_cli_explain_with_a_missing_or_corrupt_results_file(results, tmp_path):
    if results is not None:
        (tmp_path / "results.json").write_text(results)
    result = cli("explain", "--run", tmp_path, "--episode", 0)
    assert result.exit_code == 2 and "error:" in result.output
