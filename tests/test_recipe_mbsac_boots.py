"""Smoke tests of recipes/mbsac_boots.py and recipes/boots_ablation.py on tiny budgets."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import sys

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from tests.conftest import load_recipe
from tests.recipes.test_sac_boots import _hparams, _scalars


def test_mbsac_boots_smoke_checkpoint_and_resume(tmp_path):
    recipe = load_recipe("mbsac_boots")
    run = tmp_path / "run"
    first = recipe.main(recipe.resolve_config(["preset=smoke", f"run_dir={run}"]))
    # 100 frames after the 100 random ones at 0.5 MBSAC updates per frame
    assert first["frames"] == 200 and first["updates"] == 50 and first["finite_losses"]
    (row,) = first["history"]
    assert math.isfinite(row["boots_return"]) and math.isfinite(row["model_val_mse"])
    config = json.loads((run / "config.json").read_text())
    assert config["recipe"] == "mbsac_boots" and config["config"]["model"]["kind"] == "fixup"
    assert config["config"]["sac"]["fixed_alpha"] and config["config"]["model"]["loss"] == "rms"

    second = recipe.main(
        recipe.resolve_config(["preset=smoke", f"run_dir={run}", "total_frames=300", "resume=true"])
    )
    assert second["resumed"] and second["start_frames"] == 200 and second["frames"] == 300
    assert second["updates"] == 100 and second["replay_size"] == 300
    scalars = _scalars(next((run / "tb").rglob("events.out.tfevents.*")).parent)
    assert scalars["model/train_loss"] == [100]  # pretraining ran once, not again on resume
    assert scalars["model/val_mse"] == [100, 200]  # pretraining, then the evaluation
    expected = {"eval/policy_return", "eval/boots_return", "loss/qvalue", "planner/ms_per_action"}
    assert expected | {"train/q_value", "train/q_target"} <= set(scalars)
    params, metrics = _hparams(run / "tb")
    assert params["recipe"] == "mbsac_boots" and params["model.kind"] == "fixup"
    assert params["mbsac.policy_updates_per_step"] == 0.5 and "model.fixup_units" in params
    assert not [p for p in params if p.startswith("model.ensemble") or p == "updates_per_frame"]
    assert "final/boots_oracle_return" not in metrics and "final/boots_gain" in metrics


def test_mbsac_presets_follow_the_authors():
    recipe = load_recipe("mbsac_boots")
    humanoid = recipe.resolve_config(["preset=humanoid"])
    assert humanoid.total_frames == 400_000 and humanoid.sac.alpha_init == 0.05
    assert humanoid.mbsac.policy_updates_per_step == 1 and humanoid.model.fixup_units == 500
    cheetah = recipe.resolve_config(["preset=halfcheetah"])
    assert cheetah.mbsac.policy_updates_per_step == 8 and cheetah.model.fixup_blocks == 2
    assert cheetah.sac.fixed_alpha and cheetah.sac.alpha_init == 0.2
    with pytest.raises(ValueError, match="policy_updates_per_step"):
        recipe.resolve_config(["mbsac.policy_updates_per_step=0"])


def test_boots_ablation_on_a_smoke_run(tmp_path):
    sac = load_recipe("sac_boots")
    run = tmp_path / "sac"
    sac.main(sac.resolve_config(["preset=smoke", f"run_dir={run}", "eval.boots=false"]))
    ablation = load_recipe("boots_ablation")

    def run_ablation(overrides):
        return ablation.main(ablation.resolve_config(overrides))

    args = [f"runs=[{run}]", "horizons=[1,2]", "max_steps=10", "planner.cem.num_candidates=16"]
    args += ["planner.cem.num_elites=4", "episodes=2"]
    out = tmp_path / "ablation"
    result = run_ablation([*args, f"out_dir={out}"])
    rows = result["rows"]
    assert [(r["variant"], r["k"]) for r in rows] == [
        ("policy", 0),
        ("model", 1),
        ("model", 2),
        ("oracle", 1),
        ("oracle", 2),
    ]
    policy_seeds = [e["start_seed"] for e in rows[0]["episodes"]]
    assert len(set(policy_seeds)) == 2  # two different start states ...
    for r in rows[1:]:  # ... and every variant from the same two (paired)
        assert [e["start_seed"] for e in r["episodes"]] == policy_seeds
        gain = (r["return"] - rows[0]["return"]) / abs(rows[0]["return"])
        assert r["gain"] == pytest.approx(gain)
    assert (out / "boots_ablation.png").stat().st_size > 1000 and (out / "table.md").is_file()
    assert result["title"] == "BOOTS-SAC on HalfCheetah: 1 run(s), 2 x 10-step episode(s)"
    # TensorBoard: one run per run directory, a tag per (dynamics, k), at the checkpoint's step
    runs_logged = {p.parent for p in (out / "tb").rglob("events.out.tfevents.*")}
    assert runs_logged == {out / "tb" / "summary", out / "tb" / "HalfCheetah-sac_boots-seed0/sac"}
    scalars = _scalars(out / "tb" / "HalfCheetah-sac_boots-seed0" / "sac")
    assert scalars["ablation/policy_return"] == [200]
    for tag in ("model_return", "model_gain", "oracle_return", "oracle_gain"):
        assert scalars[f"ablation/{tag}/k=1"] == scalars[f"ablation/{tag}/k=2"] == [200], tag
    assert scalars["planner/ms_per_action_model/k=2"] == [200]
    # hparams: what the run is and how BOOTS planned, with the ablation tags as metrics
    params, metrics = _hparams(out / "tb" / "HalfCheetah-sac_boots-seed0" / "sac")
    assert params["recipe"] == "boots_ablation" and params["trained_by"] == "sac_boots"
    assert params["env"] == "HalfCheetah" and params["seed"] == 0 and params["run"] == "sac"
    assert params["num_candidates"] == 16 and params["episodes"] == 2
    assert sorted(metrics) == sorted(
        ["ablation/policy_return"]
        + [
            f"ablation/{d}_{what}/k={k}"
            for d in ("model", "oracle")
            for what in ("return", "gain")
            for k in (1, 2)
        ]
    )
    assert set(metrics) <= set(scalars)
    summary_events = EventAccumulator(str(out / "tb" / "summary"))
    summary_events.Reload()
    with pytest.raises(KeyError):  # the summary holds no metrics, so it declares no hparams
        summary_events.PluginTagToContent("hparams")
    # two run directories of the same env, recipe and seed stay two TensorBoard runs
    twin = tmp_path / "sac_twin"
    shutil.copytree(run, twin)
    pair = tmp_path / "pair"
    one_cell = ["horizons=[1]", "dynamics=[model]", *args[2:], f"out_dir={pair}"]
    run_ablation([f"runs=[{run},{twin}]", *one_cell])
    runs_logged = {p.parent.name for p in pair.glob("tb/*/*/events.out.tfevents.*")}
    assert runs_logged == {"sac", "sac_twin"}
    with pytest.raises(ValueError, match=r"different folder names; shared: \['sac'\]"):
        run_ablation([f"runs=[{run},{tmp_path / 'other' / 'sac'}]", *one_cell])
    errors = json.loads((out / "results.json").read_text())["model_errors"]
    assert sorted((e["variant"], e["h"]) for e in errors) == [
        ("model", 1),
        ("model", 2),
        ("oracle", 1),
        ("oracle", 2),
    ]
    # the oracle reproduces the real trajectory (float32 observations), the model does not
    oracle_errors = [e for e in errors if e["variant"] == "oracle"]
    assert max(e["state_rms"] + e["reward_sum_mae"] for e in oracle_errors) < 1e-3
    assert min(e["state_rms"] for e in errors if e["variant"] == "model") > 1e-3
    again = run_ablation([*args, f"out_dir={out}2"])
    # every variant starts from the same seeded states: the evaluation is reproducible
    assert [r["return"] for r in again["rows"]] == [r["return"] for r in rows]
    merged = run_ablation([f"merge=[{out}/results.json,{out}2/results.json]", f"out_dir={out}3"])
    assert len(merged["rows"]) == 2 * len(rows)
    assert merged["title"].endswith("2 x 10-step episode(s)")  # the merged runs', not defaults
    model_k1 = next(s for s in merged["summary"] if (s["variant"], s["k"]) == ("model", 1))
    assert model_k1["runs"] == 2 and model_k1["episodes"] == 4
    assert model_k1["difference_low"] <= model_k1["difference"] <= model_k1["difference_high"]
    policy = next(s for s in merged["summary"] if s["variant"] == "policy")
    assert policy["runs"] == 1  # the same run evaluated twice counts once
    with pytest.raises(ValueError, match="config.json"):
        run_ablation([f"runs={tmp_path}"])
    empty = tmp_path / "no_checkpoint"  # a run whose checkpoints are gone: one line, no traceback
    empty.mkdir()
    (empty / "config.json").write_text((run / "config.json").read_text())
    with pytest.raises(ValueError, match="without an intact checkpoint"):
        run_ablation([f"runs=[{empty}]", f"out_dir={out}7"])
    # BOOTS along training: the checkpoint written at 100 env steps, not the newest (200)
    early_args = [f"runs=[{run}]", "horizons=[1]", "dynamics=[model]", "max_steps=10"]
    # (and BOOTS planning compiled, under bf16 autocast, with kept elites, all recorded per row)
    early_args += [f"out_dir={out}4", "checkpoint_frames=100", "planner.autocast=bfloat16"]
    early = run_ablation([*early_args, "planner.compile=true", "planner.cem.keep_elites=3"])
    assert {
        (r["run"], r["frames"], r["autocast"], r["compile"], r["keep_elites"])
        for r in early["rows"]
    } == {("sac@100", 100, "bfloat16", True, 3)}
    assert rows[0]["keep_elites"] == 2  # the run's (the smoke preset's eval.planner.cem)
    with pytest.raises(
        ValueError, match=r"merged with .*keep_elites must be None or in .* = \[0, 4\], got 5"
    ):
        ablation.resolve_config([*args, f"out_dir={out}6", "planner.cem.keep_elites=5"])
    with pytest.raises(ValueError, match=r"'keep_elites' has moved: give planner.cem.keep_elites="):
        ablation.resolve_config([*args, "keep_elites=5"])
    with pytest.raises(ValueError, match=r"planner: unknown config key 'cem.keep'"):
        ablation.resolve_config([*args, "planner.cem.keep=5"])
    assert math.isfinite(early["rows"][-1]["return"])
    assert rows[0]["frames"] == 200 and rows[0]["autocast"] == "float32"
    assert rows[0]["compile"] is False  # the smoke preset's eval.planner.compile
    with pytest.raises(ValueError, match=r"checkpoint_frames=150: .* \[100, 200\]"):
        run_ablation([*args, "checkpoint_frames=150"])

    # resume (the default): an ablation stopped or extended in the same out_dir keeps its
    # finished cells and evaluates only the new ones (here k = 3)
    extended = run_ablation([*args[:1], "horizons=[1,2,3]", *args[2:], f"out_dir={out}"])
    assert [(r["variant"], r["k"]) for r in extended["rows"]] == [
        *[(r["variant"], r["k"]) for r in rows],
        ("model", 3),
        ("oracle", 3),
    ]
    assert [r["return"] for r in extended["rows"][:5]] == [r["return"] for r in rows]
    fresh = run_ablation([*args[:1], "horizons=[3]", *args[2:], f"out_dir={out}5"])
    assert [r["return"] for r in extended["rows"][5:]] == [r["return"] for r in fresh["rows"][1:]]
    unchanged = run_ablation([*args, f"out_dir={out}"])  # every cell done: nothing reruns
    assert unchanged["rows"] == extended["rows"]
    with pytest.raises(ValueError, match=r"other settings \(max_steps: 10 -> 11\)"):
        run_ablation([*args[:2], "max_steps=11", *args[3:], f"out_dir={out}"])
    restarted = run_ablation([*args, f"out_dir={out}", "resume=false"])
    assert len(restarted["rows"]) == 5
    kept = json.loads((out / "results.previous.json").read_text())["rows"]
    assert kept == extended["rows"]  # the earlier results are kept aside, not lost


def test_paper_scale_script_commands_resolve():
    """The GPU script's training commands name real presets and keys (checked by the recipe)."""
    import os
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "recipes" / "paper_scale_mbsac.sh"
    env = {**os.environ, "DRY_RUN": "1", "DEVICE": "cpu"}
    out = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, check=True)
    commands = out.stdout.strip().splitlines()
    assert len(commands) == 10  # 2 envs x 5 seeds
    recipe = load_recipe("mbsac_boots")
    for line in commands:
        argv = line.split()[2:]
        cfg = recipe.resolve_config(argv)
        assert cfg.total_frames == 400_000 and cfg.env in ("Humanoid", "Ant")


def test_paper_scale_script_end_to_end_on_a_tiny_budget(tmp_path):
    """The whole GPU script (train, per-run ablations, merge) with smoke-sized runs on CPU."""
    import os
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "recipes" / "paper_scale_mbsac.sh"
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "DEVICE": "cpu",
        "SEEDS": "0 1",
        "ENVS": "ant",
        "OUT": str(tmp_path),
        "TRAIN_EXTRA": "preset=smoke total_frames=150 eval.boots=false",
        "HORIZONS": "1,2",
        "MODEL_STEPS": "4",
        "ORACLE_STEPS": "3",
    }
    subprocess.run(["bash", str(script)], env=env, check=True, capture_output=True, timeout=600)
    expected = {"model": {"policy", "model"}, "oracle": {"policy", "model", "oracle"}}
    for kind, variants in expected.items():
        merged = json.loads((tmp_path / f"ablation_ant_{kind}" / "results.json").read_text())
        assert {r["run"] for r in merged["rows"]} == {"mbsac_ant_s0", "mbsac_ant_s1"}
        assert {r["variant"] for r in merged["rows"]} == variants


@pytest.mark.slow
def test_headline_boots_script_writes_one_data_file_per_checkpoint(tmp_path):
    """``recipes/headline_boots.sh`` on a smoke MBSAC run named like the headline's: a data file
    for each checkpoint that exists (100, 200), none for one not written yet (300)."""
    import os
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    run = tmp_path / "mbsac_humanoid_s0"
    recipe = load_recipe("mbsac_boots")
    recipe.main(recipe.resolve_config(["preset=smoke", f"run_dir={run}", "eval.boots=false"]))
    results = tmp_path / "results"
    results.mkdir()
    env = {
        **os.environ, "OUT": str(tmp_path), "SEEDS": "0", "FRAMES": "100 200 300",
        "PYTHON": sys.executable, "RESULTS": str(results), "EPISODES": "2", "MAX_STEPS": "10",
    }  # fmt: skip
    done = subprocess.run(
        ["bash", "recipes/headline_boots.sh"], cwd=repo, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "has no checkpoint at 300 env steps yet" in done.stdout
    files = sorted(p.name for p in results.iterdir())
    assert files == ["boots_mbsac_humanoid_100.json", "boots_mbsac_humanoid_200.json"]
    rows = json.loads((results / files[1]).read_text())["rows"]
    assert {(r["variant"], r["k"], r["frames"]) for r in rows} == {
        ("policy", 0, 200),
        ("model", 4, 200),
    }
    assert all(len(r["episodes"]) == 2 for r in rows)


def test_plan_errors_measure_what_the_model_promises_against_the_oracle(tmp_path):
    """``plan_errors=true``: per k, the executed candidate and the policy's own actions scored
    through the model and the oracle. With the oracle as the "model" nothing can flatter the
    planner: promised = delivered gain exactly, and the plan is no worse than the policy."""
    from boots_trl.envs import OracleDynamics, make_mujoco_env
    from boots_trl.experiments.ablation import compare_plans, policy_states
    from boots_trl.experiments.ablation_config import AblationConfig
    from boots_trl.planners import CEMConfig, PlannerConfig
    from boots_trl.training import load_run
    from boots_trl.training.boots_eval import make_boots_planner, oracle_next_observation

    sac = load_recipe("sac_boots")
    run_dir = tmp_path / "sac"
    sac.main(sac.resolve_config(["preset=smoke", f"run_dir={run_dir}", "eval.boots=false"]))
    ablation = load_recipe("boots_ablation")
    out = tmp_path / "ablation"
    args = [f"runs=[{run_dir}]", "horizons=[1,2]", "max_steps=10", "planner.cem.num_candidates=16"]
    args += ["planner.cem.num_elites=4", "episodes=1"]
    result = ablation.main(
        ablation.resolve_config([*args, "plan_errors=true", "dynamics=[model]", f"out_dir={out}"])
    )
    plans = json.loads((out / "results.json").read_text())["plan_errors"]
    assert [p["k"] for p in plans] == [1, 2] and all(p["states"] == 10 for p in plans)
    for p in plans:  # the definitions hold in the data file
        assert math.isclose(p["promised_gain"] - p["delivered_gain"], p["flattery"], abs_tol=1e-3)
    assert "gain promised / delivered" in (out / "table.md").read_text()
    assert result["rows"]
    # a results.json written before plan_errors existed resumes (the key held its default)
    older = tmp_path / "older"
    run_ablation = ablation.main
    run_ablation(ablation.resolve_config([*args, f"out_dir={older}"]))
    payload = json.loads((older / "results.json").read_text())
    del payload["config"]["plan_errors"]
    # ... and so does one whose planner settings were keys of their own ("" / 0: the run's)
    del payload["config"]["planner"]
    payload["config"].update(num_candidates=16, num_elites=4, num_iterations=0, method="")
    payload["config"].update(keep_elites=None, compile=None, autocast="")
    (older / "results.json").write_text(json.dumps(payload))
    again = run_ablation(ablation.resolve_config([*args, f"out_dir={older}"]))
    assert again["rows"] == payload["rows"]
    with pytest.raises(ValueError, match="plan_errors=true compares the learned model"):
        ablation.resolve_config([*args, "plan_errors=true", "dynamics=[oracle]"])

    run = load_run(run_dir)
    env = make_mujoco_env("HalfCheetah", sim_state=False, max_episode_steps=10)
    oracle = oracle_next_observation(OracleDynamics("HalfCheetah", sim_state_key=None))
    cem = CEMConfig(num_candidates=16, num_elites=4, keep_elites=4)
    settings = dataclasses.replace(
        run.cfg.eval, planner=PlannerConfig(horizon=2, cem=cem, compile=False)
    )
    planners = [
        make_boots_planner("HalfCheetah", env, run.agent, oracle, settings, 0.99, 0)
        for _ in range(2)
    ]
    states = policy_states(AblationConfig(max_steps=10), env, run.agent.actor)
    exact = compare_plans(*planners, states)
    assert exact["flattery"] == 0.0 and exact["promised_gain"] == exact["delivered_gain"]
    assert exact["plan_error"] == 0.0 and exact["promised_gain"] >= 0.0
