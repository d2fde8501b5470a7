"""Lazy package exports (PEP 562): a package's names load their module on first use, so
importing a torch-free submodule (a config) does not import torch through the package."""

from __future__ import annotations

import importlib
from collections.abc import Callable

from boots_trl.compat import removed_name


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package``: ``exports`` maps a name to the submodule
    defining it (a name equal to its submodule's is the submodule itself); a name the package
    no longer has says what replaced it (:func:`boots_trl.compat.removed_name`)."""

    def __getattr__(name: str) -> object:
        replacement = removed_name(package, name)
        if replacement is not None:
            raise AttributeError(f"{package}.{name} is gone: use {replacement}")
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(f"{package}.{exports[name]}")
        return module if name == exports[name] else getattr(module, name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
