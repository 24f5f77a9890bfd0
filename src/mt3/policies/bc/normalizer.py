"""Per-dimension standardisation of action and history labels (stored with the model weights)."""
from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

# Floors on the std so near-constant dimensions (e.g. no rotation in a skill) are not blown up.
MIN_STD = np.array([1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2])


class Normalizer(nn.Module):
    """z = (x - mean) / std over the last dim (6: translation m, angle-axis rad). Buffers, so they
    travel in the state dict; `fit` sets them from data."""

    def __init__(self, dim: int = 6):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, values: np.ndarray) -> Normalizer:
        """values: (..., dim) samples."""
        flat = np.asarray(values, dtype=np.float64).reshape(-1, self.mean.shape[0])
        std = np.maximum(flat.std(axis=0), MIN_STD[: flat.shape[1]])
        self.mean.copy_(torch.as_tensor(flat.mean(axis=0), dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32))
        return self

    def normalize(self, x: Tensor) -> Tensor:
        return (x - self.mean) / self.std

    def unnormalize(self, z: Tensor) -> Tensor:
        return z * self.std + self.mean
