"""The particle families (pour, scoop, fill, stir, wash): each predicate passes its scripted
demonstration and fails a scripted near miss. Rollouts run without rendering, one scene each."""
from __future__ import annotations

import numpy as np

from mt3.sim.objects import CATEGORIES, make_instance, particle_library
from mt3.sim.stream import Stream
from mt3.tasks.families import FAMILIES, fill, pour, scoop, stir, wash
from mt3.tasks.families.common import grain_positions, held_extent
from mt3.tasks.registry import SKILLS
from test_families_rigid import rollout as rigid_rollout


def rollout(name: str, demo=None, scene: int = 0):
    """`test_families_rigid.rollout` with the family's demonstrator replaced by `demo(p, s, q)` (a near
    miss); returns (episode, success after 1 s)."""
    edit = None if demo is None else (lambda keys, p, s: demo(p, s, SKILLS[name].params))
    return rigid_rollout(name, edit, scene=scene)


def test_families_and_categories_are_registered():
    assert {"pour", "scoop", "fill", "wash", "stir"} <= set(FAMILIES)
    count = {m: sum(s.macro == m for s in SKILLS.values()) for m in ("pour", "scoop", "fill", "wash", "stir")}
    assert count["pour"] >= 3 and count["scoop"] >= 1, count
    assert count["fill"] >= 2 and count["wash"] >= 3 and count["stir"] >= 3, count
    for name, cat in particle_library.CATEGORIES.items():
        assert CATEGORIES[name] is cat and cat.n_instances >= 7
        params = [make_instance(name, i).params for i in range(7)]
        sizes = {(round(q.footprint_radius, 4), round(q.height, 4)) for q in params}
        assert len(sizes) == 7, name     # instances differ


def test_filled_containers_hold_their_grains_inside():
    for name in ("cereal_cup", "cereal_carton", "sugar_bowl"):
        p = make_instance(name, 0).params
        pts = p.grain_positions
        assert len(pts) == p.n >= 30, name
        assert np.all(np.hypot(pts[:, 0], pts[:, 1]) + p.grain_r <= p.inner_radius), name
        assert np.all(pts[:, 2] - p.grain_r >= p.floor_height), name


def test_stream_releases_drops_that_fall_and_drain():
    # the bowl held beside the stream: the drops fall into the basin (a bowl under it keeps them)
    ep, _ = rollout("wash bowl with water",
                    demo=lambda p, s, q: wash.demo(p, s, q, offset=(0.0, s.footprint_radius + 0.03, 0.0)))
    mon = ep.world.monitors[0]
    assert isinstance(mon.stream, Stream)
    assert len(mon.stream.live) >= 1                     # drops are in the air
    assert len(mon.stream.parked) >= 1                   # and drained ones were parked again
    z = grain_positions(ep.world, "sink", ep.task.instance.params.drops, frame="sink")[:, 2]
    assert z.min() < 0                                   # parked under the table


def test_stir_passes_its_demo():
    ep, ok = rollout("stir spoon in cup")
    assert ok and ep.task.context(ep.world).monitor.best >= 2 * np.pi


def test_stir_three_quarters_of_a_turn_fails():
    ep, ok = rollout("stir spoon in cup", demo=lambda p, s, q: stir.demo(p, s, q, turns=0.75))
    assert not ok and ep.task.context(ep.world).monitor.best < 2 * np.pi


def test_stir_above_the_rim_fails():
    ep, ok = rollout("stir spoon in cup", demo=lambda p, s, q: stir.demo(p, s, q, z=p.height + 0.01))
    assert not ok and ep.task.context(ep.world).monitor.best == 0.0


def test_wash_passes_its_demo():
    ep, ok = rollout("wash bowl with water")
    assert ok and ep.task.context(ep.world).monitor.time_in >= 1.0


def test_wash_beside_the_stream_fails():
    ep, ok = rollout("wash bowl with water",
                     demo=lambda p, s, q: wash.demo(p, s, q, offset=(0.0, s.footprint_radius + 0.03, 0.0)))
    assert not ok and ep.task.context(ep.world).monitor.time_in == 0.0


def test_wash_half_a_second_in_the_stream_fails():
    # stopped with only the rim under the spout: it crosses the stream briefly, in and out
    ep, ok = rollout("wash bowl with water", demo=lambda p, s, q: wash.demo(
        p, s, q, offset=(s.footprint_radius - 0.025, 0.0, 0.0), scrubs=0))
    t = ep.task.context(ep.world).monitor.time_in
    assert not ok and 0.0 < t < 1.0, t


def _filled(ep):
    c = ep.task.context(ep.world)
    pts = grain_positions(ep.world, c.target, c.params.drops, frame=c.secondary)
    return int(pour.inside(c.secondary_params, pts).sum())


def test_fill_passes_its_demo():
    ep, ok = rollout("fill bowl with water")
    assert ok and _filled(ep) >= fill.N


def test_fill_beside_the_tap_fails():
    ep, ok = rollout("fill bowl with water", demo=lambda p, s, q: fill.demo(
        p, s, q, offset=(held_extent(s) + fill.CLEAR, 0.0, 0.0)))
    assert not ok and _filled(ep) == 0


def _poured(ep) -> int:
    return pour.poured(ep.world, ep.task.context(ep.world))


def test_pour_passes_its_demo():
    ep, ok = rollout("pour from cup into bowl")
    assert ok and _poured(ep) >= pour.SHARE * ep.task.secondary.params.n


def test_pour_beside_the_receptacle_fails():
    # the lip 4 cm beyond the rim, to the side: the grains land on the table
    ep, ok = rollout("pour from cup into bowl", demo=lambda p, s, q: pour.demo(
        p, s, q, offset=(pour.LIP_PAST, p.inner_radius + 0.04, 0.0)))
    assert not ok and _poured(ep) == 0


def test_pour_leaving_the_source_tilted_fails():
    ep, ok = rollout("pour from cup into bowl", demo=lambda p, s, q: pour.demo(p, s, q, turn_back=False))
    assert not ok and _poured(ep) >= pour.SHARE * ep.task.secondary.params.n   # poured, but not upright


def _scooped(ep) -> int:
    return scoop.scooped(ep.world, ep.task.context(ep.world))


def test_scoop_passes_its_demo():
    ep, ok = rollout("scoop sugar from bowl")
    assert ok and _scooped(ep) >= scoop.MIN_GRAINS


def test_scoop_lifted_only_3_cm_over_the_rim_fails():
    ep, ok = rollout("scoop sugar from bowl", demo=lambda p, s, q: scoop.demo(p, s, q, lift=0.03))
    assert not ok and _scooped(ep) >= scoop.MIN_GRAINS    # sugar in the scoop, but too low
