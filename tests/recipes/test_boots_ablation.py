"""Smoke tests of recipes/boots_ablation.py on tiny SAC runs: paired variants,
TensorBoard, merge and resume, plan errors, a freshly fit ensemble."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from boots_trl import stats
from tests.conftest import load_recipe
from tests.events import _hparams, _layout, _scalars, _shown_first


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
        defined = stats.gain_is_defined([[e["return"] for e in rows[0]["episodes"]]])
        assert r["gain"] == (pytest.approx(gain) if defined else None)
    assert (out / "boots_ablation.png").stat().st_size > 1000 and (out / "table.md").is_file()
    assert result["title"] == "BOOTS-SAC on HalfCheetah: 1 run(s), 2 x 10-step episode(s)"
    # TensorBoard: one run per run directory, named <Env>__<recipe>__s<seed>(__<folder> when
    # the folder is not so named), one line per quantity against k (the step)
    runs_logged = {p.parent for p in (out / "tb").rglob("events.out.tfevents.*")}
    name = "HalfCheetah__sac_boots__s0__sac"
    assert runs_logged == {out / "tb" / "summary", out / "tb" / name}
    scalars = _scalars(out / "tb" / name)
    assert scalars["ablation/policy_return"] == [0, 1, 2]  # k = 0, then a reference line
    tags = ("model_return", "oracle_return") + (("model_gain", "oracle_gain") if defined else ())
    for tag in tags:  # no gain is logged over a policy within noise of zero
        assert scalars[f"ablation/{tag}"] == [1, 2], tag
    assert scalars["ablation/ms_per_action_model"] == scalars["ablation/ms_per_action_oracle"]
    assert not [tag for tag in scalars if "k=" in tag]  # no card of one dot per (dynamics, k)
    (charts,) = _layout(out / "tb" / name).values()
    assert charts == {
        "return against k: policy, BOOTS (model), BOOTS (oracle)": [
            "^ablation/policy_return$", "^ablation/model_return$", "^ablation/oracle_return$"
        ],
        "BOOTS gain over the policy against k (fraction: 0.1 = +10%)": [
            "^ablation/model_gain$", "^ablation/oracle_gain$"
        ],
        "ms per planned action against k": [
            "^ablation/ms_per_action_model$", "^ablation/ms_per_action_oracle$"
        ],
    }  # fmt: skip
    charted = {p.strip("^$") for chart in charts.values() for p in chart}
    assert charted - (
        {"ablation/model_gain", "ablation/oracle_gain"} if not defined else set()
    ) <= set(scalars)
    # hparams: what the run is (shown first) and how BOOTS planned, the tags as metrics
    params, metrics = _hparams(out / "tb" / name)
    assert params["recipe"] == "boots_ablation" and params["trained_by"] == "sac_boots"
    assert params["env"] == "HalfCheetah" and params["seed"] == 0 and params["run"] == "sac"
    assert params["num_candidates"] == 16 and params["episodes"] == 2
    assert params["frames"] == 200 and params["horizons"] == "[1, 2]"
    assert _shown_first(out / "tb" / name) == ["env", "frames", "run", "seed", "trained_by"]
    assert sorted(metrics) == sorted(
        ["ablation/policy_return"]
        + [f"ablation/{d}_{what}" for d in ("model", "oracle") for what in ("return", "gain")]
    )
    assert set(metrics) - {m for m in metrics if "_gain" in m and not defined} <= set(scalars)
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
    runs_logged = {p.parent.name for p in pair.glob("tb/*/events.out.tfevents.*")}
    assert runs_logged == {"summary", f"{name}", f"{name}_twin"}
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
    # the same cells evaluated twice to the same returns: merged, each is kept once
    merged = run_ablation([f"merge=[{out}/results.json,{out}2/results.json]", f"out_dir={out}3"])
    assert [r["return"] for r in merged["rows"]] == [r["return"] for r in rows]
    assert merged["title"].endswith("2 x 10-step episode(s)")  # the merged runs', not defaults
    model_k1 = next(s for s in merged["summary"] if (s["variant"], s["k"]) == ("model", 1))
    assert model_k1["runs"] == 1 and model_k1["episodes"] == 2
    assert model_k1["difference_low"] <= model_k1["difference"] <= model_k1["difference_high"]
    # a merged file merged again: its sources one level deep, beside the new one's
    k3 = run_ablation([args[0], "horizons=[3]", "dynamics=[model]", *args[2:], f"out_dir={out}_k3"])
    remerged = tmp_path / "remerged"
    again = run_ablation([f"merge=[{out}3/results.json,{out}_k3/results.json]",
                          f"out_dir={remerged}"])  # fmt: skip
    assert {(r["variant"], r["k"]) for r in again["rows"]} == {
        (r["variant"], r["k"]) for r in [*rows, *k3["rows"]]}  # fmt: skip
    assert len(again["rows"]) == len(rows) + 1  # k = 3's policy is the one already in
    sources = json.loads((remerged / "results.json").read_text())["provenance"]["sources"]
    assert len(sources) == 3 and not any("sources" in s for s in sources)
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
    before = json.loads((out / "results.json").read_text())["provenance"]
    extended = run_ablation([*args[:1], "horizons=[1,2,3]", *args[2:], f"out_dir={out}"])
    assert [(r["variant"], r["k"]) for r in extended["rows"]] == [
        *[(r["variant"], r["k"]) for r in rows],
        ("model", 3),
        ("oracle", 3),
    ]
    assert [r["return"] for r in extended["rows"][:5]] == [r["return"] for r in rows]
    # the kept cells' provenance stays on record beside the new one (the page lists both)
    from boots_trl.report.data import commands_of

    recorded = json.loads((out / "results.json").read_text())["provenance"]
    assert recorded["resumed_from"] == [before] and len(commands_of(recorded)) == 2
    fresh = run_ablation([*args[:1], "horizons=[3]", *args[2:], f"out_dir={out}5"])
    assert [r["return"] for r in extended["rows"][5:]] == [r["return"] for r in fresh["rows"][1:]]
    unchanged = run_ablation([*args, f"out_dir={out}"])  # every cell done: nothing reruns
    assert unchanged["rows"] == extended["rows"]
    copied = tmp_path / "copied"  # a copied ablation resumes where it was
    shutil.copytree(out, copied)
    assert run_ablation([*args, f"out_dir={copied}"])["rows"] == extended["rows"]
    with pytest.raises(ValueError, match=r"other settings \(max_steps: 10 -> 11\)"):
        run_ablation([*args[:2], "max_steps=11", *args[3:], f"out_dir={out}"])
    restarted = run_ablation([*args, f"out_dir={out}", "resume=false"])
    assert len(restarted["rows"]) == 5
    assert "resumed_from" not in json.loads((out / "results.json").read_text())["provenance"]
    kept = json.loads((out / "results.previous.json").read_text())["rows"]
    assert kept == extended["rows"]  # the earlier results are kept aside, not lost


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
    assert payload.pop("kind") == "boots_ablation" and payload.pop("schema_version") > 0
    del payload["config"]["plan_errors"]  # an older file: no kind, no schema_version, ...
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


def test_the_ablation_plans_with_a_fresh_ensemble_fit_on_a_run(tmp_path):
    from tests.conftest import load_recipe

    sac = load_recipe("sac_boots")
    run = tmp_path / "sac"
    sac.main(sac.resolve_config(["preset=smoke", f"run_dir={run}", "eval.boots=false"]))
    ablation = load_recipe("boots_ablation")
    args = [f"runs=[{run}]", "horizons=[1]", "dynamics=[model]", "max_steps=5"]
    args += ["planner.cem.num_candidates=8", "planner.cem.num_elites=2", "model_kind=ensemble"]
    args += ["refit_steps=5"]
    result = ablation.main(ablation.resolve_config([*args, f"out_dir={tmp_path / 'abl'}"]))
    policy, boots = result["rows"]
    assert boots["model_kind"] == "ensemble" and math.isfinite(boots["return"])
    with pytest.raises(ValueError, match="refit_steps >= 1"):
        ablation.resolve_config([f"runs=[{run}]", "model_kind=ensemble"])
