"""BC training budgets that scale with the data: epochs, a held-out split of the demos, early stopping on
its loss and the best weights kept (`mt3.policies.bc.train`)."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from mt3.data.synthetic import synthetic_demo
from mt3.errors import ConfigError
from mt3.policies.bc import train as bc_train
from mt3.policies.bc.config import MODEL_SIZES, BCConfig
from mt3.policies.bc.dataset import DemoSource
from mt3.policies.bc.train import build_dataset, split_demos, train_policy

TINY = dict(n_points=64, d_model=32, n_heads=2, enc_layers=1, dec_layers=1, vae_enc_layers=1, dim_feedforward=64,
            latent_dim=8, dropout=0.0, batch_size=8, log_every=4, checkpoint_every=100, phase="interaction",
            pointnet={"sa_npoints": [32, 8], "sa_radii": [0.05, 0.15], "sa_nsamples": [8, 8],
                      "sa_mlps": [[16, 32], [32, 32]], "global_dim": 32})


class _Embedder:
    def embed(self, texts):
        return np.stack([np.random.default_rng(len(t)).normal(size=384) for t in texts]).astype(np.float32)


def _sources(n: int, skills=("pick up mug",)) -> list[DemoSource]:
    return [DemoSource.from_demo(synthetic_demo(i, skill=skills[i % len(skills)])) for i in range(n)]


def test_the_budget_is_epochs_over_the_samples_capped_by_steps():
    assert BCConfig(epochs=2, batch_size=16, steps=1000).budget(100) == 13
    assert BCConfig(epochs=2, batch_size=16, steps=10).budget(100) == 10
    assert BCConfig(steps=300).budget(100) == 300 == BCConfig(steps=300).budget(10_000)
    # a floor for a handful of demos (one demo's interaction is ~40 samples), still under the cap
    assert BCConfig(epochs=2, batch_size=16, steps=1000, min_steps=200).budget(100) == 200
    assert BCConfig(epochs=2, batch_size=16, steps=1000, min_steps=200).budget(10_000) == 1000
    assert BCConfig(epochs=2, batch_size=16, steps=150, min_steps=200).budget(100) == 150
    assert BCConfig(epochs=1, batch_size=32).budget(1) == 1
    for bad in (dict(epochs=0), dict(val_fraction=1.0), dict(patience=-1), dict(eval_every=0)):
        with pytest.raises(ConfigError):
            BCConfig(**bad)
    assert BCConfig().sized("tiny").d_model == MODEL_SIZES["tiny"]["d_model"]
    with pytest.raises(ConfigError, match="size"):
        BCConfig().sized("huge")


def test_held_out_demos_leave_every_skill_a_training_demo():
    def ids(split):
        return tuple([id(s) for s in part] for part in split)

    sources = _sources(6, skills=("pick up mug", "press button", "open drawer"))
    train, val = split_demos(sources, 0.5, seed=0)
    assert len(val) == 3 and len(train) == 3 and {s.skill for s in train} == {s.skill for s in sources}
    assert ids(split_demos(sources[:1], 0.5, 0)) == ([id(sources[0])], [])
    assert ids(split_demos(sources, 0.0, 0)) == ([id(s) for s in sources], [])
    assert ids(split_demos(sources, 0.5, seed=0)) == ids((train, val))    # seeded


def test_training_stops_early_and_keeps_the_best_validated_weights(tmp_path, monkeypatch):
    """A scripted validation curve (best at the 2nd validation, then worse): with patience 2 training
    stops 2 validations later, logs each one, and returns the weights saved at the best step."""
    cfg = BCConfig(**TINY, steps=400, epochs=50, eval_every=2, patience=2, val_fraction=0.3)
    sources = _sources(4)
    train_src, val_src = split_demos(sources, cfg.val_fraction, 0)
    data, val = build_dataset(train_src, cfg, _Embedder(), 0), build_dataset(val_src, cfg, _Embedder(), 1)
    curve = iter([1.0, 0.5, 0.7, 0.8, 0.9, 1.0])
    saved = {}

    def scripted(model, dataset, device, seed):
        value = next(curve)
        if value == 0.5:
            saved["weights"] = {k: v.clone() for k, v in model.state_dict().items()}
        return value

    monkeypatch.setattr(bc_train, "validation_loss", scripted)
    model = train_policy(data, tmp_path / "p", progress=False, val=val)
    assert model.training_summary["steps"] == 8 and model.training_summary["best_step"] == 4
    assert model.training_summary["budget"] == cfg.budget(len(data)) > 8
    assert all(torch.equal(v, saved["weights"][k]) for k, v in model.state_dict().items())
    with (tmp_path / "p" / "loss.csv").open() as fh:
        vals = [float(r["val"]) for r in csv.DictReader(fh) if r["val"]]
    assert vals == [1.0, 0.5, 0.7, 0.8]


def test_the_real_validation_loss_is_finite_and_deterministic(tmp_path):
    cfg = BCConfig(**TINY, steps=4, val_fraction=0.5, eval_every=2)
    sources = _sources(2)
    _, val_src = split_demos(sources, cfg.val_fraction, 0)
    val = build_dataset(val_src, cfg, _Embedder(), 1)
    model = train_policy(build_dataset(sources[:1], cfg, _Embedder(), 0), tmp_path / "p", progress=False, val=val)
    a = bc_train.validation_loss(model, val, torch.device("cpu"), 0)
    assert np.isfinite(a) and a == bc_train.validation_loss(model, val, torch.device("cpu"), 0)
    assert (tmp_path / "p" / "best.pt").is_file()
