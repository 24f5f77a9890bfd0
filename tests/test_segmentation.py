"""GroundTruthSegmenter and rgbd.object_points_world on a synthetic observation."""
import numpy as np
import pytest

from mt3.errors import ConfigError, InvalidObservation, InvalidPointCloud, SegmentationFailed
from mt3.geometry import pointcloud as pc
from mt3.geometry import se3
from mt3.perception.rgbd import object_points_world
from mt3.perception.segmentation import SEGMENTERS, GroundTruthSegmenter, Segmenter, normalise_label
from mt3.robot.protocol import Observation

H, W = 60, 80
K = np.array([[100.0, 0.0, 40.0], [0.0, 100.0, 30.0], [0.0, 0.0, 1.0]])


def observation(masks=None, depth=None):
    T_world_cam = se3.make(np.diag([1.0, -1.0, -1.0]), [0.5, 0.0, 1.0])  # looking straight down from 1 m
    if depth is None:
        depth = np.full((H, W), 1.0, np.float32)  # table plane at world z = 0
        depth[20:40, 30:50] = 0.9  # a 10 cm tall box
    box = np.zeros((H, W), bool)
    box[20:40, 30:50] = True
    return Observation(rgb=np.zeros((H, W, 3), np.uint8), depth=depth, K=K, T_world_cam=T_world_cam,
                       T_world_ee=np.eye(4), masks={"box": box, "distractor_0": ~box} if masks is None else masks)


def test_ground_truth_returns_the_labelled_mask():
    obs = observation()
    seg = GroundTruthSegmenter()
    assert isinstance(seg, Segmenter)
    mask = seg.segment(obs, "box")
    assert mask.dtype == bool and mask.shape == (H, W)
    np.testing.assert_array_equal(mask, obs.masks["box"])
    np.testing.assert_array_equal(seg.segment(obs, "The Box "), mask)  # articles / case / spaces ignored
    assert normalise_label("  An  Apple") == "apple"
    assert SEGMENTERS["ground-truth"] is GroundTruthSegmenter


def test_unknown_label_lists_labels_and_suggests():
    with pytest.raises(SegmentationFailed) as info:
        GroundTruthSegmenter().segment(observation(), "boxx")
    msg = str(info.value)
    assert "distractor_0" in msg and "box" in msg and "Did you mean" in msg


def test_invisible_or_malformed_mask_raises():
    tiny = np.zeros((H, W), bool)
    tiny[0, 0] = True
    with pytest.raises(SegmentationFailed, match="pixels"):
        GroundTruthSegmenter(min_pixels=5).segment(observation({"box": tiny}), "box")
    with pytest.raises(InvalidObservation, match=r"masks\['box'\] has shape \(10, 10\)"):
        observation({"box": np.ones((10, 10), bool)})  # refused when the observation is built
    edited = observation()
    edited.masks["box"] = np.ones((10, 10), bool)  # an edit after construction is still caught
    with pytest.raises(SegmentationFailed, match="shape"):
        GroundTruthSegmenter().segment(edited, "box")
    with pytest.raises(SegmentationFailed, match="none"):
        GroundTruthSegmenter().segment(observation({}), "box")
    with pytest.raises(ConfigError):
        GroundTruthSegmenter(min_pixels=0)


def test_object_points_world_top_face_outliers_and_downsampling():
    depth = observation().depth.copy()
    depth[25, 35] = 0.3  # a flying pixel inside the mask, 60 cm above the box
    obs = observation(depth=depth)
    pts = object_points_world(obs, GroundTruthSegmenter().segment(obs, "box"), voxel_size=0.01)
    assert pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 3
    np.testing.assert_allclose(pts[:, 2], 0.1, atol=1e-4)  # the box top, in the world frame
    assert pts[:, 0].min() > 0.5 - 0.11 and pts[:, 0].max() < 0.5 + 0.11
    raw = pc.depth_to_points_world(obs.depth, K, obs.T_world_cam, obs.masks["box"])
    assert len(pts) < len(raw)  # downsampled from 400 pixels at ~9 mm spacing to 1 cm voxels


def test_object_points_world_empty_mask_raises():
    obs = observation()
    with pytest.raises(InvalidPointCloud):
        object_points_world(obs, np.zeros((H, W), bool))
