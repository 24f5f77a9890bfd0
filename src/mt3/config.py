"""Helpers shared by the config dataclasses: numpy values in, plain JSON-serialisable values kept."""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def to_plain(value: Any) -> Any:
    """numpy scalars -> Python numbers, arrays -> tuples (nested), inside tuples, lists and dicts too."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return to_plain(tuple(value.tolist()))
    if isinstance(value, (tuple, list)):
        return type(value)(to_plain(v) for v in value)
    if isinstance(value, dict):
        return {k: to_plain(v) for k, v in value.items()}
    return value


def json_default(value: Any) -> Any:
    """`json.dumps(..., default=json_default)`: numpy arrays and scalars as plain lists and numbers."""
    if isinstance(value, (np.ndarray, np.generic)):
        return to_plain(value)
    raise TypeError(f"cannot serialise {type(value).__name__} as JSON")


def plain_fields(config: Any) -> None:
    """Replace numpy values in a dataclass's fields by plain ones (frozen dataclasses too), so a config
    built from numpy scalars serialises to JSON like one built from Python numbers."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        plain = to_plain(value)
        if plain is not value:
            object.__setattr__(config, f.name, plain)
