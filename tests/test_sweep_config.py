"""The sweep's configuration (no Ray needed): the prepared paper-scale MBPO sweep composes
into the authors' per-env settings, and bad overrides fail before anything starts."""

from __future__ import annotations

import pytest

from boots_trl.config import ConfigError
from tests.conftest import load_recipe


def test_mbpo_paper_sweep_dry_run_checks_every_trial(tmp_path):
    """``preset=mbpo_paper dry_run=true``: ten trials with MBPO's G and budgets, nothing run,
    checked on a CPU machine too (the preset names cuda: a dry run does not ask for it)."""
    recipe = load_recipe("sweep")
    cfg = recipe.resolve_config(["preset=mbpo_paper", "dry_run=true", f"sweep_dir={tmp_path}/s"])
    result = recipe.main(cfg)
    configs = {(c.env, c.seed): c for c in result["trial_configs"]}
    envs = ("HalfCheetah", "Hopper", "Walker2d", "Ant", "Humanoid")
    assert sorted(configs) == sorted((env, seed) for env in envs for seed in (0, 1))
    updates = {env: configs[env, 0].mbpo.updates_per_step for env in envs}
    assert updates == {"HalfCheetah": 40, "Hopper": 20, "Walker2d": 20, "Ant": 20, "Humanoid": 20}
    frames = {env: configs[env, 1].total_frames for env in envs}
    assert frames == {**dict.fromkeys(envs, 300_000), "Hopper": 125_000}
    for c in configs.values():
        assert c.device == "cuda" and c.eval.boots and c.model.kind == "ensemble"
        assert c.mbpo.rollout_batch_size == 100_000
    assert configs["Humanoid", 0].model.ensemble_hidden == 400
    assert not (tmp_path / "s").exists()  # a dry run writes nothing


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (['env_overrides=["walker2d:total_frames=5"]'], "env_overrides items"),
        (["env_overrides=[halfcheetah]"], "env_overrides items"),
        (['env_overrides=["halfcheetah:seed=3"]'], "may not set env, seed"),
        (['train_overrides=["sac.lrr=1"]'], "trial halfcheetah-seed0"),
        (['train_overrides=["total_frames=0"]'], "trial halfcheetah-seed0: total_frames"),
        (['ablation_overrides=["horizon=[4]"]'], "ablation_overrides"),
    ],
)
def test_bad_sweep_settings_fail_before_ray_naming_the_problem(tmp_path, overrides, message):
    recipe = load_recipe("sweep")
    with pytest.raises(ConfigError, match=message):
        cfg = recipe.resolve_config([*overrides, "dry_run=true", f"sweep_dir={tmp_path}"])
        recipe.main(cfg)


def test_env_overrides_replace_the_shared_value_for_that_env_only(tmp_path):
    recipe = load_recipe("sweep")
    cfg = recipe.resolve_config(
        [
            "envs=[halfcheetah,hopper]",
            "seeds=[0]",
            'train_overrides=["total_frames=3000","preset=smoke"]',
            'env_overrides=["hopper:total_frames=2000"]',
            "dry_run=true",
            f"sweep_dir={tmp_path}",
        ]
    )
    frames = {c.env: c.total_frames for c in recipe.main(cfg)["trial_configs"]}
    assert frames == {"HalfCheetah": 3000, "Hopper": 2000}
