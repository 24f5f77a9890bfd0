"""Shape blocks in receptacles fitted to them: geometry, the 2 mm fit, and near-misses that fail."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES, make_instance
from mt3.sim.objects.shape_sorter import SHAPES, outline
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from mt3.tasks.family import SkillContext
from mt3.tasks.registry import SKILLS

INSERT = SKILLS["insert rectangle block into shape sorter"]


def test_outlines_have_their_flats_across_y():
    for shape in SHAPES:
        v = outline(shape, 0.012, 1.8)
        assert v[:, 1].max() == pytest.approx(0.012)          # half width across the y flats
        assert np.cross(v[1] - v[0], v[2] - v[1]) > 0         # counter-clockwise


@pytest.mark.parametrize("receptacle", ["shape_sorter", "grab_board"])
def test_every_hole_fits_its_block_within_two_millimetres(receptacle):
    for i in range(7):
        block = make_instance("rectangle_block", i).params
        hole = INSERT.family.fit(make_instance(receptacle, i).params, block, INSERT.params)
        assert hole.contains(block.outline, 0.0)                        # it goes in
        assert not hole.contains(block.outline * (1 + 0.0021 / block.apothem), 0.0)  # > 2 mm: no


@pytest.fixture(scope="module")
def world():
    block = make_instance("rectangle_block", 1)
    sorter = make_instance("shape_sorter", 1)
    sorter = dataclasses.replace(sorter, params=INSERT.family.fit(sorter.params, block.params, INSERT.params))
    objs = [SceneObject("shape_sorter", sorter.builder(), se3.make_4dof(0.6, 0.0, TABLE_HEIGHT, 0.4), free=False),
            SceneObject("rectangle_block", block.builder(), se3.make_4dof(0.5, 0.3, TABLE_HEIGHT, 0.0))]
    w = build_world(objs, render=False)
    w.ctx = SkillContext(target="shape_sorter", params=sorter.params, secondary="rectangle_block",
                         secondary_params=block.params, rest_z=TABLE_HEIGHT)
    return w


def test_only_an_aligned_block_deep_in_the_hole_counts(world):
    p = world.ctx.params
    T_sorter = world.object_pose("shape_sorter")

    def block_at(x=0.0, z=p.floor + 0.001, yaw=0.0):
        world.set_object_pose("rectangle_block", T_sorter @ se3.make_4dof(x, 0.0, z, yaw))
        return INSERT.success(world, world.ctx)

    assert block_at() and block_at(yaw=np.pi)               # a rectangle fits every 180 deg
    assert not block_at(x=0.003)                            # 3 mm off: through the wall
    assert not block_at(yaw=np.deg2rad(15))                 # turned: keyed, it jams
    assert not block_at(z=p.height - 0.5 * p.depth)         # half way down
    assert not block_at(z=p.height + 0.01)                  # on the rim


def test_shape_categories_are_registered_with_the_right_tags():
    for shape in SHAPES:
        assert "graspable" in CATEGORIES[f"{shape}_block"].tags
    assert not CATEGORIES["shape_sorter"].free and not CATEGORIES["grab_board"].free
