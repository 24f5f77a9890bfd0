"""One-file model checkpoints: config JSON + state dict, loadable without network or pickle.

A checkpoint is a ``torch.save`` of a dict ``{"format", "version", "kind", "config", "state_dict",
"metadata"}`` whose config is plain JSON-compatible data, so ``torch.load(weights_only=True)`` reads it.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import torch
from torch import nn

from mt3.errors import ModelError

FORMAT = "mt3-model"
VERSION = 1

M = TypeVar("M", bound="SavableModel")


def to_jsonable(obj: Any) -> Any:
    """Dataclasses, tuples and numpy-like scalars to plain JSON types (dicts, lists, floats)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if hasattr(obj, "item") and callable(obj.item):
        return obj.item()
    return obj


def save_checkpoint(path: str | Path, kind: str, config: Any, state_dict: dict[str, torch.Tensor],
                    metadata: dict[str, Any] | None = None) -> Path:
    """Write one checkpoint file (parent folders are created). Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "kind": kind,
        "config": json.dumps(to_jsonable(config)),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in state_dict.items()},
        "metadata": json.dumps(to_jsonable(metadata or {})),
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path, kind: str | None = None) -> dict[str, Any]:
    """Read a checkpoint; ``config`` and ``metadata`` come back as dicts. Raises ModelError if the
    file is missing, not an mt3 checkpoint, of another version, or (if ``kind`` is given) another kind."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model checkpoint {path} does not exist; train one (mt3 train ...) or pass "
                         "the path of a shipped weight file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupt files
        raise ModelError(f"cannot read model checkpoint {path}: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ModelError(f"{path} is not an mt3 model checkpoint (no format={FORMAT!r} field)")
    if payload.get("version") != VERSION:
        raise ModelError(f"{path} has checkpoint version {payload.get('version')}, this mt3 reads "
                         f"version {VERSION}; retrain or upgrade mt3")
    if kind is not None and payload.get("kind") != kind:
        raise ModelError(f"{path} holds a {payload.get('kind')!r} model, expected {kind!r}")
    payload = dict(payload)
    payload["config"] = json.loads(payload["config"])
    payload["metadata"] = json.loads(payload["metadata"])
    return payload


class SavableModel(nn.Module):
    """Mixin for models with a config dataclass: ``save(path)`` / ``from_pretrained(path)``.

    Subclasses set ``kind`` (checkpoint tag) and ``config_cls`` and take the config as the only
    constructor argument (stored as ``self.config``)."""

    kind: ClassVar[str]
    config_cls: ClassVar[type]
    config: Any

    def save(self, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
        """Write config + weights to one file."""
        return save_checkpoint(path, self.kind, self.config, self.state_dict(), metadata)

    @classmethod
    def from_pretrained(cls: type[M], path: str | Path, device: str | torch.device = "cpu") -> M:
        """Load a model written by ``save``; returned in eval mode on ``device``."""
        payload = load_checkpoint(path, kind=cls.kind)
        config = config_from_dict(cls.config_cls, payload["config"])
        model = cls(config)
        try:
            model.load_state_dict(payload["state_dict"])
        except RuntimeError as exc:
            raise ModelError(f"{path}: weights do not match the {cls.kind} architecture: {exc}") from exc
        model.metadata = payload["metadata"]
        return model.to(device).eval()


def config_from_dict(config_cls: type, data: dict[str, Any]) -> Any:
    """Rebuild a (possibly nested) config dataclass from a JSON dict; unknown keys raise ModelError."""
    if not dataclasses.is_dataclass(config_cls):
        return data
    names = {f.name: f for f in dataclasses.fields(config_cls)}
    unknown = set(data) - set(names)
    if unknown:
        raise ModelError(f"unknown {config_cls.__name__} fields {sorted(unknown)}; the checkpoint was "
                         "written by another mt3 version")
    kwargs = {}
    for name, value in data.items():
        sub = _nested_config_type(names[name])
        kwargs[name] = config_from_dict(sub, value) if sub is not None and isinstance(value, dict) else value
    return config_cls(**kwargs)


def _nested_config_type(field: dataclasses.Field) -> type | None:
    """The dataclass type of a field whose default factory builds a dataclass (nested config)."""
    if field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
        if dataclasses.is_dataclass(value):
            return type(value)
    return None
