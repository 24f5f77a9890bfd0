"""Hierarchical retrieval: skill filter by language, then geometry + pose by cosine similarity."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import SPACE, box_object, cylinder_object, make_demo, make_observation  # noqa: E402

from mt3.data.store import DemoStore  # noqa: E402
from mt3.errors import RetrievalFailed  # noqa: E402
from mt3.geometry import pointcloud, se3  # noqa: E402
from mt3.perception.encoders import VoxelOccupancyEncoder  # noqa: E402
from mt3.retrieval.hierarchical import HierarchicalRetriever  # noqa: E402

INSTANCES = {
    "small box": box_object((0.08, 0.06, 0.07)),
    "tall box": box_object((0.07, 0.07, 0.16)),
    "wide box": box_object((0.16, 0.10, 0.06)),
    "can": cylinder_object(0.04, 0.12),
}
POSES = [se3.make_4dof(0.55, -0.12, 0.0, 0.0), se3.make_4dof(0.62, 0.10, 0.0, 0.6), se3.make_4dof(0.70, 0.0, 0.0, -0.5)]


@pytest.fixture(scope="module")
def store_and_ids(tmp_path_factory: pytest.TempPathFactory):
    encoder = VoxelOccupancyEncoder(SPACE)
    store = DemoStore(tmp_path_factory.mktemp("store"))
    demos, keys = [], []
    for instance, parts in INSTANCES.items():
        for p, T in enumerate(POSES):
            demos.append(make_demo("pick up object", "object", parts, T, instance=instance, pose=p))
            keys.append((instance, p))
    # A second skill on the same objects: the language stage must keep it out.
    demos.append(make_demo("push object", "object", INSTANCES["tall box"], POSES[0], instance="tall box", pose=0))
    ids = store.add_many(demos, encoder=encoder)
    return store, encoder, dict(zip(keys, ids)), ids[-1]


def _live_points(parts, T_world_obj) -> np.ndarray:
    obs = make_observation({"object": (parts, T_world_obj)})
    cloud = pointcloud.depth_to_points_world(obs.depth, obs.K, obs.T_world_cam, mask=obs.masks["object"])
    return pointcloud.voxel_downsample(cloud, 0.005)


def test_same_instance_same_pose_is_retrieved(store_and_ids) -> None:
    store, encoder, ids, _ = store_and_ids
    retriever = HierarchicalRetriever(store, encoder)
    for (instance, p), demo_id in ids.items():
        r = retriever.retrieve("pick up the object", _live_points(INSTANCES[instance], POSES[p]), k=3)
        assert r.demo_id == demo_id, (instance, p, r.topk)
        assert r.skill == "pick up object" and r.object_name == "object"
        assert r.score > 0.99
        assert len(r.topk) == 3 and r.topk[0] == (r.demo_id, r.score)
        assert all(a[1] >= b[1] for a, b in zip(r.topk, r.topk[1:]))
        np.testing.assert_allclose(np.linalg.norm(r.embedding), 1.0, atol=1e-5)


def test_nearby_pose_retrieves_same_instance(store_and_ids) -> None:
    store, encoder, ids, _ = store_and_ids
    retriever = HierarchicalRetriever(store, encoder)
    T = POSES[1] @ se3.make_4dof(0.01, -0.01, 0.0, 0.05)  # slightly moved and turned
    r = retriever.retrieve("pick up object", _live_points(INSTANCES["wide box"], T))
    assert r.demo_id == ids[("wide box", 1)], r.topk


def test_skill_filter(store_and_ids) -> None:
    store, encoder, _, push_id = store_and_ids
    retriever = HierarchicalRetriever(store, encoder)
    r = retriever.retrieve("push the object", _live_points(INSTANCES["can"], POSES[2]))
    assert r.demo_id == push_id and r.topk == [(push_id, r.score)]
    assert retriever.object_name("push object") == "object"


def test_missing_skill_and_empty_store(store_and_ids, tmp_path: Path) -> None:
    store, encoder, _, _ = store_and_ids
    assert HierarchicalRetriever(store, encoder).match("Push the object!").skill == "push object"
    with pytest.raises(RetrievalFailed):
        HierarchicalRetriever(store, encoder).object_name("open drawer")
    with pytest.raises(RetrievalFailed):
        HierarchicalRetriever(DemoStore(tmp_path / "empty"), encoder).match("pick up object")
