"""A flex cloth in a scene (`mt3.sim.objects.cloth`, not a registered category yet): it compiles
through the builder's spec-level callable, shows up in its label's head-camera mask, its contacts
count as its object's, and the world's state round trip covers its vertices."""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3
from mt3.sim.objects import cloth
from mt3.sim.objects.base import instance_rng
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world


def _world(render: bool):
    p = cloth.CATEGORIES["cloth"].sample(instance_rng("cloth", 0))
    obj = SceneObject("cloth", lambda body, prefix: cloth.build_cloth(body, prefix, p),
                      se3.make_4dof(0.6, 0.0, TABLE_HEIGHT, 0.3), free=False, category="cloth")
    return build_world([obj], render=render), p


def test_flex_cloth_rests_is_masked_and_touches_as_its_object():
    world, p = _world(render=True)
    assert world.model.nflex == 1 and world.model.flex_vertnum[0] == p.n * p.n
    world.step(150)                                             # 0.3 s: settles on the table
    z = [world.body_pose(b)[2, 3] - TABLE_HEIGHT for b in p.vertex_bodies("cloth")]
    assert np.all(np.abs(np.array(z) - p.radius) < 0.003)
    mask = world.capture().masks["cloth"]
    assert mask.sum() > 2000      # the flex's pixels (~5800), not just its loop's (~200)
    table = world.subtree_bodies("table")
    assert world.contacts_between("cloth", "table") and not table[world.model.flex_vertbodyid].any()
    assert not world.gripper_contacts("cloth")
    world.close()


def test_state_round_trip_covers_the_vertices():
    world, p = _world(render=False)
    world.step(50)
    state = world.get_state()
    k = p.index(*p.corner("a"))
    before = world.body_pose(f"cloth/v{k}")[:3, 3].copy()
    world.data.joint(f"cloth/v{k}_z").qpos[0] += 0.05            # lift corner a by 5 cm
    world.forward()
    assert world.body_pose(f"cloth/v{k}")[2, 3] > before[2] + 0.04
    world.set_state(state)
    assert np.allclose(world.body_pose(f"cloth/v{k}")[:3, 3], before)
