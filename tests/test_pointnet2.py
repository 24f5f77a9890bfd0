"""PointNet++ backbone: FPS and ball query against brute force, shapes, save/load round trip."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from mt3.errors import ModelError
from mt3.perception.models.pointnet2 import (PointNet2Config, PointNet2Encoder, ball_query,
                                             farthest_point_sample)


def brute_fps(points: np.ndarray, m: int) -> list[int]:
    chosen = [0]
    for _ in range(m - 1):
        d = np.array([min(np.sum((p - points[c]) ** 2) for c in chosen) for p in points])
        chosen.append(int(np.argmax(d)))
    return chosen


def brute_ball(points: np.ndarray, centre: np.ndarray, radius: float, k: int) -> list[int]:
    inside = [i for i, p in enumerate(points) if np.sum((p - centre) ** 2) <= radius ** 2]
    if not inside:
        inside = [int(np.argmin(np.sum((points - centre) ** 2, axis=1)))]
    inside = inside[:k]
    return inside + [inside[0]] * (k - len(inside))


def test_fps_matches_brute_force():
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-1, 1, size=(3, 40, 3))
    idx = farthest_point_sample(torch.as_tensor(xyz), 12)
    assert idx.shape == (3, 12) and idx.dtype == torch.long
    for b in range(3):
        assert idx[b].tolist() == brute_fps(xyz[b], 12)
        assert len(set(idx[b].tolist())) == 12


def test_ball_query_matches_brute_force():
    rng = np.random.default_rng(1)
    xyz = rng.uniform(-1, 1, size=(2, 60, 3))
    centres = rng.uniform(-1.3, 1.3, size=(2, 9, 3))
    centres[0, 0] = [5.0, 5.0, 5.0]  # nothing in range -> nearest point
    idx = ball_query(torch.as_tensor(xyz), torch.as_tensor(centres), 0.5, 6)
    assert idx.shape == (2, 9, 6)
    for b in range(2):
        for m in range(9):
            assert idx[b, m].tolist() == brute_ball(xyz[b], centres[b, m], 0.5, 6)


def test_encoder_shapes_and_round_trip(tmp_path):
    cfg = PointNet2Config(n_points=128, sa_npoints=(32, 8), sa_radii=(0.2, 0.4), sa_nsamples=(8, 8),
                          sa_mlps=((16, 16), (16, 32)), global_dim=24)
    torch.manual_seed(0)
    model = PointNet2Encoder(cfg).eval()
    xyz = torch.rand(2, 128, 3)
    out = model(xyz)
    assert out.global_feat.shape == (2, 24)
    assert out.tokens.shape == (2, 8, 32) and out.token_xyz.shape == (2, 8, 3)
    # token centres are input points
    assert torch.isclose(out.token_xyz[0, :, None, :], xyz[0, None], atol=0).all(-1).any(-1).all()
    path = model.save(tmp_path / "pn2.pt")
    loaded = PointNet2Encoder.from_pretrained(path)
    again = loaded(xyz)
    assert loaded.config == cfg
    assert torch.equal(again.global_feat, out.global_feat) and torch.equal(again.tokens, out.tokens)


def test_encoder_is_permutation_invariant():
    cfg = PointNet2Config(n_points=64, sa_npoints=(16,), sa_radii=(0.3,), sa_nsamples=(8,),
                          sa_mlps=((16,),), global_dim=8)
    model = PointNet2Encoder(cfg).eval()
    xyz = torch.rand(1, 64, 3)
    perm = torch.randperm(64)
    perm = perm[perm != 0]
    perm = torch.cat([torch.zeros(1, dtype=torch.long), perm])  # keep FPS start point
    a = model(xyz).global_feat
    b = model(xyz[:, perm]).global_feat
    assert torch.allclose(a, b, atol=1e-5)


def test_bad_inputs_raise():
    with pytest.raises(ModelError):
        PointNet2Config(sa_npoints=(256,), sa_radii=(0.1, 0.2))
    with pytest.raises(ModelError):
        PointNet2Config(n_points=100, sa_npoints=(256, 64))
    model = PointNet2Encoder(PointNet2Config())
    with pytest.raises(ModelError):
        model(torch.rand(1, 100, 3))
    with pytest.raises(ModelError):
        model(torch.rand(1, 2048, 2))
    with pytest.raises(ModelError):
        farthest_point_sample(torch.rand(1, 5, 3), 6)


def test_loading_wrong_kind_raises(tmp_path):
    from mt3.perception.models.checkpoint import load_checkpoint
    model = PointNet2Encoder(PointNet2Config())
    path = model.save(tmp_path / "m.pt")
    with pytest.raises(ModelError):
        load_checkpoint(path, kind="other")
    with pytest.raises(ModelError):
        PointNet2Encoder.from_pretrained(tmp_path / "missing.pt")
