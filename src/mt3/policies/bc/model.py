"""MT-ACT+ network: PointNet++ over the EE-frame object cloud, FiLM-modulated by the task-description
embedding, an ACT-style transformer CVAE over [latent, language, history, point tokens] that decodes a
chunk of k relative EE poses + gripper + terminal.

Training: a posterior encoder over the (normalised) action chunk and history gives z ~ q(z | a, h, l);
loss = sum_i exp(-s_i) L_i + s_i over the reconstruction terms (translation L1, rotation L1, gripper BCE,
terminal BCE) with learned homoscedastic log-variances s_i (Kendall et al. 2017), + kl_weight * KL(q || N(0, I)).
Inference: z = 0 (the prior mean).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mt3.perception.models.checkpoint import SavableModel
from mt3.perception.models.pointnet2 import PointNet2Config, PointNet2Encoder
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.normalizer import Normalizer

LOSS_TERMS = ("translation", "rotation", "gripper", "terminal")


class FiLM(nn.Module):
    """Feature-wise linear modulation: x * (1 + gamma(l)) + beta(l); starts as the identity."""

    def __init__(self, cond_dim: int, channels: int):
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """x (B, ..., C), cond (B, cond_dim)."""
        gamma, beta = self.proj(cond).chunk(2, dim=-1)
        shape = (x.shape[0],) + (1,) * (x.ndim - 2) + (x.shape[-1],)
        return x * (1 + gamma.view(shape)) + beta.view(shape)


def _encoder(cfg: BCConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(cfg.d_model, cfg.n_heads, cfg.dim_feedforward, cfg.dropout,
                                       batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


@dataclass
class BCOutput:
    """Normalised pose chunk (B,k,6), gripper and terminal logits (B,k), posterior mu/logvar (B,Z) or None."""

    pose: Tensor
    gripper_logit: Tensor
    terminal_logit: Tensor
    mu: Tensor | None = None
    logvar: Tensor | None = None


class BCModel(SavableModel):
    """forward(points_ee (B,P,3), history (B,h,6), text (B,D), actions=None, gripper=None) -> BCOutput."""

    kind = "bc_policy"
    config_cls = BCConfig

    def __init__(self, config: BCConfig):
        super().__init__()
        self.config = cfg = config
        d = cfg.d_model
        pn_cfg = PointNet2Config(**{**cfg.pointnet, "n_points": cfg.n_points})
        self.backbone = PointNet2Encoder(pn_cfg)
        self.film_tokens = FiLM(cfg.text_dim, pn_cfg.token_dim)
        self.film_global = FiLM(cfg.text_dim, pn_cfg.global_dim)
        self.token_proj = nn.Linear(pn_cfg.token_dim, d)
        self.token_pos = nn.Sequential(nn.Linear(3, d), nn.GELU(), nn.Linear(d, d))
        self.global_proj = nn.Linear(pn_cfg.global_dim, d)
        self.lang_proj = nn.Linear(cfg.text_dim, d)
        self.hist_proj = nn.Linear(6, d)
        self.latent_proj = nn.Linear(cfg.latent_dim, d)
        self.hist_pos = nn.Parameter(torch.randn(cfg.history, d) * 0.02)
        self.type_embed = nn.Parameter(torch.randn(5, d) * 0.02)  # latent, language, global, history, points
        self.encoder = _encoder(cfg, cfg.enc_layers)
        dec_layer = nn.TransformerDecoderLayer(d, cfg.n_heads, cfg.dim_feedforward, cfg.dropout,
                                               batch_first=True, norm_first=True)
        self.decoder = nn.TransformerDecoder(dec_layer, cfg.dec_layers)
        self.queries = nn.Parameter(torch.randn(cfg.chunk, d) * 0.02)
        self.head = nn.Linear(d, 6 + 2)  # pose (6), gripper logit, terminal logit
        # CVAE posterior q(z | actions, gripper, history, language)
        self.vae_cls = nn.Parameter(torch.randn(1, d) * 0.02)
        self.vae_action_proj = nn.Linear(7, d)
        self.vae_pos = nn.Parameter(torch.randn(1 + 1 + cfg.history + cfg.chunk, d) * 0.02)
        self.vae_encoder = _encoder(cfg, cfg.vae_enc_layers)
        self.vae_head = nn.Linear(d, 2 * cfg.latent_dim)
        self.log_vars = nn.Parameter(torch.zeros(len(LOSS_TERMS)))  # Kendall homoscedastic weights
        self.action_norm = Normalizer(6)
        self.history_norm = Normalizer(6)

    # ------------------------------------------------------------------ network
    def posterior(self, actions_n: Tensor, gripper: Tensor, history_n: Tensor, text: Tensor) -> tuple[Tensor, Tensor]:
        """mu, logvar (B, Z) from normalised actions (B,k,6), gripper (B,k), history (B,h,6), text (B,D)."""
        B = actions_n.shape[0]
        tokens = torch.cat([
            self.vae_cls.expand(B, -1, -1),
            self.lang_proj(text).unsqueeze(1),
            self.hist_proj(history_n),
            self.vae_action_proj(torch.cat([actions_n, gripper.unsqueeze(-1)], dim=-1)),
        ], dim=1) + self.vae_pos
        mu, logvar = self.vae_head(self.vae_encoder(tokens)[:, 0]).chunk(2, dim=-1)
        return mu, logvar.clamp(-10.0, 10.0)

    def forward(self, points_ee: Tensor, history: Tensor, text: Tensor,
                actions: Tensor | None = None, gripper: Tensor | None = None) -> BCOutput:
        """Raw (unnormalised) history/actions in; `actions`+`gripper` given = training (posterior z)."""
        B = points_ee.shape[0]
        history_n = self.history_norm.normalize(history)
        mu = logvar = None
        if actions is not None and gripper is not None:
            mu, logvar = self.posterior(self.action_norm.normalize(actions), gripper, history_n, text)
            z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if self.training else mu
        else:
            z = torch.zeros(B, self.config.latent_dim, device=points_ee.device, dtype=points_ee.dtype)
        feats = self.backbone(points_ee)
        tokens = self.token_proj(self.film_tokens(feats.tokens, text)) + self.token_pos(feats.token_xyz)
        glob = self.global_proj(self.film_global(feats.global_feat, text))
        te = self.type_embed
        memory = torch.cat([
            (self.latent_proj(z) + te[0]).unsqueeze(1),
            (self.lang_proj(text) + te[1]).unsqueeze(1),
            (glob + te[2]).unsqueeze(1),
            self.hist_proj(history_n) + self.hist_pos + te[3],
            tokens + te[4],
        ], dim=1)
        memory = self.encoder(memory)
        out = self.head(self.decoder(self.queries.expand(B, -1, -1), memory))
        return BCOutput(out[..., :6], out[..., 6], out[..., 7], mu, logvar)

    # ------------------------------------------------------------------ loss / inference
    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Total loss and its unweighted terms (translation/rotation L1 in normalised units, BCEs, KL)."""
        out = self(batch["points"], batch["history"], batch["text"], batch["actions"], batch["gripper"])
        target = self.action_norm.normalize(batch["actions"])
        terms = torch.stack([
            F.l1_loss(out.pose[..., :3], target[..., :3]),
            F.l1_loss(out.pose[..., 3:], target[..., 3:]),
            F.binary_cross_entropy_with_logits(out.gripper_logit, batch["gripper"]),
            F.binary_cross_entropy_with_logits(out.terminal_logit, batch["terminal"]),
        ])
        kl = (-0.5 * (1 + out.logvar - out.mu.pow(2) - out.logvar.exp()).sum(-1)).mean()
        total = (torch.exp(-self.log_vars) * terms + self.log_vars).sum() + self.config.kl_weight * kl
        logs = {name: float(v) for name, v in zip(LOSS_TERMS, terms.detach())}
        logs["kl"] = float(kl.detach())
        logs["total"] = float(total.detach())
        return total, logs

    @torch.no_grad()
    def predict(self, points_ee: Tensor, history: Tensor, text: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Prior z = 0: relative poses (B,k,6) [m, angle-axis rad], gripper prob (B,k), terminal prob (B,k)."""
        out = self(points_ee, history, text)
        return self.action_norm.unnormalize(out.pose), torch.sigmoid(out.gripper_logit), torch.sigmoid(out.terminal_logit)
