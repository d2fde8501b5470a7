"""Typed recipe configs: dataclasses hold the defaults, Hydra + OmegaConf compose them.

Every recipe has a primary YAML ``recipes/configs/<name>.yaml`` whose defaults list starts with
the dataclass schema (registered in Hydra's ``ConfigStore`` as ``<name>_schema`` by
:func:`register_schema`), then the recipe's config groups (``env=``, ``preset=``, ``budget=``,
YAML files under ``recipes/configs/<name>/<group>/``). Overrides are TorchRL's
``section.key=value``.

- :func:`compose_config` builds the dataclass from overrides (tests, the CLI's early check);
- :func:`run_cli` is a recipe's entry point: it checks every override and the whole config
  *before* anything is built (a mistake is one line on stderr and exit status 2, no traceback),
  then hands over to ``hydra.main`` for ``--help``, ``--cfg job`` and ``-m`` (multirun: the
  joblib launcher, one process per job, each job in ``<run dir>/<overrides>``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

ConfigT = TypeVar("ConfigT")
HYDRA_FLAGS = ("--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "--shell-completion")
MULTIRUN_FLAGS = ("-m", "--multirun")


class ConfigError(ValueError):
    """A user's configuration mistake; the CLI prints it as one line."""


def check_finite(cfg: Any, prefix: str = "") -> None:
    """``ConfigError`` naming the first number of ``cfg`` (nested dataclasses included) that
    is NaN or infinite: such values pass range checks like ``lr <= 0`` and fail much later."""
    for item in dataclasses.fields(cfg):
        value = getattr(cfg, item.name)
        if dataclasses.is_dataclass(value):
            check_finite(value, f"{prefix}{item.name}.")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{prefix}{item.name} must be a finite number, got {value}")


# every seed a run derives (seed + env steps, seed + 10_000 + j, ...) stays below numpy's
# 2**32 limit and torch's int64 with room to spare
MAX_SEED = 2**31 - 1


def check_seed(value: int, name: str = "seed") -> None:
    """``ConfigError`` unless ``value`` is a seed every RNG takes: an int in [0, MAX_SEED]."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{name} must be an int in [0, 2**31 - 1 = {MAX_SEED}], got {value!r}")


def check_threads(value: int, name: str = "threads") -> None:
    """``ConfigError`` unless ``value`` is between 1 and this machine's logical cores (more
    threads than cores only slow torch down: it is a typo, not a setting)."""
    import os

    cores = os.cpu_count() or 1
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= cores:
        raise ConfigError(
            f"{name} must be an int in [1, {cores}] (this machine's cores), got {value!r}"
        )


def check_output_path(
    path: str | Path, name: str, kind: str = "directory", folders: Sequence[str] = ()
) -> None:
    """``ConfigError`` unless ``path`` can be written as a ``kind`` ("directory" or "file"):
    it (or, if it does not exist yet, its nearest existing parent) must be a writable folder
    for a directory, and a file for a file; no parent may be a file. ``folders``: subfolders
    of a directory written later (``tb``), each a writable folder where it exists."""
    path = Path(path)
    if path.exists():
        if kind == "directory" and not path.is_dir():
            raise ConfigError(f"{name}={path} is a file, not a directory: pick another {name}")
        if kind == "file" and path.is_dir():
            raise ConfigError(f"{name}={path} is a directory, not a file: name the file to write")
        folder = path if kind == "directory" else path.parent
    else:
        folder = path.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise ConfigError(f"{name}={path}: {folder} is a file, not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{name}={path}: {folder} is not writable: pick a writable {name}")
    for sub in folders:
        target = path / sub
        if target.exists() and not (target.is_dir() and os.access(target, os.W_OK | os.X_OK)):
            raise ConfigError(
                f"{name}={path}: its {sub}/ is not a writable folder: make it writable or pick "
                f"another {name}"
            )


def keep_earlier(path: str | Path) -> None:
    """:func:`keep_aside` ``path`` before an output replaces it, saying so on stderr."""
    kept = keep_aside(path)
    if kept is not None:
        print(f"{path} held earlier results: kept as {kept.name}", file=sys.stderr)


def keep_aside(path: str | Path) -> Path | None:
    """Rename ``path`` (a file holding results) to the first free ``<stem>.previous<ext>``,
    ``<stem>.previous-1<ext>``, ... beside it, so nothing earlier is lost; the new name, or
    ``None`` when ``path`` does not exist."""
    path = Path(path)
    if not path.exists():
        return None
    index, target = 0, path.with_name(f"{path.stem}.previous{path.suffix}")
    while target.exists():
        index += 1
        target = path.with_name(f"{path.stem}.previous-{index}{path.suffix}")
    path.replace(target)
    return target


# ---------------------------------------------------------------- dataclass <-> dict
def config_to_dict(config: Any) -> dict:
    """The resolved config as a plain dict (for JSON and logging)."""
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
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = set(data) - set(names)
    if unknown:
        raise KeyError(f"unknown config keys {sorted(unknown)} for {cls.__name__}; valid: {names}")
    kwargs = {}
    for name, value in data.items():
        kind = hints[name]
        if dataclasses.is_dataclass(kind):
            value = config_from_dict(kind, value)
        elif _sequence_type(kind) is not None:
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def _sequence_type(kind: Any) -> type | None:
    """``tuple`` / ``list`` for a (possibly Optional) sequence annotation, else None."""
    options = [a for a in typing.get_args(kind) if a is not type(None)]
    if typing.get_origin(kind) in (typing.Union, types.UnionType) and len(options) == 1:
        kind = options[0]
    origin = typing.get_origin(kind)
    return origin if origin in (tuple, list) else None


def field_type(cls: type, path: Sequence[str]) -> Any:
    """The annotation of ``a.b.c`` in dataclass ``cls``; ``ConfigError`` listing valid keys."""
    node: Any = cls
    for depth, part in enumerate(path):
        full = ".".join(path)
        if not dataclasses.is_dataclass(node):
            parent = ".".join(path[:depth])
            raise ConfigError(f"unknown config key {full!r}: {parent!r} has no sub-keys")
        hints = typing.get_type_hints(node)
        if part not in hints:
            where = ".".join(path[:depth]) or "the top level"
            valid = [f.name for f in dataclasses.fields(node)]
            raise ConfigError(f"unknown config key {full!r}; valid keys in {where}: {valid}")
        node = hints[part]
    return node


def dotlist_overrides(cls: type, entries: Sequence[str], name: str) -> dict:
    """``["a.b=1", "c=x"]`` checked against dataclass ``cls`` -> ``{"a": {"b": 1}, "c": "x"}``
    (values typed as YAML, as on the command line); ``ConfigError`` naming ``name`` and the
    entry on a malformed entry, an unknown key or a value of the wrong type."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    for entry in entries:
        key, sep, _ = str(entry).partition("=")
        if not sep or not key.strip():
            raise ConfigError(
                f"{name}: {entry!r} is not key=value (e.g. {name}=[cem.keep_elites=0])"
            )
        try:
            field_type(cls, key.strip().split("."))
        except ConfigError as error:
            raise ConfigError(f"{name}: {error}") from None
    try:
        given = OmegaConf.from_dotlist([str(e) for e in entries])
        OmegaConf.merge(writable_schema(cls), given)  # type-checks every value
    except OmegaConfBaseException as error:
        raise ConfigError(f"{name}: {_format_omegaconf_error(error)}") from None
    return OmegaConf.to_container(given)


def log_config(
    logger: Any,
    cfg: object,
    recipe: str,
    metrics: tuple[str, ...],
    params: dict[str, int | float | str | bool] | None = None,
    first: Sequence[str] = (),
) -> None:
    """The resolved config as a YAML text summary and hparams tied to ``metrics`` (scalar tags
    the same run writes), so settings and returns sit side by side in TensorBoard.

    ``params``: the hparams to log (default: ``recipe`` and every key of the config);
    ``first``: those the HPARAMS page shows as its first columns (:func:`log_hparams`)."""
    if params is None:
        params = {"recipe": recipe, **config_to_hparams(cfg)}
    log_hparams(logger, params, metrics, first=first)
    logger.experiment.add_text("config", config_markdown(cfg, recipe), 0)


def config_markdown(cfg: object, recipe: str) -> str:
    """The resolved config as a YAML block headed by the recipe's name (a text summary)."""
    from omegaconf import OmegaConf

    text = OmegaConf.to_yaml(OmegaConf.create(config_to_dict(cfg)))
    return f"```yaml\n# {recipe}\n{text}```"


# TensorBoard's HPARAMS page shows this many hparams when it opens (the others are listed,
# unticked): those marked "differs" first, then the rest, each group by name
HPARAMS_SHOWN = 5


def log_hparams(
    logger: Any,
    params: dict[str, int | float | str | bool],
    metrics: tuple[str, ...],
    columns: dict[str, int | float | str | bool] | None = None,
    first: Sequence[str] = (),
) -> None:
    """One TensorBoard run's hparams ``params``, with ``metrics``: the scalar tags it writes.

    TensorBoard's HPARAMS dashboard takes its columns (hparam names and metrics) from the
    first run it finds, for the whole logdir. Runs of one recipe whose hparams differ (the
    toy recipe's methods) pass the same ``columns``: every hparam name any of them logs, with
    a value of its type, so whichever run is found first lists them all.

    ``first`` (at most :data:`HPARAMS_SHOWN` names) are the columns the page shows when it
    opens (TensorBoard shows the first five hparams, those flagged ``differs`` before the
    others, each group sorted by name); booleans are logged as booleans (``torch``'s
    ``hparams`` would write ``True`` as the number 1.0)."""
    from torch.utils.tensorboard.summary import hparams

    if len(first) > HPARAMS_SHOWN:
        raise ValueError(f"first: at most {HPARAMS_SHOWN} hparams are shown, got {list(first)}")
    missing = [name for name in first if name not in {**(columns or {}), **params}]
    if missing:
        raise KeyError(f"first: {missing} are not among the hparams {sorted(params)}")
    metric_dict = {metric: float("nan") for metric in metrics}
    experiment, start, end = hparams(params, metric_dict)
    if columns is not None:
        experiment = hparams({**columns, **params}, metric_dict)[0]
    booleans = {k for k, v in {**(columns or {}), **params}.items() if isinstance(v, bool)}
    _edit_hparams(experiment, lambda data: _mark_columns(data.experiment, booleans, first))
    _edit_hparams(start, lambda data: _set_booleans(data.session_start_info, params))
    for summary in (experiment, start, end):
        logger.experiment.file_writer.add_summary(summary)


def _edit_hparams(summary: Any, edit: Callable[[Any], None]) -> None:
    """Apply ``edit`` to the ``HParamsPluginData`` inside an hparams ``Summary``."""
    from tensorboard.plugins.hparams import plugin_data_pb2

    value = summary.value[0]
    data = plugin_data_pb2.HParamsPluginData.FromString(value.metadata.plugin_data.content)
    edit(data)
    value.metadata.plugin_data.content = data.SerializeToString()


def _mark_columns(experiment: Any, booleans: set[str], first: Sequence[str]) -> None:
    """Booleans typed as such (true / false), ``first`` flagged to be shown first."""
    from google.protobuf import struct_pb2
    from tensorboard.plugins.hparams import api_pb2

    for info in experiment.hparam_infos:
        if info.name in booleans:
            info.type = api_pb2.DATA_TYPE_BOOL
            info.domain_discrete.CopyFrom(
                struct_pb2.ListValue(values=[struct_pb2.Value(bool_value=b) for b in (False, True)])
            )
        info.differs = info.name in first


def _set_booleans(start: Any, params: dict) -> None:
    for name, value in params.items():
        if isinstance(value, bool):
            start.hparams[name].bool_value = value


# ---------------------------------------------------------------- Hydra schema
def writable_schema(cls: type) -> Any:
    """``OmegaConf.structured(cls)`` with the read-only flags of frozen fields / tuples cleared.

    Frozen dataclasses and tuple fields become read-only nodes, which presets and overrides
    could not merge into; the types and the struct flag (unknown keys fail) stay.
    """
    from omegaconf import DictConfig, ListConfig, OmegaConf

    def clear(node: Any) -> None:
        OmegaConf.set_readonly(node, None)  # None: no flag of its own (inherit, i.e. writable)
        if isinstance(node, DictConfig):
            for key in node:
                if OmegaConf.is_missing(node, key):
                    continue
                child = node[key]  # a container child is returned as the node itself
                if isinstance(child, (DictConfig, ListConfig)):
                    clear(child)

    schema = OmegaConf.structured(cls)
    clear(schema)
    return schema


def register_schema(name: str, cls: type) -> None:
    """Store ``cls`` as ``<name>_schema`` in Hydra's ConfigStore (the first default)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=f"{name}_schema", node=writable_schema(cls))


def config_groups(config_dir: Path) -> dict[str, list[str]]:
    """The recipe's config groups and their options (``<config_dir>/<group>/*.yaml``)."""
    return {
        group.name: sorted(p.stem for p in group.glob("*.yaml"))
        for group in sorted(Path(config_dir).iterdir())
        if group.is_dir()
    }


def _search_path(config_dir: Path) -> list[str]:
    """``hydra.searchpath`` override adding ``<config_dir>/../common`` (configs recipes share)."""
    common = Path(config_dir).resolve().parent / "common"
    return [f"hydra.searchpath=[file://{common}]"] if common.is_dir() else []


# ---------------------------------------------------------------- overrides
_DOTLIST_FIELDS: dict[type, dict[str, type]] = {}


def register_dotlist_field(cls: type, name: str, schema: type) -> None:
    """``cls.name`` (a tuple of ``"key=value"`` strings) holds overrides of dataclass
    ``schema``: on the command line ``name.a.b=1`` adds ``"a.b=1"`` to it."""
    _DOTLIST_FIELDS.setdefault(cls, {})[name] = schema


def _dotlist_field(cls: type, key: str) -> str | None:
    head = key.split(".", 1)[0]
    for klass in cls.__mro__:
        if head in _DOTLIST_FIELDS.get(klass, {}) and "." in key:
            return head
    return None


def _parse(overrides: Sequence[str]) -> list:
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except OverrideParseException as error:
        first = str(error).strip().splitlines()[0]
        raise ConfigError(f"cannot parse the overrides: {first}") from None


def normalize_overrides(
    cls: type,
    overrides: Sequence[str],
    groups: dict[str, list[str]],
    multirun: bool,
    recipe: str = "",
) -> list[str]:
    """Check ``overrides`` of ``recipe`` against the schema and groups; returns them in Hydra's
    syntax.

    Refuses (``ConfigError``, one line): a key given twice, an unknown key (listing the valid
    ones), an unknown group option (listing the options), a key or option that moved (naming
    where it went: :func:`boots_trl.compat.moved_override`). The spellings from before the
    Hydra configs still work (:mod:`boots_trl.compat`): ``horizons=1,2,4`` outside multirun is
    ``horizons=[1,2,4]`` (in multirun ``a,b`` is a sweep, as in Hydra), ``env=HalfCheetah`` is
    ``env=halfcheetah``. Keys below a dotlist field (:func:`register_dotlist_field`:
    ``planner.cem.keep_elites=0``) are gathered into it.
    """
    from boots_trl.compat import group_option, moved_override, sequence_override

    out, seen = [], {}
    dotlists: dict[str, list[str]] = {}
    for text, override in zip(overrides, _parse(overrides), strict=True):
        key = override.key_or_group.removeprefix("+").removeprefix("~")
        if key.startswith("hydra.") or key == "hydra":
            out.append(text)
            continue
        section = _dotlist_field(cls, key)
        if section is not None:  # planner.cem.keep_elites=0 -> planner=['cem.keep_elites=0']
            if section in seen:
                raise ConfigError(f"{section!r} given as a list and by key; give one form")
            if key in seen:
                raise ConfigError(f"{key!r} given twice ({seen[key]!r} and {text!r}); give it once")
            seen[key] = text
            dotlists.setdefault(section, []).append(
                f"{key.split('.', 1)[1]}={text.split('=', 1)[1]}"
            )
            continue
        if key in seen:
            raise ConfigError(f"{key!r} given twice ({seen[key]!r} and {text!r}); give it once")
        if key in dotlists:
            raise ConfigError(f"{key!r} given as a list and by key; give one form")
        seen[key] = text
        if key in groups:
            values = override.value()
            choices = [str(v) for v in (values.list if override.is_sweep_override() else [values])]
            choices = [group_option(c, groups[key]) for c in choices]
            for choice in choices:
                moved = moved_override(recipe, key, choice)
                if moved is not None:
                    raise ConfigError(moved)
            bad = [c for c in choices if c not in groups[key]]
            if bad:
                raise ConfigError(f"{key} must be one of {groups[key]}, got {bad[0]!r}")
            out.append(f"{key}={','.join(choices)}")
            continue
        moved = moved_override(recipe, key)
        if moved is not None:
            raise ConfigError(moved)
        kind = field_type(cls, key.split("."))
        value_text = text.split("=", 1)[1] if "=" in text else ""
        if _sequence_type(kind) is not None:
            bracketed = sequence_override(key, value_text, multirun)
            if bracketed is not None:
                out.append(bracketed)
                continue
        if override.is_sweep_override() and not multirun:
            raise ConfigError(f"{text!r} is a sweep; run with -m (multirun) or give one value")
        out.append(text)
    for section, entries in dotlists.items():
        quoted = ",".join("'" + e.replace("\\", "\\\\").replace("'", "\\'") + "'" for e in entries)
        out.append(f"{section}=[{quoted}]")
    return out


def _format_omegaconf_error(error: Exception) -> str:
    """One line from an OmegaConf / Hydra composition error."""
    cause = error
    while getattr(cause, "__cause__", None) is not None and not hasattr(cause, "full_key"):
        cause = cause.__cause__
    message = str(cause).strip().splitlines()[0] if str(cause).strip() else type(cause).__name__
    key = getattr(cause, "full_key", None)
    return f"{key}: {message}" if key else message


def compose_config(
    cls: type[ConfigT], name: str, config_dir: str | Path, overrides: Sequence[str] = ()
) -> ConfigT:
    """The dataclass ``cls`` from ``<config_dir>/<name>.yaml`` and ``overrides`` (no validation
    beyond types; call the recipe's ``validate``). Errors: ``ConfigError``, one line."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    config_dir = Path(config_dir).resolve()
    overrides = normalize_overrides(cls, overrides, config_groups(config_dir), False, name)
    register_schema(name, cls)
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(str(config_dir), version_base=None, job_name=name):
            composed = compose(config_name=name, overrides=[*overrides, *_search_path(config_dir)])
        data = OmegaConf.to_container(composed, resolve=True)
    except (HydraException, OmegaConfBaseException) as error:
        raise ConfigError(_format_omegaconf_error(error)) from None
    data.pop("hydra", None)
    return config_from_dict(cls, data)


# ---------------------------------------------------------------- the entry point
def _message(error: Exception) -> str:
    """The text of an error (a ``KeyError``'s without the quotes ``str`` adds)."""
    return str(error.args[0]) if isinstance(error, KeyError) and error.args else str(error)


def fail(message: str, code: int = 2) -> typing.NoReturn:
    """Print ``error: message`` on stderr and exit (the CLI's answer to a user's mistake)."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


def report_to_stderr(message: str) -> None:
    """A note for the user (resume point, damage, clean-up) on stderr, with the errors and the
    progress bar (``tqdm.write`` keeps a running bar intact)."""
    from tqdm import tqdm

    tqdm.write(message, file=sys.stderr)


def placeholders(template: str) -> set[str]:
    """The ``{names}`` in a directory template (none in a plain path or a malformed one,
    which the recipe's check reports)."""
    import string

    try:
        return {name for _, name, _, _ in string.Formatter().parse(template) if name}
    except ValueError:
        return set()


def _sweep_dir(cls: type, dir_key: str, overrides: Sequence[str]) -> str:
    """Where a multirun writes Hydra's ``multirun.yaml``: the output directory (``${dir}``),
    or, when it is a template, its folders above the first ``{placeholder}``."""
    given = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0] == dir_key]
    template = given[0].strip("'\"") if given else str(getattr(cls(), dir_key, ""))
    if not placeholders(template):
        return f"${{{dir_key}}}"
    parts = Path(template).parts
    fixed = parts[: next(i for i, part in enumerate(parts) if placeholders(part))]
    return str(Path(*fixed)) if fixed else "."


def run_cli(
    name: str,
    cls: type[ConfigT],
    validate: Callable[[ConfigT], ConfigT],
    main: Callable[[ConfigT], Any],
    config_dir: str | Path,
    *,
    dir_key: str = "run_dir",
    argv: Sequence[str] | None = None,
) -> None:
    """Run a recipe from the command line: check, then ``hydra.main`` (help, cfg, multirun).

    ``dir_key`` names the field holding the output directory; in multirun each job writes
    below ``<dir>/<its overrides>`` (e.g. ``outputs/sac_boots/seed=1``).
    """
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    argv = list(sys.argv[1:] if argv is None else argv)
    flags = [a for a in argv if a.startswith("-")]
    overrides = [a for a in argv if not a.startswith("-") and a not in ("job", "hydra", "all")]
    config_dir = Path(config_dir).resolve()
    register_schema(name, cls)
    multirun = any(f in MULTIRUN_FLAGS for f in flags)
    helping = any(f.split("=")[0] in HYDRA_FLAGS and f != "--cfg" and f != "-c" for f in flags)
    try:
        overrides = normalize_overrides(cls, overrides, config_groups(config_dir), multirun, name)
        if not (multirun or helping):  # a sweep is checked job by job, before each builds
            validate(compose_config(cls, name, config_dir, overrides))
    except (ValueError, KeyError, TypeError, FileNotFoundError) as error:
        fail(_message(error))
    rest = [a for a in argv if a.startswith("-") or a in ("job", "hydra", "all")]
    swept = {o.key_or_group for o in _parse(overrides) if o.is_sweep_override()}

    def task(composed: Any) -> Any:
        data = OmegaConf.to_container(composed, resolve=True)
        data.pop("hydra", None)
        cfg = config_from_dict(cls, data)
        hydra_cfg = HydraConfig.get()
        directory = str(getattr(cfg, dir_key))
        # <dir>/<the swept keys' values>, e.g. seed=1, unless the directory's {placeholders}
        # name every swept key (outputs/{env}__{recipe}__s{seed} with -m seed=0,1)
        if hydra_cfg.mode == RunMode.MULTIRUN and not swept <= placeholders(directory):
            job = [o for o in hydra_cfg.overrides.task if o.split("=", 1)[0] in swept]
            subdir = ",".join(job) or str(hydra_cfg.job.num)
            cfg = dataclasses.replace(cfg, **{dir_key: str(Path(directory) / subdir)})
        try:
            cfg = validate(cfg)
        except (ValueError, KeyError, TypeError, FileNotFoundError) as error:
            fail(_message(error))
        try:
            return main(cfg)
        except ConfigError as error:  # e.g. a run directory in use or holding another run
            fail(_message(error))

    sweep_dir = [f"hydra.sweep.dir={_sweep_dir(cls, dir_key, overrides)}"] if multirun else []
    sys.argv = [sys.argv[0], *rest, *overrides, *_search_path(config_dir), *sweep_dir]
    os.environ.setdefault("HYDRA_FULL_ERROR", "0")
    hydra.main(config_path=str(config_dir), config_name=name, version_base=None)(task)()
