"""Choosing among several objects of one noun: the one the demonstrated motion goes to."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from synthetic_rgbd import box_object, make_demo, make_observation  # noqa: E402

from mt3.eval.runner import demo_mask  # noqa: E402
from mt3.geometry import se3  # noqa: E402
from mt3.perception.instance_choice import nearest_to  # noqa: E402
from mt3.perception.segmentation import segment_with  # noqa: E402


def _box(center, size, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    return np.asarray(center) + rng.uniform(-0.5, 0.5, (n, 3)) * np.asarray(size)


def test_nearest_to_picks_the_cloud_the_gripper_goes_to():
    left, right = _box((0.5, -0.2, 0.05), (0.08, 0.08, 0.1)), _box((0.5, 0.2, 0.05), (0.08, 0.08, 0.1))
    assert nearest_to([left, right], (0.5, 0.17, 0.12)) == 1
    assert nearest_to([left, right], (0.5, -0.15, 0.12)) == 0
    assert nearest_to([np.zeros((0, 3)), left], (0.5, 0.2, 0.0)) == 1, "an empty cloud is never nearest"


def test_segment_with_passes_prefer_only_to_a_segmenter_that_takes_it():
    masks = [np.eye(4, dtype=bool), ~np.eye(4, dtype=bool)]

    class Plain:
        def segment(self, observation, object_name):
            return masks[0]

    class Choosing:
        def segment(self, observation, object_name, prefer=None):
            return masks[prefer(masks)] if prefer else masks[0]

    assert np.array_equal(segment_with(Plain(), None, "mug", prefer=lambda m: 1), masks[0])
    assert np.array_equal(segment_with(Choosing(), None, "mug", prefer=lambda m: 1), masks[1])
    assert np.array_equal(segment_with(Choosing(), None, "mug"), masks[0])



def test_a_demo_is_segmented_at_the_object_its_motion_goes_to():
    """Of two objects of the noun in a demo's first frame, the bench's demo mask is the one nearest the
    gripper's first pose, however confident the segmenter is of the other."""
    other = (box_object((0.10, 0.07, 0.08)), se3.make_4dof(0.55, 0.25, 0.0, 0.3))
    demo = make_demo("pick up box", "box", box_object((0.10, 0.07, 0.08)), se3.make_4dof(0.6, -0.1, 0.0, 0.1),
                     distractors={"other": other})
    other_mask = make_observation({"other": other}).masks["other"]

    class Both:
        def segment(self, observation, object_name, prefer=None):
            masks = [other_mask, demo.mask]
            return masks[prefer(masks)] if prefer else masks[0]

    assert np.array_equal(demo_mask(Both(), demo), demo.mask)
