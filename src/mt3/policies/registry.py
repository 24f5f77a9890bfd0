"""Explicit registry of the paper's methods: name -> "module:factory".

Every factory has the signature `factory(store, *, checkpoint=None, **options) -> Policy`.
Imports are lazy so that listing methods does not import torch.
"""
from __future__ import annotations

import importlib
from typing import Any

from mt3.errors import ConfigError

METHODS: dict[str, str] = {
    "mt3": "mt3.policies.mt3:make_mt3_policy",  # Ret-Ret
    "ret-bc": "mt3.policies.bc.policy:make_ret_bc",
    "bc-ret": "mt3.policies.bc.policy:make_bc_ret",
    "bc-bc": "mt3.policies.bc.policy:make_bc_bc",
    "mtact": "mt3.policies.bc.policy:make_mtact",  # MT-ACT+
}


def make_policy(method: str, store: Any, **options: Any):
    """Build the named method's policy over a DemoStore."""
    if method not in METHODS:
        raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    module_name, factory_name = METHODS[method].split(":")
    factory = getattr(importlib.import_module(module_name), factory_name)
    return factory(store, **options)
