"""Evaluation bundles: written from a run, loaded as a run, refused when unsafe or misused."""

from __future__ import annotations

import json
import pickle
import re
import shutil
from pathlib import Path

import pytest
import torch
from torchrl.envs import ExplorationType, set_exploration_type

from boots_trl.config import ConfigError
from boots_trl.training import load_run
from boots_trl.training.bundle import (
    AGENT_FILE,
    MODEL_FILE,
    BundleError,
    bundle_name,
    is_bundle,
    write_bundle,
)
from boots_trl.training.checkpoints import write_checksums
from boots_trl.training.run_dir import run_started
from tests.training.helpers import _copy, _train


@pytest.fixture(scope="module")
def bundle(finished_run, tmp_path_factory) -> Path:
    """The smoke run's 200-step agent as a bundle."""
    run = load_run(finished_run, frames=200)
    return write_bundle(run, tmp_path_factory.mktemp("bundles") / "b", run.recipe)


def test_a_bundle_loads_as_the_run_it_came_from(finished_run, bundle):
    run, ref = load_run(bundle), load_run(finished_run, frames=200)
    assert is_bundle(bundle) and not is_bundle(finished_run)
    assert run.bundle == bundle and run.recipe == ref.recipe == "sac_boots"
    assert run.state.frames == 200 and run.state.updates == ref.state.updates
    assert len(run.buffer) == 0  # no replay in a bundle
    online = {k: v for k, v in ref.agent.loss.state_dict().items() if "target" not in k}
    loaded = run.agent.loss.state_dict()
    for name, tensor in online.items():
        torch.testing.assert_close(loaded[name], tensor, rtol=0, atol=0, msg=name)
    for name, tensor in ref.model.state_dict().items():
        torch.testing.assert_close(run.model.state_dict()[name], tensor, rtol=0, atol=0)
    state = ref.eval_env.reset().set("action", torch.zeros(ref.eval_env.action_spec.shape))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        actions = [agent.actor(state.clone())["action"] for agent in (run.agent, ref.agent)]
    torch.testing.assert_close(*actions, rtol=0, atol=0)
    values = [
        agent.qvalues[1](state.clone())["state_action_value"] for agent in (run.agent, ref.agent)
    ]
    torch.testing.assert_close(*values, rtol=0, atol=0)
    sizes = {p.name: p.stat().st_size for p in bundle.iterdir()}
    assert set(sizes) == {"config.json", "checksums.json", AGENT_FILE, MODEL_FILE}
    with pytest.raises(BundleError, match="at 200 env steps, not 100"):
        load_run(bundle, frames=100)


def test_writing_the_same_bundle_again_changes_nothing_and_never_replaces_another(
    finished_run, bundle, tmp_path
):
    target = tmp_path / "b"
    shutil.copytree(bundle, target)
    run = load_run(finished_run, frames=200)
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    assert write_bundle(run, target, run.recipe) == target
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    other = load_run(finished_run, frames=100)
    with pytest.raises(BundleError, match="already holds something else"):
        write_bundle(other, target, other.recipe)
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before


@pytest.mark.parametrize("damage", ["pickle", "flipped byte", "foreign file"])
def test_an_unsafe_or_damaged_bundle_is_refused_with_one_line(bundle, tmp_path, damage):
    target = tmp_path / "b"
    shutil.copytree(bundle, target)
    if damage == "pickle":  # a pickle payload under the tensor file's name, checksums redone
        (target / AGENT_FILE).write_bytes(pickle.dumps({"weight": torch.zeros(3)}))
        write_checksums(target)
        expected = "is not a safetensors file"
    elif damage == "flipped byte":
        data = bytearray((target / MODEL_FILE).read_bytes())
        data[-1] ^= 0xFF
        (target / MODEL_FILE).write_bytes(bytes(data))
        expected = "does not match its checksum"
    else:
        (target / "extra.pt").write_bytes(pickle.dumps(1))
        expected = "holds files a bundle never has"
    with pytest.raises(BundleError, match=expected) as error:
        load_run(target)
    assert "\n" not in str(error.value)


def test_what_needs_the_replay_is_refused_for_a_bundle(bundle, tmp_path):
    from boots_trl.experiments.ablation import AblationConfig, validate

    with pytest.raises(ConfigError, match="does not hold: use the training run's directory"):
        validate(AblationConfig(runs=(str(bundle),), refit_steps=10, out_dir=str(tmp_path)))
    with pytest.raises(ConfigError, match="holds the agent at 200 env steps"):
        validate(AblationConfig(runs=(str(bundle),), checkpoint_frames=100, out_dir=str(tmp_path)))
    with pytest.raises(ConfigError, match="is an evaluation bundle"):
        _train(bundle, "resume=true")
    with pytest.raises(ConfigError, match="is an evaluation bundle"):
        _train(bundle)


def test_the_ablation_evaluates_a_bundle_and_its_rows_name_it(
    bundle, tmp_path, monkeypatch, capsys
):
    from boots_trl.experiments.ablation import AblationConfig, run

    monkeypatch.chdir(bundle.parent)
    out = run(
        AblationConfig(
            runs=(str(bundle),), horizons=(1,), dynamics=("model",), episodes=1, max_steps=20,
            out_dir=str(tmp_path / "ablation"),
        )
    )  # fmt: skip
    assert {row["agent"] for row in out["rows"]} == {"b"}
    episode = out["rows"][0]["episodes"][0]
    assert set(episode["reward_parts"]) == {"forward", "ctrl"}  # HalfCheetah's
    assert sum(episode["reward_parts"].values()) == pytest.approx(episode["return"], abs=1e-3)
    assert "x_distance" in episode
    console = capsys.readouterr().out
    assert "model as shipped in the bundle (no replay to validate it on)" in console
    assert "nan" not in console.lower()  # no held-out error to print, so none is printed


def test_the_trainer_writes_a_bundle_every_bundle_every_steps(tmp_path):
    run_dir = tmp_path / "run"
    _train(run_dir, "bundle_every=100", "eval.interval=100")
    bundles = sorted((run_dir / "bundles").iterdir())
    assert [b.name for b in bundles] == [
        bundle_name("HalfCheetah", "sac_boots", 0, 100),
        bundle_name("HalfCheetah", "sac_boots", 0, 200),
    ]
    assert bundle_name("Humanoid-v5", "mbsac_boots", 2, 100_000) == "humanoid-mbsac-s2-100k"
    first, meta = (json.loads((b / "config.json").read_text())["bundle"] for b in bundles)
    assert meta["frames"] == 200
    assert first["run_started"] == meta["run_started"] == run_started(run_dir)  # one run
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", meta["run_started"])
    training = meta["training"]  # what it took: wall time, env steps per second, machine
    assert training["wall_seconds"] > first["training"]["wall_seconds"] > 0
    assert training["env_steps_per_second"] == round(200 / training["wall_seconds"], 2)
    assert training["machine"].startswith("cpu=") and "/" not in training["machine"]
    policy = meta["evaluation"]["episodes"]["policy"]  # the evaluation made at that step
    replayed = load_run(bundles[-1])
    from boots_trl.training.paired import Variant, paired_episodes

    again = paired_episodes(
        replayed.eval_env, {"policy": Variant(replayed.agent.actor)},
        [e["start_seed"] for e in policy], replayed.cfg.eval.max_steps,
    )["policy"]  # fmt: skip
    assert [e.episode_return for e in again] == pytest.approx(
        [e["return"] for e in policy], rel=1e-5
    )
    # published for committing: portable paths, checksums valid, its training kept
    from boots_trl.training.bundle import publish_bundle

    published = publish_bundle(bundles[-1], tmp_path / "agents" / bundles[-1].name)
    text = (published / "config.json").read_text()
    assert str(tmp_path) not in text and json.loads(text)["bundle"]["training"] == training
    assert load_run(published).state.frames == 200
    with pytest.raises(BundleError, match="already exists"):
        publish_bundle(bundles[-1], published)
    # a bundle written before bundles recorded their training: from its run's events
    older = run_dir / "bundles" / "older-100"
    shutil.copytree(bundles[0], older)
    payload = json.loads((older / "config.json").read_text())
    del payload["bundle"]["training"], payload["bundle"]["run_started"]
    (older / "config.json").write_text(json.dumps(payload))
    (older / "checksums.json").unlink()
    write_checksums(older)
    filled = json.loads((publish_bundle(older, tmp_path / "older") / "config.json").read_text())
    assert filled["bundle"]["run_started"] == meta["run_started"]
    from_events = filled["bundle"]["training"]
    assert 0 < from_events["wall_seconds"] <= training["wall_seconds"]
    assert from_events["env_steps_per_second"] == round(100 / from_events["wall_seconds"], 2)
    assert from_events["machine"].startswith("cpu=")
    # retime=True: the events' time replaces a record that counted one process of several
    retimed = publish_bundle(bundles[-1], tmp_path / "retimed", retime=True)
    events_time = json.loads((retimed / "config.json").read_text())["bundle"]["training"]
    assert events_time["from"] == "the run's TensorBoard events"
    assert events_time["env_steps_per_second"] == round(200 / events_time["wall_seconds"], 2)
    with pytest.raises(BundleError, match="retime=True reads the training time"):
        publish_bundle(published, tmp_path / "nowhere", retime=True)  # not in a run's bundles/


def test_run_started_reads_the_stamp_in_the_first_events_file_name(tmp_path):
    """The earliest ``events.out.tfevents.<unix>...`` names the run's start; no events: None."""
    assert run_started(tmp_path) is None
    for stamp in (1798081745, 1798071727):  # a resume's file, then the first process's
        (tmp_path / f"events.out.tfevents.{stamp}.vm.2447.0").write_bytes(b"")
    (tmp_path / "events.out.tfevents.notatime.vm.1.0").write_bytes(b"")
    assert run_started(tmp_path) == "2026-12-24 00:22 UTC"


def test_bundle_every_must_fit_the_collector_batches(tmp_path):
    with pytest.raises(ConfigError, match="bundle_every=120 must be a multiple of"):
        _train(tmp_path / "run", "bundle_every=120")


def test_a_copied_run_dir_is_not_a_bundle(finished_run, tmp_path):
    copy = _copy(finished_run, tmp_path)
    assert not is_bundle(copy)


def git(repo: Path, *args: str) -> str:
    import subprocess

    return subprocess.run(
        ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip


@pytest.fixture()
def committed_bundle(bundle, tmp_path) -> Path:
    """The smoke bundle committed in a fresh repository, under ``results/agents/b``."""
    repo = tmp_path / "repo"
    shutil.copytree(bundle, repo / "results" / "agents" / "b")
    git(repo, "init", "-q")
    git(repo, "add", ".")
    git(repo, "commit", "-qm", "bundle")
    return repo / "results" / "agents" / "b"


def test_a_retired_bundle_leaves_a_way_back_and_loading_it_names_it(committed_bundle, monkeypatch):
    from boots_trl.experiments.ablation import AblationConfig, validate
    from boots_trl.training.bundle import restore_command, retire_bundle, retired_bundles

    repo = committed_bundle.parents[2]
    head = git(repo, "rev-parse", "HEAD").strip()
    entry = retire_bundle(committed_bundle, "size budget")
    assert not committed_bundle.exists()
    assert retired_bundles(committed_bundle.parent) == {"b": entry}
    assert (entry["commit"], entry["frames"], entry["reason"]) == (head, 200, "size budget")
    assert entry["path"] == "results/agents/b"
    command = restore_command("results/agents/b", entry)
    assert command == f"git checkout {head[:12]} -- results/agents/b"
    monkeypatch.chdir(repo)  # the path as the user typed it: git reads it from here too
    with pytest.raises(BundleError, match=re.escape(f"restore it with `{command}`")):
        load_run("results/agents/b")
    with pytest.raises(ConfigError, match="retired from the working tree"):
        validate(AblationConfig(runs=(str(committed_bundle),), out_dir=str(repo / "out")))
    git(repo, *command.removeprefix("git ").split())  # the page's command brings it back
    assert load_run(committed_bundle).state.frames == 200


def test_a_bundle_not_committed_as_it_is_is_not_retired(committed_bundle, tmp_path):
    from boots_trl.training.bundle import retire_bundle

    config = committed_bundle / "config.json"
    config.write_text(config.read_text() + " ")  # differs from HEAD's
    with pytest.raises(BundleError, match="not committed at HEAD as it is on disk"):
        retire_bundle(committed_bundle, "size budget")
    git(committed_bundle, "checkout", "--", ".")
    (committed_bundle / "notes.txt").write_text("mine")  # a file HEAD does not hold
    with pytest.raises(BundleError, match="not committed at HEAD"):
        retire_bundle(committed_bundle, "size budget")
    assert is_bundle(committed_bundle) and (committed_bundle / "notes.txt").is_file()
    with pytest.raises(BundleError, match="say why"):
        retire_bundle(committed_bundle, " ")
    with pytest.raises(BundleError, match="is not a bundle"):
        retire_bundle(tmp_path, "size budget")


def test_the_retire_command_prints_the_restore_command_and_refuses_in_one_line(
    committed_bundle, capsys
):
    from boots_trl.training.bundle import main

    main(["retire", str(committed_bundle), "--reason", "size budget"])
    printed = capsys.readouterr().out
    assert printed.startswith(f"retired {committed_bundle} (in ")
    assert printed.rstrip().endswith(f"-- {committed_bundle}")
    with pytest.raises(SystemExit, match=r"^error: .* is not a bundle"):
        main(["retire", str(committed_bundle), "--reason", "again"])  # gone: nothing to retire
