"""Evaluation bundles: what evaluating a trained agent needs, as tensors and JSON only.

A bundle is a folder small enough to commit beside the results it produced::

    <bundle>/config.json          {"schema_version", "recipe", "config",
                                  "bundle": {format, frames, updates, ...}}
    <bundle>/agent.safetensors    the SAC loss module's online parameters: actor, twin critics,
                                  log alpha (no target critics, no optimiser state)
    <bundle>/model.safetensors    the dynamics model's parameters and normaliser buffers
    <bundle>/checksums.json       size and SHA-256 of every file, written last

The tensors keep their dtypes (float32 weights, float64 normaliser statistics). No replay
buffer: what needs one (a resume, a model refit) is refused with one line. Loading runs no code
from the bundle: JSON and ``safetensors`` (a header and raw tensor bytes, never unpickled); the
checksums are verified first, and any other file in the folder, or a tensor file that is not
safetensors (a pickle renamed, say), is refused.

:func:`write_bundle` writes one from a live run (the trainer does so every ``bundle_every``
env steps); :func:`~boots_trl.training.algorithms.load_bundle` rebuilds an
:class:`~boots_trl.training.run.OnlineRun` from it, which
:func:`~boots_trl.training.algorithms.load_run` does for any path that is a bundle.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from boots_trl.compat import stamp, upgrade
from boots_trl.config import ConfigError, config_to_dict
from boots_trl.provenance import portable_paths
from boots_trl.training.checkpoints import (
    CHECKSUMS,
    CheckpointDamaged,
    verify_checksums,
    write_checksums,
)
from boots_trl.training.run_dir import (  # noqa: F401 (is_bundle exported here too)
    CONFIG_FILE,
    EVALUATIONS_FILE,
    is_bundle,
    run_started,
    training_seconds,
    write_atomic,
)

if TYPE_CHECKING:
    from boots_trl.training.run import OnlineRun

BUNDLE_FORMAT = 1
AGENT_FILE = "agent.safetensors"
MODEL_FILE = "model.safetensors"
BUNDLE_FILES = frozenset({CONFIG_FILE, CHECKSUMS, AGENT_FILE, MODEL_FILE})
TARGET_PREFIX = "target_"  # the loss's target critics: rebuilt from the online ones on load
ALGORITHM_TAGS = {"sac_boots": "sac", "mbsac_boots": "mbsac", "mbpo_boots": "mbpo"}
# what a committed bundle may weigh (tests/training/test_shipped_bundles.py checks them); in
# all: the cells read against public numbers (Humanoid 100k-300k, Ant 100k / 200k) fit, with
# room for Ant's SAC (a clone holds every bundle ever committed, retired ones too)
MAX_BUNDLE_BYTES = 8_000_000
MAX_BUNDLES_BYTES = 100_000_000


class BundleError(ConfigError):
    """A bundle that cannot be written, read or used as asked (one line at the CLI)."""


def bundle_bytes(path: str | Path) -> int:
    """A bundle's size on disk: the bytes of its files (what MAX_BUNDLE_BYTES limits)."""
    return sum(f.stat().st_size for f in Path(path).iterdir())


def steps_tag(frames: int) -> str:
    """``50k`` for 50,000 env steps, ``1234`` otherwise."""
    return f"{frames // 1000}k" if frames % 1000 == 0 and frames else str(frames)


def bundle_name(env: str, recipe: str, seed: int, frames: int) -> str:
    """``<env>-<algo>-s<seed>-<steps>``, e.g. ``humanoid-mbsac-s0-100k``."""
    algo = ALGORITHM_TAGS.get(recipe, recipe)
    return f"{env.removesuffix('-v5').lower()}-{algo}-s{seed}-{steps_tag(frames)}"


def cpu_copies(state: dict, what: str) -> dict[str, torch.Tensor]:
    """CPU copies of a state dict's tensors, in the dtypes they have (float32 weights; the
    model's normaliser statistics stay float64, so a loaded model predicts exactly as saved)."""
    out = {}
    for name, tensor in state.items():
        if not isinstance(tensor, torch.Tensor):
            raise BundleError(f"{what} state {name!r} is not a tensor: it cannot go in a bundle")
        out[name] = tensor.detach().to("cpu").contiguous().clone()
    return out


def agent_tensors(run: OnlineRun) -> dict[str, torch.Tensor]:
    """The loss module's online parameters and buffers (the target critics left out)."""
    state = run.agent.loss.state_dict()
    return cpu_copies({k: v for k, v in state.items() if not k.startswith(TARGET_PREFIX)}, "agent")


def model_tensors(run: OnlineRun) -> dict[str, torch.Tensor]:
    """The dynamics model's parameters and buffers (normalisers, elite masks)."""
    return cpu_copies(run.model.state_dict(), "model")


def bundle_metadata(run: OnlineRun, evaluation: dict | None) -> dict[str, Any]:
    """The ``bundle`` section of config.json: format, step, the training run it comes from
    (when it started), what training it took (wall time over every resume, env steps per
    second, the machine), and the evaluation made there."""
    from boots_trl.provenance import describe_machine

    state = run.state
    meta: dict[str, Any] = {
        "format": BUNDLE_FORMAT,
        "frames": int(state.frames),
        "updates": int(state.updates),
        "files": sorted(BUNDLE_FILES - {CONFIG_FILE, CHECKSUMS}),
        "run_started": run_started(run.cfg.run_dir),
    }
    if state.train_seconds:  # None: the time before a resume is not known
        meta["training"] = training_section(
            state.frames,
            round(state.train_seconds, 1),
            describe_machine().removeprefix("machine: "),
        )
    if evaluation is not None:
        meta["evaluation"] = evaluation
    return meta


def write_bundle(
    run: OnlineRun, directory: str | Path, recipe: str, evaluation: dict | None = None
) -> Path:
    """Write ``run``'s evaluation bundle to ``directory`` (a new folder), atomically.

    ``evaluation``: the evaluation made at this step (its episodes), recorded in config.json.
    A folder that already holds the same bundle is left as it is (the same files, byte for
    byte); one that holds anything else is never replaced: ``BundleError``.
    """
    from safetensors.torch import save_file

    directory = Path(directory)
    stage = directory.with_name(f".{directory.name}.stage-{os.getpid()}")
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        save_file(agent_tensors(run), str(stage / AGENT_FILE), metadata={"format": "pt"})
        save_file(model_tensors(run), str(stage / MODEL_FILE), metadata={"format": "pt"})
        cfg = dataclasses.replace(run.cfg, resume=False)
        payload = stamp(
            {
                "recipe": recipe,
                "config": portable_paths(config_to_dict(cfg)),  # no machine paths in a bundle
                "bundle": bundle_metadata(run, evaluation),
            }
        )
        (stage / CONFIG_FILE).write_text(json.dumps(payload, indent=1) + "\n")
        write_checksums(stage)
        if directory.exists():
            if same_files(stage, directory):
                return directory
            raise BundleError(
                f"{directory} already holds something else than this bundle "
                f"({run.state.frames} env steps): it is kept; move it or pick another folder"
            )
        stage.rename(directory)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return directory


def same_files(a: Path, b: Path) -> bool:
    """Whether two folders hold the same file names with the same bytes."""
    names = sorted(p.name for p in a.iterdir())
    if not b.is_dir() or names != sorted(p.name for p in b.iterdir()):
        return False
    return all((a / n).read_bytes() == (b / n).read_bytes() for n in names)


def check_bundle(path: Path) -> dict[str, Any]:
    """Refuse a bundle with a foreign file or a failed checksum; its config.json in today's
    form (:func:`boots_trl.compat.upgrade`)."""
    if not path.is_dir():
        raise BundleError(f"bundle {path} is not a folder")
    foreign = sorted(p.name for p in path.iterdir() if p.name not in BUNDLE_FILES)
    if foreign:
        raise BundleError(
            f"bundle {path} holds files a bundle never has ({foreign}): refused, nothing loaded"
        )
    try:
        verify_checksums(path)
    except CheckpointDamaged as error:
        raise BundleError(f"bundle refused, nothing loaded: {error}") from None
    try:
        payload = upgrade(json.loads((path / CONFIG_FILE).read_text()), str(path / CONFIG_FILE))
    except ValueError as error:  # not JSON, or a compat.SchemaError
        raise BundleError(f"bundle refused, nothing loaded: {error}") from None
    meta = payload.get("bundle", {})
    if meta.get("format") != BUNDLE_FORMAT:
        raise BundleError(
            f"bundle {path} has format {meta.get('format')!r}; this boots_trl reads format "
            f"{BUNDLE_FORMAT}"
        )
    return payload


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file; ``BundleError`` for anything else (no unpickling)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as error:
        raise BundleError(
            f"{path} is not a safetensors file ({error}): refused, nothing loaded"
        ) from None


def load_agent(run: OnlineRun, tensors: dict[str, torch.Tensor], path: Path) -> None:
    """Load the online parameters into the loss; the target critics start as copies."""
    loss = run.agent.loss
    device = run.env.device
    result = loss.load_state_dict({k: v.to(device) for k, v in tensors.items()}, strict=False)
    missing = [k for k in result.missing_keys if not k.startswith(TARGET_PREFIX)]
    if missing or result.unexpected_keys:
        raise BundleError(
            f"bundle {path} does not fit the agent its config builds (missing "
            f"{missing[:3]}, unexpected {list(result.unexpected_keys)[:3]})"
        )
    state = loss.state_dict()
    with torch.no_grad():
        for name in result.missing_keys:
            online = name.removeprefix(TARGET_PREFIX)
            if online in state:
                state[name].copy_(state[online])


def refuse_bundle(run: OnlineRun, what: str) -> None:
    """``BundleError`` if ``run`` came from a bundle: ``what`` needs its replay buffer."""
    if getattr(run, "bundle", None) is not None:
        raise BundleError(
            f"{what} needs the run's replay buffer, which the bundle {run.bundle} does not hold: "
            "use the training run's directory"
        )


def training_of_run(run_dir: Path, frames: int) -> dict[str, Any] | None:
    """A bundle's ``training`` section from its run directory: the wall time to ``frames``
    from the run's TensorBoard events (every process's, resumes' included), env steps per
    second over it, the machine of its ``evaluations.json``; ``None`` without the events."""
    seconds = training_seconds(run_dir, up_to=frames) if (run_dir / CONFIG_FILE).is_file() else None
    if not seconds:
        return None
    evaluations = run_dir / EVALUATIONS_FILE
    machine = None
    if evaluations.is_file():
        machine = json.loads(evaluations.read_text()).get("provenance", {}).get("machine")
    return {**training_section(frames, seconds, machine), "from": "the run's TensorBoard events"}


def training_section(frames: int, wall_seconds: float, machine: str | None) -> dict[str, Any]:
    """A bundle's ``training`` section: wall seconds to ``frames``, env steps/s, machine."""
    steps_per_second = round(frames / wall_seconds, 2)
    return {"wall_seconds": wall_seconds, "env_steps_per_second": steps_per_second,
            "machine": machine}  # fmt: skip


def publish_bundle(source: str | Path, target: str | Path, retime: bool = False) -> Path:
    """Copy the bundle ``source`` to ``target`` (a new folder) for committing: checksums
    verified, machine paths in its config.json made portable, checksums rewritten; the tensor
    files are copied byte for byte. A bundle written before bundles recorded their training
    (or their run's start, ``run_started``) gets it from its run's events when ``source`` sits
    in its run's ``bundles/`` (:func:`training_of_run`, :func:`run_started`); ``retime=True``
    takes the training from there whatever the bundle says (one whose trainer resumed a
    checkpoint that did not record the time before it, so it counted its own process alone).
    A ``target`` holding anything else is refused."""
    source, target = Path(source), Path(target)
    payload = check_bundle(source)
    run_dir = source.parent.parent
    if payload["bundle"].get("run_started") is None and (run_dir / CONFIG_FILE).is_file():
        payload["bundle"]["run_started"] = run_started(run_dir)
    if retime or "training" not in payload["bundle"]:  # not recorded, or not all of it
        training = training_of_run(run_dir, payload["bundle"]["frames"])
        if training is not None:
            payload["bundle"]["training"] = training
        elif retime:
            raise BundleError(
                f"{source}: retime=True reads the training time from the TensorBoard events of "
                "the run directory it sits in (<run>/bundles/<name>); none there"
            )
    if target.exists():
        raise BundleError(f"{target}: already exists; publish to a new folder")
    stage = target.with_name(f".{target.name}.stage-{os.getpid()}")
    shutil.rmtree(stage, ignore_errors=True)
    shutil.copytree(source, stage)
    try:
        payload["config"] = portable_paths(payload["config"])
        (stage / CONFIG_FILE).write_text(json.dumps(payload, indent=1) + "\n")
        write_checksums(stage)
        os.replace(stage, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return target


# A folder of committed bundles may retire some to stay within MAX_BUNDLES_BYTES: the folder is
# removed from the working tree and <folder>/retired.json records the commit that still holds
# it, so the data files' rows that cite it keep a way back (``git checkout <commit> -- <path>``)
RETIRED_FILE = "retired.json"


def retired_bundles(folder: str | Path) -> dict[str, dict[str, Any]]:
    """The bundles retired from ``folder`` (its ``retired.json``), by name: the commit that
    holds each, its path from the repository's top, env steps, size, training run's start and
    why it was retired."""
    path = Path(folder) / RETIRED_FILE
    if not path.is_file():
        return {}
    try:
        entries = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BundleError(f"{path} cannot be read ({error})") from None
    if not isinstance(entries, dict) or not all(
        isinstance(e, dict) and "commit" in e for e in entries.values()
    ):
        raise BundleError(f"{path}: expected {{name: {{'commit': ..., ...}}}}")
    return entries


def restore_command(path: str | Path, entry: dict[str, Any]) -> str:
    """The git command that brings a retired bundle back into the working tree."""
    return f"git checkout {entry['commit'][:12]} -- {Path(path).as_posix()}"


def refuse_retired(path: str | Path) -> None:
    """``BundleError`` naming the restore command if ``path`` is a retired bundle's folder."""
    path = Path(path)
    if path.exists():
        return
    entry = retired_bundles(path.parent).get(path.name)
    if entry is not None:
        raise BundleError(
            f"{path} was retired from the working tree ({entry.get('reason', 'no reason given')}); "
            f"restore it with `{restore_command(path, entry)}`"
        )


def git_output(repo: Path, *args: str) -> str:
    """``git -C repo <args>``'s stdout; ``BundleError`` with git's message if it fails."""
    import subprocess

    done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise BundleError(f"git {' '.join(args)}: {done.stderr.strip() or done.returncode}")
    return done.stdout.strip()


def retire_bundle(path: str | Path, reason: str) -> dict[str, Any]:
    """Remove the committed bundle ``path`` from the working tree and record it in its folder's
    ``retired.json`` with the commit (HEAD) that holds it; refused unless ``path`` is a bundle
    committed at HEAD exactly as it is on disk (nothing that exists only here is deleted).
    Returns the entry; commit the removal and ``retired.json`` together."""
    path = Path(path).resolve()
    if not is_bundle(path):
        raise BundleError(f"{path} is not a bundle (no config.json with a 'bundle' section)")
    if not reason.strip():
        raise BundleError("retire_bundle: say why the bundle is retired (reason='...')")
    top = Path(git_output(path, "rev-parse", "--show-toplevel"))
    relative = path.relative_to(top).as_posix()
    committed = set(git_output(top, "ls-tree", "-r", "--name-only", "HEAD", "--", relative).split())
    on_disk = {f"{relative}/{f.name}" for f in path.iterdir()}
    if committed != on_disk or git_output(top, "status", "--porcelain", "--", relative):
        raise BundleError(
            f"{relative}: not committed at HEAD as it is on disk; commit it first, so that "
            "retiring it loses nothing"
        )
    payload = check_bundle(path)
    entry = {
        "commit": git_output(top, "rev-parse", "HEAD"),
        "path": relative,  # from the repository's top
        "frames": payload["bundle"]["frames"],
        "size": bundle_bytes(path),
        "run_started": payload["bundle"].get("run_started"),
        "reason": reason.strip(),
    }
    entries = retired_bundles(path.parent)
    entries[path.name] = entry
    write_atomic(path.parent / RETIRED_FILE, json.dumps(entries, indent=1, sort_keys=True) + "\n")
    shutil.rmtree(path)
    return entry


def main(argv: list[str] | None = None) -> None:
    """``python -m boots_trl.training.bundle retire <bundle>... --reason "..."``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m boots_trl.training.bundle")
    commands = parser.add_subparsers(dest="command", required=True)
    retire = commands.add_parser("retire", help=retire_bundle.__doc__.split(";")[0])
    retire.add_argument("bundles", nargs="+")
    retire.add_argument("--reason", required=True)
    args = parser.parse_args(argv)
    try:
        for bundle in args.bundles:
            entry = retire_bundle(bundle, args.reason)
            print(f"retired {bundle} (in {entry['commit'][:12]}): {restore_command(bundle, entry)}")
    except BundleError as error:
        raise SystemExit(f"error: {error}") from None


if __name__ == "__main__":
    main()
