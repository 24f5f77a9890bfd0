"""Text-conditioned segmentation network: RGB-D image + noun embedding -> per-pixel object logits.

A small U-Net. The encoder's four stages (stride 2, 4, 8, 16) are modulated by the noun's sentence
embedding (FiLM: per-channel scale and shift from a linear map of the 384-d MiniLM vector), so one
network segments any object noun it was trained on; the decoder climbs back to stride 2 with skip
connections. Inputs are (B, 5, H, W): RGB in [0, 1], depth relative to the image's median valid
depth (m), and the depth-valid flag; H and W divisible by 16. Output: (B, H/2, W/2) logits.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mt3.config import plain_fields
from mt3.errors import ModelError
from mt3.perception.models.checkpoint import SavableModel

IN_CHANNELS = 5


@dataclass
class SegmenterConfig:
    """``widths``: channels of the four encoder stages; ``text_dim``: the noun embedding's size;
    ``width`` x ``height``: the working resolution frames are resized to (divisible by 16)."""

    widths: tuple[int, int, int, int] = (16, 32, 64, 128)
    text_dim: int = 384
    width: int = 256
    height: int = 192

    def __post_init__(self) -> None:
        plain_fields(self)
        self.widths = tuple(int(w) for w in self.widths)  # type: ignore[assignment]
        if len(self.widths) != 4 or min(self.widths) < 1 or self.text_dim < 1:
            raise ModelError(f"SegmenterConfig: four positive widths and text_dim >= 1 needed, got {self.widths}")
        if self.width % 16 or self.height % 16:
            raise ModelError(f"SegmenterConfig: width and height must be divisible by 16, got {self.width}x{self.height}")


def _block(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
                         nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class SegmenterNet(SavableModel):
    """forward(images (B, 5, H, W), text (B, text_dim)) -> logits (B, H/2, W/2)."""

    kind = "segmenter"
    config_cls = SegmenterConfig

    def __init__(self, config: SegmenterConfig | None = None):
        super().__init__()
        self.config = config or SegmenterConfig()
        w = self.config.widths
        ins = (IN_CHANNELS, *w[:-1])
        self.down = nn.ModuleList(_block(i, o, 2) for i, o in zip(ins, w))
        self.film = nn.ModuleList(nn.Linear(self.config.text_dim, 2 * c) for c in w)
        self.up = nn.ModuleList(_block(w[k + 1] + w[k], w[k], 1) for k in range(3))
        self.head = nn.Conv2d(w[0], 1, 1)
        for film in self.film:  # start as the identity modulation
            nn.init.zeros_(film.weight)
            nn.init.zeros_(film.bias)

    def forward(self, images: Tensor, text: Tensor) -> Tensor:
        skips, x = [], images
        for down, film in zip(self.down, self.film):
            x = down(x)
            gamma, beta = film(text).chunk(2, dim=1)
            x = x * (1 + gamma[:, :, None, None]) + beta[:, :, None, None]
            skips.append(x)
        for k in (2, 1, 0):
            x = F.interpolate(x, size=skips[k].shape[-2:], mode="bilinear", align_corners=False)
            x = self.up[k](torch.cat([x, skips[k]], dim=1))
        return self.head(x)[:, 0]


def noun_text(name: str) -> str:
    """The text a category noun is embedded as: "toggle_switch" -> "toggle switch"."""
    return " ".join(str(name).replace("_", " ").lower().split())


def resized_frame(rgb: Tensor, depth: Tensor, height: int, width: int) -> tuple[Tensor, Tensor]:
    """A frame at the network's size, as every view is made, in training and at inference: rgb (B, H, W, 3)
    uint8 area-resized and rounded -> (B, height, width, 3) uint8; depth (B, H, W) metres nearest-resized
    (no depth blended across an edge) -> (B, height, width) float32."""
    rgb_small = F.interpolate(rgb.permute(0, 3, 1, 2).float(), size=(height, width), mode="area")
    return rgb_small.round().to(torch.uint8).permute(0, 2, 3, 1), nearest_resized(depth, height, width)


def nearest_resized(image: Tensor, height: int, width: int) -> Tensor:
    """A single-channel image (B, H, W) (depth, labels) nearest-resized to (B, height, width) float32."""
    return F.interpolate(image.float()[:, None], size=(height, width), mode="nearest")[:, 0]


def image_tensor(rgb: Tensor, depth: Tensor) -> Tensor:
    """(B, 5, H, W) network input from rgb (B, H, W, 3) uint8 and depth (B, H, W) float metres (0 = invalid)."""
    depth = depth.float()
    valid = depth > 0
    filled = torch.where(valid, depth, torch.nan)
    median = torch.nanmedian(filled.flatten(1), dim=1).values.nan_to_num(1.0)
    rel = torch.where(valid, depth - median[:, None, None], torch.zeros_like(depth)).clamp(-1.0, 1.0)
    return torch.cat([rgb.permute(0, 3, 1, 2).float() / 255.0, rel[:, None], valid[:, None].float()], dim=1)


def mask_loss(logits: Tensor, target: Tensor) -> Tensor:
    """Binary cross-entropy plus soft Dice (per image, empty targets count through the BCE only)."""
    bce = F.binary_cross_entropy_with_logits(logits, target)
    prob = torch.sigmoid(logits).flatten(1)
    t = target.flatten(1)
    has = t.sum(1) > 0
    dice = 1 - (2 * (prob * t).sum(1) + 1) / (prob.sum(1) + t.sum(1) + 1)
    return bce + (dice[has].mean() if has.any() else logits.sum() * 0)
