"""Smoke test of recipes/sac_boots.py (SAC + BOOTS-SAC, `alg:boots`): train, checkpoint, resume."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
import torch
from tensordict import TensorDict

from boots_trl.agents.sac import SACConfig
from boots_trl.envs import position_indices
from tests.conftest import load_recipe
from tests.events import _hparams, _layout, _scalars, _shown_first


def test_sac_boots_smoke_checkpoint_and_resume(tmp_path):
    recipe = load_recipe("sac_boots")
    run = tmp_path / "run"
    first = recipe.main(
        recipe.resolve_config(["preset=smoke", f"run_dir={run}", "eval.oracle=true"])
    )
    assert first["frames"] == 200 and first["updates"] == 100 and not first["resumed"]
    assert first["finite_losses"] and first["losses"]["qvalue"]
    (row,) = first["history"]
    for key in ("policy_return", "stochastic_return", "boots_return", "boots_oracle_return"):
        assert math.isfinite(row[key]), key
    assert math.isfinite(row["model_val_mse"]) and row["boots_ms_per_action"] > 0
    assert sorted(p.name for p in (run / "checkpoints").iterdir())[-1].endswith("200")

    second = recipe.main(
        recipe.resolve_config(["preset=smoke", f"run_dir={run}", "total_frames=400", "resume=true"])
    )
    assert second["resumed"] and second["start_frames"] == 200 and second["frames"] == 400
    assert second["updates"] == 300  # 100 restored + 200 more (UTD 1)
    assert second["replay_size"] == 400  # the replay buffer came back with the checkpoint
    # the evaluations before the resume come back from evaluations.json (the run's data file)
    assert second["finite_losses"] and [r["frames"] for r in second["history"]] == [200, 400]
    written = json.loads((run / "evaluations.json").read_text())
    assert [e["frames"] for e in written["evaluations"]] == [200, 400]
    last = written["evaluations"][-1]["episodes"]
    assert [e["start_seed"] for e in last["boots"]] == [e["start_seed"] for e in last["policy"]][
        : len(last["boots"])
    ]  # BOOTS plays the policy's first start states: paired
    assert written["provenance"]["commit"] and written["config"]["seed"] == 0

    # the run's events sit in the run directory: over a parent folder it is the run's name
    assert {p.parent for p in tmp_path.rglob("events.out.tfevents.*")} == {run}
    scalars = _scalars(run)
    expected = {
        "train/return",
        "eval/policy_return",
        "eval/stochastic_return",
        "eval/boots_return",
        "eval/boots_oracle_return",
        "loss/qvalue",
        "loss/actor",
        "loss/alpha",
        "train/alpha",
        "train/q_value",
        "train/q_target",
        "model/val_mse",
        "model/train_loss",
        "planner/ms_per_action",
        "eval/boots_gain",
        "eval/boots_oracle_gain",
    }
    assert expected <= set(scalars), expected - set(scalars)
    assert scalars["eval/policy_return"] == [200, 400]  # the step count continued
    assert max(scalars["loss/qvalue"]) == 400 and min(scalars["loss/qvalue"]) == 150
    # Q(s, a) and its TD target at the losses' steps
    assert scalars["train/q_value"] == scalars["train/q_target"] == scalars["loss/qvalue"]
    assert scalars["model/val_mse"] == scalars["model/train_loss"] == [200, 400]
    # final/*: each process's last evaluation, once, for the hparams dashboard
    params, metrics = _hparams(run)
    assert sorted(metrics) == sorted(
        f"final/{name}"
        for name in (
            "policy_return", "stochastic_return", "boots_return", "boots_gain",
            "boots_oracle_return", "boots_oracle_gain",
        )
    )  # fmt: skip
    for metric in metrics:  # the resumed process ran without the oracle
        assert scalars[metric] == ([200] if "oracle" in metric else [200, 400]), metric
    assert params["recipe"] == "sac_boots" and params["env"] == "HalfCheetah"
    assert params["seed"] == 0 and params["total_frames"] == 200 and params["eval.oracle"]
    assert params["eval.oracle"] is True and params["sac.fixed_alpha"] is False  # not 1.0 / 0.0
    assert _shown_first(run) == ["env", "preset", "recipe", "seed", "total_frames"]
    # one chart of the policy, BOOTS and the oracle together, one of their gains
    (charts,) = _layout(run).values()
    assert charts == {
        "return: policy, BOOTS (model), BOOTS (oracle)": [
            "^eval/policy_return$", "^eval/boots_return$", "^eval/boots_oracle_return$"
        ],
        "BOOTS gain over the policy (fraction: 0.1 = +10%)": [
            "^eval/boots_gain$", "^eval/boots_oracle_gain$"
        ],
        "return: training episodes, stochastic and deterministic policy": [
            "^train/return$", "^eval/stochastic_return$", "^eval/policy_return$"
        ],
    }  # fmt: skip
    patterns = [p.strip("^$") for chart in charts.values() for p in chart]
    assert set(patterns) <= set(scalars)  # every tag a chart draws is written
    oracle_gain = (row["boots_oracle_return"] - row["policy_return"]) / abs(row["policy_return"])
    assert row["boots_oracle_gain"] == pytest.approx(oracle_gain)  # one episode each: paired
    assert params["model.kind"] == "mlp" and params["eval.planner.horizon"] == 4
    assert {"sac.lr", "sac.alpha_init", "updates_per_frame", "model.cells"} <= set(params)
    not_applying = [p for p in params if p.startswith(("model.ensemble", "model.fixup", "mbsac"))]
    assert not not_applying and "run_dir" not in params and "resume" not in params


# SAC's learning check: Hopper, 1000 uniform-random steps, then 2000 updates (UTD 1) of small
# nets at lr 1e-3 (at the default 3e-4 the return after 2000 updates swings between seeds)
LEARNING_RUN = [
    "preset=smoke",
    "env=hopper",
    "total_frames=3000",
    "init_random_frames=1000",
    "max_episode_steps=200",
    "sac.actor_cells=[64,64]",
    "sac.qvalue_cells=[64,64]",
    "sac.batch_size=64",
    "sac.lr=1e-3",
    "eval.boots=false",
    "eval.interval=1000",
    "eval.episodes=2",
    "eval.max_steps=200",
    "checkpoint_interval=3000",
]


def test_sac_learns_to_hop(tmp_path):
    """SAC learns, not only runs: 2000 updates lift the deterministic policy's return on Hopper
    well above the untrained policy's, from the same start states (~25 s on a free core).

    Seeds 0-3 go from 9-29 to 114-187; with ``sac.lr=1e-9`` the return stays where it was."""
    recipe = load_recipe("sac_boots")
    summary = recipe.main(recipe.resolve_config([*LEARNING_RUN, f"run_dir={tmp_path / 'run'}"]))
    assert summary["updates"] == 2000 and summary["finite_losses"]
    first, *_, last = summary["history"]
    assert first["frames"] == 1000 and last["frames"] == 3000  # first: before any update
    starts = [[e["start_seed"] for e in row["episodes"]["policy"]] for row in (first, last)]
    assert starts[0] == starts[1]
    assert last["policy_return"] > first["policy_return"] + 50, (
        first["policy_return"],
        last["policy_return"],
    )


def test_sac_boots_dashboard_without_boots(tmp_path, capfd):
    """Two evaluations in one process: ``eval/*`` has both, ``final/*`` only the last; without
    BOOTS neither the model's nor the planner's settings and metrics are declared. The console
    holds no MuJoCo warning about gymnasium's XML, the current folder no MUJOCO_LOG.TXT."""
    recipe = load_recipe("sac_boots")
    run = tmp_path / "run"
    args = ["preset=smoke", f"run_dir={run}", "eval.boots=false", "eval.interval=100"]
    recipe.main(recipe.resolve_config([*args, "model.updates_per_frame=0"]))
    printed = capfd.readouterr()
    assert "settotalmass" not in printed.out + printed.err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # the tests run in tmp_path
    scalars = _scalars(run)
    params, metrics = _hparams(run)
    assert scalars["eval/policy_return"] == [100, 200]
    assert sorted(metrics) == ["final/policy_return", "final/stochastic_return"]
    assert scalars["final/policy_return"] == scalars["final/stochastic_return"] == [200]
    assert not [t for t in scalars if t.startswith(("final/boots", "eval/boots", "model/"))]
    assert params["model.updates_per_frame"] == 0  # the model's schedule: off
    applying = [p for p in params if p.startswith(("model.", "eval."))]
    assert applying == ["model.updates_per_frame"], params
    assert params["sac.lr"] == 3e-4 and params["updates_per_frame"] == 1.0


def test_sac_boots_config_errors():
    recipe = load_recipe("sac_boots")
    with pytest.raises(ValueError, match="preset must be one of"):
        recipe.resolve_config(["preset=cartpole"])
    with pytest.raises(ValueError, match="env must be one of"):
        recipe.resolve_config(["env=Pendulum"])
    with pytest.raises(ValueError, match="valid keys in sac"):
        recipe.resolve_config(["sac.lrr=1"])
    with pytest.raises(ValueError, match="loss_function must be one of"):
        recipe.resolve_config(["sac.loss_function=huber"])
    with pytest.raises(ValueError, match="device must name a torch device"):
        recipe.resolve_config(["device=banana"])
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="cuda.is_available"):
            recipe.resolve_config(["device=cuda"])
    with pytest.raises(ValueError, match="objective must be one of"):
        recipe.resolve_config(["eval.planner.objective=greedy"])
    cfg = recipe.resolve_config(["env=hopper", "seed=3"])
    assert cfg.env == "Hopper" and cfg.seed == 3 and cfg.sac.batch_size == 256
    with pytest.raises(ValueError, match=r"^'preset=hopper' has moved: give env=hopper instead$"):
        recipe.resolve_config(["preset=hopper"])
    cfg = recipe.resolve_config(["env=hopper", "eval.planner.horizon=8"])
    assert cfg.eval.planner.horizon == 8
    assert recipe.resolve_config(["env=Walker2d-v5"]).env == "Walker2d"  # old spelling
    bad = {
        "init_random_frames=-10": "init_random_frames must be >= 0",
        "sac.actor_cells=[0]": "sac.actor_cells needs at least one hidden layer",
        "threads=0": "threads must be >= 1",
        "max_episode_steps=-1": "max_episode_steps must be >= 1",
        "eval.planner.cem.num_elites=600": "eval.planner.cem.num_elites must be in",
        "eval.planner.horizon=-1": "eval.planner.horizon must be an int >= 0",
        "eval.horizon=8": "'eval.horizon' has moved: give eval.planner.horizon=...",
        "seed=abc": "seed: Value 'abc'",
        "sac.ignored_observation_indices=[3,18]": r"\[18\] out of range for HalfCheetah's",
    }
    for override, message in bad.items():
        with pytest.raises(ValueError, match=message):
            recipe.resolve_config([override])
    with pytest.raises(ValueError, match="'seed' given twice"):
        recipe.resolve_config(["seed=1", "seed=2"])


def test_sac_boots_trains_the_model_alongside_sac(tmp_path):
    """``model.updates_per_frame`` steps the model during training (no BOOTS evaluation here)."""
    from boots_trl.training import load_run

    recipe = load_recipe("sac_boots")
    runs = {}
    for rate in ("0.2", "0"):
        run_dir = tmp_path / rate
        args = ["preset=smoke", f"run_dir={run_dir}", "eval.boots=false"]
        recipe.main(recipe.resolve_config([*args, f"model.updates_per_frame={rate}"]))
        runs[rate] = load_run(run_dir)
    # 100 post-warm-up frames x 0.2 = 20 Adam steps; the normalizers saw all 200 transitions
    assert int(runs["0.2"].model.num_seen) == 200
    assert runs["0.2"].model_optimizer.state_dict()["state"][0]["step"] == 20
    assert int(runs["0"].model.num_seen) == 0
    assert not runs["0"].model_optimizer.state_dict()["state"]
    with pytest.raises(ValueError, match="updates_per_frame must be >= 0"):
        recipe.resolve_config(["model.updates_per_frame=-1"])


def test_humanoid_preset_hides_contact_forces_from_actor_and_critics(tmp_path):
    """``agent_ignored_groups=[cfrc_ext]`` (the Humanoid and Ant presets): contact forces move no
    action or Q; the positions stay hidden too; an unknown group is refused, naming the groups."""
    from boots_trl.envs import LAYOUTS, group_indices
    from boots_trl.training.online import build_run

    recipe = load_recipe("sac_boots")
    cfg = recipe.resolve_config(
        ["env=humanoid", "sac.actor_cells=[16]", "sac.qvalue_cells=[16]", f"run_dir={tmp_path}/r"]
    )
    assert cfg.agent_ignored_groups == ("cfrc_ext",)
    contact = group_indices("Humanoid", ["cfrc_ext"])
    assert contact == tuple(range(272, 350))
    assert LAYOUTS["Humanoid"].slices["cfrc_ext"] == slice(272, 350)
    for name in ("mbsac_boots", "sac_boots"):  # Ant's presets too: the authors saw zeros there
        for env in ("humanoid", "ant"):
            resolved = load_recipe(name).resolve_config([f"env={env}"])
            assert resolved.agent_ignored_groups == ("cfrc_ext",), (name, env)
    agent = build_run(dataclasses.replace(cfg, sac=dataclasses.replace(cfg.sac, compile=False)))
    agent = agent.agent
    obs = torch.randn(4, 351)
    action = torch.rand(4, 17) * 0.8 - 0.4
    hidden = list(contact) + list(position_indices("Humanoid"))
    moved = obs.clone()
    moved[:, hidden] += torch.randn(4, len(hidden)) * 1000
    shown = obs.clone()
    shown[:, 5] += 1.0
    out = {}
    for name, o in (("obs", obs), ("moved", moved), ("shown", shown)):
        td = TensorDict({"observation": o, "action": action}, [4])
        out[name] = (
            agent.actor.get_dist(td.clone()).loc,
            agent.qvalues[0](td.clone())["state_action_value"],
        )
    for a, b in zip(out["obs"], out["moved"], strict=True):
        torch.testing.assert_close(a, b)
    assert not torch.allclose(out["obs"][0], out["shown"][0])
    with pytest.raises(ValueError, match=r"Ant has no observation groups \['cvels'\]; it has"):
        recipe.resolve_config(["env=ant", "agent_ignored_groups=[cvels]"])


def test_sac_learning_rate_overrides_are_checked_and_the_cleanrl_preset_sets_them():
    """A rate <= 0 is refused naming its key; ``preset=cleanrl`` is CleanRL's rates."""
    recipe = load_recipe("sac_boots")
    for key in ("qvalue_lr", "alpha_lr"):
        with pytest.raises(ValueError, match=f"sac.{key} must be > 0 or None"):
            recipe.resolve_config([f"sac.{key}=0"])
        with pytest.raises(ValueError, match=f"^sac.{key} must be > 0 or None"):
            SACConfig(**{key: -1e-3}).validate()
    with pytest.raises(ValueError, match="sac.actor_update_every must be >= 1, got 0"):
        recipe.resolve_config(["sac.actor_update_every=0"])
    with pytest.raises(ValueError, match="mbsac_boots updates the actor every step"):
        load_recipe("mbsac_boots").resolve_config(["sac.actor_update_every=2"])
    cfg = recipe.resolve_config(["preset=cleanrl"])
    assert (cfg.sac.lr, cfg.sac.qvalue_lr, cfg.sac.alpha_lr) == (3e-4, 1e-3, 1e-3)
    assert cfg.sac.actor_update_every == 2
    assert cfg.env == "HalfCheetah" and cfg.init_random_frames == 5000
    default = recipe.resolve_config([]).sac
    assert (default.qvalue_lr, default.alpha_lr, default.actor_update_every) == (None, None, 1)


def test_sac_trainer_delays_the_actor_as_cleanrl(tmp_path):
    """With ``sac.actor_update_every=2`` the trainer steps the actor on every second update,
    twice: after an even number of updates actor, alpha and critics took as many Adam steps."""
    recipe = load_recipe("sac_boots")
    run = tmp_path / "delayed"
    args = ["preset=smoke", f"run_dir={run}", "eval.boots=false", "sac.actor_update_every=2"]
    summary = recipe.main(recipe.resolve_config(args))
    assert summary["updates"] % 2 == 0 and summary["updates"] > 0
    from boots_trl.training.checkpoints import newest_intact_checkpoint
    from boots_trl.training.online import build_run

    newest = newest_intact_checkpoint(run / "checkpoints", print)
    restored = build_run(recipe.resolve_config([*args, "resume=true"]), newest)
    steps = {
        n: int(o.state_dict()["state"][0]["step"]) for n, o in restored.agent.optimizers.items()
    }
    assert steps == dict.fromkeys(("actor", "qvalue", "alpha"), summary["updates"])
