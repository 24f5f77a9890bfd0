"""Occupancy encoder: unit-norm embeddings, pose sensitivity, overfitting one batch, round trip."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from mt3.perception.models.occupancy import OccupancyConfig, OccupancyEncoder, occupancy_loss
from mt3.perception.models.pointnet2 import PointNet2Config


pytestmark = pytest.mark.usefixtures("torch_one_thread")


TINY = PointNet2Config(n_points=128, sa_npoints=(32, 8), sa_radii=(0.03, 0.08), sa_nsamples=(8, 8),
                       sa_mlps=((16, 32), (32, 64)), global_dim=64)


def box_batch(rng: np.random.Generator, centres: np.ndarray, half: np.ndarray, n: int = 128, q: int = 256):
    """Surface points of axis-aligned boxes and labelled query points around them."""
    clouds, queries, labels = [], [], []
    for c, h in zip(centres, half):
        face = rng.integers(0, 3, n)
        pts = rng.uniform(-1, 1, (n, 3))
        pts[np.arange(n), face] = np.sign(pts[np.arange(n), face])
        clouds.append(c + pts * h)
        qs = c + rng.uniform(-2, 2, (q, 3)) * h
        queries.append(qs)
        labels.append(np.all(np.abs(qs - c) <= h, axis=1))
    as_t = lambda a, dt=torch.float32: torch.as_tensor(np.asarray(a), dtype=dt)  # noqa: E731
    return as_t(clouds), as_t(queries), as_t(labels)


def test_tiny_model_overfits_one_batch():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    centres = np.array([[0.5, 0.0, 0.05], [0.6, 0.1, 0.04], [0.4, -0.1, 0.08], [0.5, 0.15, 0.03]])
    half = np.array([[0.05, 0.03, 0.05], [0.02, 0.06, 0.04], [0.04, 0.04, 0.08], [0.08, 0.02, 0.03]])
    points, queries, occ = box_batch(rng, centres, half)
    model = OccupancyEncoder(OccupancyConfig(backbone=TINY, embed_dim=16, n_freqs=4, decoder_widths=(64, 64)))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(100):
        loss = occupancy_loss(model(points, queries), occ)
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert first > 0.5
    assert loss.item() < 0.15
    acc = ((model(points, queries) > 0) == occ.bool()).float().mean().item()
    assert acc > 0.95


def test_embedding_unit_norm_pose_sensitive_and_round_trip(tmp_path):
    torch.manual_seed(1)
    rng = np.random.default_rng(1)
    pts, _, _ = box_batch(rng, np.array([[0.5, 0.0, 0.05]]), np.array([[0.05, 0.02, 0.04]]))
    shifted = pts + torch.tensor([0.1, 0.0, 0.0])
    c = pts.mean(1, keepdim=True)
    yawed = (pts - c) @ torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) + c  # 90 deg about z
    fixed = OccupancyEncoder(OccupancyConfig(backbone=TINY, embed_dim=16, centre_xy=False)).eval()
    model = OccupancyEncoder(OccupancyConfig(backbone=TINY, embed_dim=16, centre_xy=True)).eval()
    with torch.no_grad():
        z_fixed = fixed.encode(torch.cat([pts, shifted]))
        z = model.encode(torch.cat([pts, shifted, yawed]))
    assert torch.allclose(z.norm(dim=-1), torch.ones(3), atol=1e-5)
    assert not torch.allclose(z_fixed[0], z_fixed[1], atol=1e-3)  # fixed task-space origin: position counts
    assert torch.allclose(z[0], z[1], atol=1e-4)  # centre_xy: table position does not
    assert not torch.allclose(z[0], z[2], atol=1e-3)  # ...but orientation (world-aligned axes) does
    floor = OccupancyEncoder(OccupancyConfig(backbone=TINY, embed_dim=16, centre_z=True)).eval()
    with torch.no_grad():
        z_floor = floor.encode(torch.cat([pts, pts + torch.tensor([0.8, -0.6, 0.35])]))
    assert torch.allclose(z_floor[0], z_floor[1], atol=1e-4)  # centre_z too: no table height or base built in
    loaded = OccupancyEncoder.from_pretrained(model.save(tmp_path / "occ.pt"))
    assert loaded.config == model.config
    with torch.no_grad():
        assert torch.equal(loaded.encode(pts), model.encode(pts))
        assert torch.equal(loaded(pts, shifted), model(pts, shifted))


def test_learned_geometry_encoder_is_deterministic():
    from mt3.perception.learned import LearnedGeometryEncoder

    torch.manual_seed(2)
    enc = LearnedGeometryEncoder(OccupancyEncoder(OccupancyConfig(backbone=TINY, embed_dim=16)))
    rng = np.random.default_rng(2)
    pts = rng.uniform(0.4, 0.6, (500, 3)).astype(np.float32)
    z = enc.encode(pts)
    assert z.shape == (16,) and z.dtype == np.float32 and enc.dim == 16
    assert abs(np.linalg.norm(z) - 1) < 1e-5
    assert np.array_equal(z, enc.encode(pts.copy()))
    import pytest

    from mt3.errors import InvalidPointCloud
    with pytest.raises(InvalidPointCloud):
        enc.encode(np.full((10, 3), np.nan, np.float32))


def test_train_encoder_logs_checkpoints_and_resumes(tmp_path):
    """train_encoder writes model.pt + log.csv; a resumed run continues from its checkpoint."""
    import csv
    from types import SimpleNamespace

    from mt3.perception.training import EncoderTrainConfig, TrainConfig, train_encoder

    rng = np.random.default_rng(5)
    centres = rng.uniform([0.45, -0.2, 0.0], [0.75, 0.2, 0.05], (6, 3))
    pts, q, occ = box_batch(rng, centres, np.full((6, 3), 0.04))
    views = SimpleNamespace(points_world=pts.numpy(), queries_world=q.numpy(), occupancy=occ.numpy() > 0.5,
                            T_world_obj=np.tile(np.eye(4), (6, 1, 1)), object_index=np.arange(6))
    cfg = EncoderTrainConfig(model=OccupancyConfig(backbone=TINY, embed_dim=8, decoder_widths=(32,)),
                             train=TrainConfig(steps=6, batch_size=4, n_queries=64, eval_every=3, checkpoint_every=3))
    first = train_encoder(cfg, tmp_path / "run", views, {"val": views}, progress=False)
    assert first.steps == 6 and first.path.is_file() and 0 <= first.metrics["val/accuracy"] <= 1
    rows = list(csv.DictReader(open(tmp_path / "run" / "log.csv")))
    assert {r["split"] for r in rows} == {"train", "val"} and max(int(r["step"]) for r in rows) == 6
    model = OccupancyEncoder.from_pretrained(first.path)
    assert model.metadata["steps"] == 6 and model.metadata["train_config"]["train"]["steps"] == 6
    cfg.train.steps = 9  # resume: continue from step 6
    again = train_encoder(cfg, tmp_path / "run", views, {"val": views}, progress=False)
    assert again.steps == 9
    steps = [int(r["step"]) for r in csv.DictReader(open(tmp_path / "run" / "log.csv")) if r["split"] == "train"]
    assert steps == list(range(1, 10))
