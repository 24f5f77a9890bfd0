"""BC transformer CVAE: save/load round trip, one-batch overfit, conditioning, loss terms."""
from __future__ import annotations

import pytest
import torch

from mt3.errors import ModelError
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.model import BCModel, FiLM

pytestmark = pytest.mark.usefixtures("torch_one_thread")


TINY = dict(n_points=64, d_model=32, n_heads=2, enc_layers=1, dec_layers=1, vae_enc_layers=1,
            dim_feedforward=64, latent_dim=8, dropout=0.0,
            pointnet={"sa_npoints": [32, 8], "sa_radii": [0.05, 0.15], "sa_nsamples": [8, 8],
                      "sa_mlps": [[16, 32], [32, 32]], "global_dim": 32})


def _batch(B: int = 8, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "points": torch.rand(B, 64, 3, generator=g) * 0.2,
        "history": torch.randn(B, BCConfig().history, 6, generator=g) * 0.01,
        "text": torch.nn.functional.normalize(torch.randn(B, 384, generator=g), dim=-1),
        "actions": torch.randn(B, 3, 6, generator=g) * 0.01,
        "gripper": (torch.rand(B, 3, generator=g) > 0.5).float(),
        "terminal": (torch.rand(B, 3, generator=g) > 0.7).float(),
    }


def _model(seed: int = 0, **cfg) -> BCModel:
    torch.manual_seed(seed)
    return BCModel(BCConfig(**{**TINY, **cfg}))


def test_round_trip_gives_identical_outputs(tmp_path):
    model = _model()
    b = _batch()
    model.action_norm.fit(b["actions"].numpy())
    model.history_norm.fit(b["history"].numpy())
    model.eval()
    path = model.save(tmp_path / "bc.pt", metadata={"skills": {"open drawer": "drawer"}})
    loaded = BCModel.from_pretrained(path)
    assert loaded.config == model.config and loaded.metadata["skills"] == {"open drawer": "drawer"}
    for a, c in zip(model.predict(b["points"], b["history"], b["text"]),
                    loaded.predict(b["points"], b["history"], b["text"])):
        torch.testing.assert_close(a, c, rtol=0, atol=0)
    torch.testing.assert_close(loaded.action_norm.std, model.action_norm.std)


def test_loading_other_kind_or_missing_file_raises(tmp_path):
    from mt3.perception.models.pointnet2 import PointNet2Config, PointNet2Encoder

    PointNet2Encoder(PointNet2Config(n_points=64, sa_npoints=(32, 8))).save(tmp_path / "pn.pt")
    with pytest.raises(ModelError, match="bc_policy"):
        BCModel.from_pretrained(tmp_path / "pn.pt")
    with pytest.raises(ModelError, match="does not exist"):
        BCModel.from_pretrained(tmp_path / "missing.pt")


def test_one_batch_overfit():
    model = _model(kl_weight=0.1)
    b = _batch()
    model.action_norm.fit(b["actions"].numpy())
    model.history_norm.fit(b["history"].numpy())
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    model.train()
    first = None
    for _ in range(250):
        loss, logs = model.loss(b)
        first = first or logs
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert logs["translation"] < 0.1 and logs["rotation"] < 0.1, logs  # normalised L1 (std units)
    assert logs["gripper"] < 0.05 and logs["terminal"] < 0.05, logs
    assert logs["translation"] < 0.2 * first["translation"]
    # the prior (z = 0) prediction reproduces the chunk to within a fraction of its spread
    model.eval()
    rel, grip, term = model.predict(b["points"], b["history"], b["text"])
    err = (rel - b["actions"]).abs().mean() / b["actions"].abs().mean()
    assert err < 0.5, float(err)
    assert torch.equal(grip > 0.5, b["gripper"] > 0.5) and torch.equal(term > 0.5, b["terminal"] > 0.5)
    # the Kendall weights moved away from 1 (they are learned)
    assert model.log_vars.detach().abs().max() > 0.05


def test_outputs_depend_on_language_points_and_history():
    model = _model().eval()
    b = _batch(2)
    base = model.predict(b["points"], b["history"], b["text"])[0]
    other_text = torch.roll(b["text"], 1, dims=0)
    assert not torch.allclose(base, model.predict(b["points"], b["history"], other_text)[0])
    assert not torch.allclose(base, model.predict(b["points"] + 0.05, b["history"], b["text"])[0])
    assert not torch.allclose(base, model.predict(b["points"], b["history"] * 3, b["text"])[0])


def test_film_starts_as_identity_and_modulates_channels():
    film = FiLM(4, 3)
    x = torch.randn(2, 5, 3)
    cond = torch.randn(2, 4)
    torch.testing.assert_close(film(x, cond), x)
    with torch.no_grad():
        film.proj.bias[:3] = 1.0  # gamma = 1 -> features doubled
    torch.testing.assert_close(film(x, cond), 2 * x)


def test_posterior_is_used_in_training_and_prior_at_test():
    model = _model()
    b = _batch(4)
    model.train()
    out = model(b["points"], b["history"], b["text"], b["actions"], b["gripper"])
    assert out.mu is not None and out.mu.shape == (4, 8)
    model.eval()
    out = model(b["points"], b["history"], b["text"])
    assert out.mu is None and out.pose.shape == (4, 3, 6) and out.terminal_logit.shape == (4, 3)
    assert torch.isfinite(out.pose).all()
