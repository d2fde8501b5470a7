"""Typed recipe configs: dataclasses hold the defaults, ``section.key=value`` overrides them."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import typing
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

ConfigT = TypeVar("ConfigT")


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _coerce(text: str, kind: Any, key: str) -> Any:
    """Parse ``text`` as ``kind`` (bool, int, float, str, or an Optional of those)."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        options = [a for a in typing.get_args(kind) if a is not type(None)]
        if text.lower() in ("none", "null"):
            return None
        kind = options[0]
    if kind is bool:
        lowered = text.lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{key} expects a bool (true/false), got {text!r}")
    if kind in (int, float, str):
        try:
            return kind(text)
        except ValueError:
            raise ValueError(f"{key} expects {kind.__name__}, got {text!r}") from None
    if typing.get_origin(kind) in (tuple, list):
        (item,) = set(typing.get_args(kind)) - {Ellipsis}
        values = [_coerce(part, item, key) for part in text.strip("[]()").split(",") if part]
        return typing.get_origin(kind)(values)
    raise TypeError(f"cannot override {key} of type {kind} from the command line")


def apply_overrides(config: ConfigT, overrides: Sequence[str]) -> ConfigT:
    """Return a copy of the dataclass ``config`` with ``key=value`` / ``section.key=value`` applied.

    Unknown keys raise ``KeyError`` listing the valid ones.
    """
    for override in overrides:
        if "=" not in override:
            raise ValueError(f"overrides look like key=value, got {override!r}")
        path, text = override.split("=", 1)
        config = _set_path(config, path.split("."), text, path)
    return config


def _set_path(node: Any, parts: list[str], text: str, full: str) -> Any:
    names = [f.name for f in dataclasses.fields(node)]
    if parts[0] not in names:
        raise KeyError(f"unknown config key {full!r}; valid keys here: {names}")
    current = getattr(node, parts[0])
    if len(parts) > 1:
        if not dataclasses.is_dataclass(current):
            raise KeyError(f"{full!r}: {parts[0]!r} has no sub-keys")
        value = _set_path(current, parts[1:], text, full)
    else:
        if dataclasses.is_dataclass(current):
            raise KeyError(
                f"{full!r} is a section; set one of its keys: "
                f"{[f.name for f in dataclasses.fields(current)]}"
            )
        value = _coerce(text, _field_types(type(node))[parts[0]], full)
    return dataclasses.replace(node, **{parts[0]: value})


def config_to_dict(config: Any) -> dict:
    """The resolved config as a plain dict (for logging)."""
    return dataclasses.asdict(config)


def config_to_hparams(config: Any) -> dict[str, int | float | str | bool]:
    """Flat ``section.key -> scalar`` view for TensorBoard hparams (sequences become strings)."""
    flat: dict[str, int | float | str | bool] = {}

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                visit(f"{prefix}.{key}" if prefix else key, item)
        elif isinstance(value, (bool, int, float, str)):
            flat[prefix] = value
        else:
            flat[prefix] = str(value)

    visit("", config_to_dict(config))
    return flat


def config_from_dict(cls: type[ConfigT], data: dict) -> ConfigT:
    """Rebuild the dataclass ``cls`` from :func:`config_to_dict` output (missing keys: defaults).

    Unknown keys raise ``KeyError`` (a config written by a newer version, or a typo).
    """
    hints = _field_types(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise KeyError(f"unknown config keys {sorted(unknown)} for {cls.__name__}; valid: {names}")
    kwargs = {}
    for name, value in data.items():
        kind = hints[name]
        if dataclasses.is_dataclass(kind):
            value = config_from_dict(kind, value)
        elif typing.get_origin(kind) is tuple:
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def import_script(path: str | Path) -> ModuleType:
    """Import the script ``path`` (a recipe) as module ``recipes_<stem>``, once per process."""
    path = Path(path)
    name = f"recipes_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or not path.is_file():
        raise FileNotFoundError(f"no recipe script at {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
