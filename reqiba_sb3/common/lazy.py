"""Lazy package attributes: names imported from their module on first access (PEP 562).

Used so that ``import reqiba_sb3`` (which registers the env) does not import torch, and the
offline-training packages do not import their heavy modules until used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_getattr(package: str, table: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``table[name]`` (a module path) and returns its ``name``.

    :param package: the package's name, for the error message.
    :param table: attribute name -> module that defines it.
    """

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    return __getattr__
