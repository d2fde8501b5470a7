"""The results page (`boots_trl/report/`) is what its data files give: no hand-typed number
survives; every section is a context computed from data and a template."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from boots_trl.compat import upgrade_data_file
from boots_trl.config import ConfigError
from boots_trl.report import ReportConfig, first_difference, render, run
from boots_trl.report.templating import render_template

ROOT = Path(__file__).resolve().parents[2]
WHERE = {"results_dir": str(ROOT / "docs" / "results"), "figures": "figures"}


def loaded(results: dict[str, dict]) -> dict[str, dict]:
    """Test payloads as the page loads them (upgraded: each with its kind)."""
    return {name: upgrade_data_file(data, name) for name, data in results.items()}


def section_text(module, template: str, results: dict[str, dict]) -> str:
    """One section of the page rendered from ``results``."""
    return render_template(template, module.context(loaded(results), WHERE))


def test_no_line_of_the_committed_page_outside_a_table_is_over_300_characters():
    """Prose is wrapped; table rows and commands (indented code lines, copied as they are)
    may run longer."""
    page = (ROOT / "docs" / "results.md").read_text().splitlines()
    long = [(n, len(line)) for n, line in enumerate(page, 1)
            if not line.startswith(("|", "    ")) and len(line) > 300]  # fmt: skip
    assert long == []


def test_no_python_string_of_the_report_package_holds_a_verdict_sentence():
    """Verdicts are worded in templates, from a rule the template states."""
    import ast

    words = ("agrees", "Agrees", "is above", "is below", "we believe", "so we", "Verdict")
    for path in (ROOT / "boots_trl" / "report").rglob("*.py"):
        tree = ast.parse(path.read_text())
        docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                      if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
                      and node.body and isinstance(node.body[0], ast.Expr)}  # fmt: skip
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if id(node) not in docstrings:
                    assert not any(w in node.value for w in words), (path.name, node.value)


def test_no_absolute_machine_path_in_docs():
    import re

    machine = re.compile(r"/(?:work|tmp|root|home)/")
    for path in (ROOT / "docs").rglob("*"):
        if path.suffix in {".md", ".json"}:
            assert not machine.search(path.read_text()), path.relative_to(ROOT)


def test_a_data_file_of_an_unknown_kind_or_a_newer_schema_is_refused_in_one_line(tmp_path):
    (tmp_path / "odd.json").write_text(json.dumps({"kind": "odd", "schema_version": 1}))
    with pytest.raises(ConfigError, match=r"odd.json: kind='odd' is not a data file the"):
        render(tmp_path)
    (tmp_path / "odd.json").write_text(json.dumps({"kind": "toy_boots", "schema_version": 9}))
    with pytest.raises(ConfigError, match=r"newer boots_trl \(schema_version 9"):
        render(tmp_path)
    (tmp_path / "odd.json").write_text(json.dumps({"what": 1}))
    with pytest.raises(ConfigError, match="no 'kind' and not the shape of any data file"):
        render(tmp_path)


def test_committed_results_page_is_what_the_data_files_give():
    result = run(
        ReportConfig(
            results_dir=str(ROOT / "docs" / "results"), page=str(ROOT / "docs" / "results.md"),
            check=True,
        )
    )  # fmt: skip
    assert result["checked"]


def test_check_names_the_first_line_that_differs(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "docs" / "results", results)
    page = tmp_path / "results.md"
    run(ReportConfig(results_dir=str(results), page=str(page), figures=False))
    text = page.read_text()
    assert "8.9% +- 0.9%" in text  # the T = 11 RAND share, from q_complexity.json
    tampered = text.replace("8.9% +- 0.9%", "9.9% +- 0.9%", 1)
    page.write_text(tampered)
    with pytest.raises(ConfigError, match=r"line \d+: the page has\n.*9\.9%"):
        run(ReportConfig(results_dir=str(results), page=str(page), check=True))
    # a changed data file changes the page
    data = (results / "q_complexity.json").read_text()
    (results / "q_complexity.json").write_text(data.replace('"fraction": 0.089', '"fraction": 0.5'))
    assert "50.0% +- 0.9%" in render(results)
    assert first_difference("a\nb", "a\nb") is None
    assert first_difference("a\nb\nc", "a\nb") == "the page has 2 lines, the data give 3"
    with pytest.raises(ConfigError, match="no data files"):
        run(ReportConfig(results_dir=str(tmp_path / "none")))


def test_an_ablation_data_file_becomes_a_paired_table_and_a_figure(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "docs" / "results", results)
    for committed in [*results.glob("boots_*.json"), *results.glob("*_boots_*.json")]:
        committed.unlink()  # only the ablation file made here

    def row(run, variant, k, returns):
        episodes = [
            {"start_seed": 10_000 + j, "return": r, "length": 300} for j, r in enumerate(returns)
        ]
        return {
            "run": run, "identity": "HalfCheetah-sac_boots-seed0", "frames": 30_000,
            "variant": variant, "k": k, "episodes": episodes, "return": sum(returns) / 3,
            "method": "cem_noise", "keep_elites": 50,
        }  # fmt: skip

    rows = [
        row("s0", "policy", 0, [100.0, 200.0, 300.0]),
        row("s1", "policy", 0, [150.0, 250.0, 350.0]),
        row("s0", "oracle", 4, [150.0, 260.0, 330.0]),
        row("s1", "oracle", 4, [200.0, 280.0, 400.0]),
    ]
    payload = {
        "config": {"max_steps": 300, "episodes": 3, "refit_steps": 0},
        "rows": rows,
        "summary": [],
        "provenance": {"command": "python recipes/boots_ablation.py ...", "commit": "abc"},
    }
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    page = render(results)
    line = next(li for li in page.splitlines() if li.startswith("| oracle | 4 |"))
    # n = 2 runs x 3 starts; paired differences 50, 60, 30, 50, 30, 50: mean 45
    assert "| 2 x 3 |" in line and "+45 [" in line and line.endswith("| above the policy |")
    assert "+- 0.9%" in page and "`boots_test.json`" in page
    # the heading says the cap under 1000 steps and that no bundle backs the rows
    assert "### HalfCheetah-sac_boots-seed0 at 30k env steps, 300-step episodes (earlier " in page
    figures = tmp_path / "figures"
    run(
        ReportConfig(
            results_dir=str(results), page=str(tmp_path / "p.md"), figures_dir=str(figures)
        )
    )
    assert (figures / "results" / "boots_test.png").stat().st_size > 1000
    # an ablation of Humanoid MBSAC runs belongs to the headline's section, not this one
    for r in rows:
        r["identity"] = "Humanoid-mbsac_boots-seed0"
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    page = render(results)
    headline = page.index("## BOOTS-MBSAC beats MBPO on Humanoid")
    assert page.index("### Humanoid-mbsac_boots-seed0 at 30k env steps") > headline
    assert "**Not measured at today's defaults yet.**" in page[:headline]
    plan = {
        "run": "s0", "k": 4, "states": 32, "model_plan": 30.0, "model_policy": 20.0,
        "oracle_plan": 24.0, "oracle_policy": 21.0, "promised_gain": 10.0,
        "delivered_gain": 3.0, "flattery": 7.0, "plan_error": 6.0, "policy_error": -1.0,
    }  # fmt: skip
    payload["plan_errors"] = [plan]
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    assert "| 4 | 1 x 32 | 30.0 / 24.0 | 20.0 / 21.0 | +10.0 / +3.0 | +7.0 |" in render(results)


COMMITTED_REFERENCES = json.loads((ROOT / "docs/results/public_references.json").read_text())


def test_the_headline_table_orders_checkpoints_by_env_steps_beside_public_mbpo(tmp_path):
    """One row per headline data file, sorted by env steps (not by file name: 100k after
    50k), with public MBPO where it was published at that step."""
    from boots_trl.report.figures import plot_headline
    from boots_trl.report.sections import headline

    def data(frames: list[int], policy: float, boots: float) -> dict:
        rows = []
        for seed, f in enumerate(frames):
            for variant, k, value in (("policy", 0, policy), ("model", 4, boots)):
                episodes = [{"start_seed": 10_000 + j, "return": value, "length": 100}
                            for j in range(5)]  # fmt: skip
                rows.append({"run": f"s{seed}", "identity": f"Humanoid-mbsac_boots-seed{seed}",
                             "frames": f, "variant": variant, "k": k, "episodes": episodes,
                             "return": value})  # fmt: skip
        return {"rows": rows, "summary": [], "config": {}, "provenance": {}}

    results = {
        "public_references": COMMITTED_REFERENCES,
        "h_100k": data([100_000, 100_000], 500, 2000),
        "h_150k": data([154_100, 150_150], 600, 1800),
        "h_50k": data([50_000, 50_000], 400, 500),
    }
    text = section_text(headline, "headline.md.j2", results)
    lines = [li for li in text.splitlines() if li.startswith("| ") and "(`h_" in li]
    assert [line.split("`")[1] for line in lines] == ["h_50k", "h_100k", "h_150k"]
    kept = "| not kept (earlier replicate) |"  # the rows name no bundle
    # public MBPO, then DHMBPO (published at 300k only), then whether the agents are kept
    assert lines[1].endswith("| 542 | - " + kept) and lines[0].endswith("| - | - " + kept)
    assert "150.15k / 154.1k" in lines[2] and lines[2].endswith("| - | - " + kept)
    assert (  # beside each return: mean episode length / forward distance (not recorded)
        "| 2 x 5 | 500 x 5 | 500 [500, 500] | 100 / - | 2000 [2000, 2000] | 100 / - "
        "| +1500 [+1500, +1500] "
        "| +300% [+300, +300] | 1.00 | 2 of 2 (s0 +1500, s1 +1500) |" in lines[1]
    )
    # the verdict: each single-step checkpoint with a public MBPO number, CI above / around /
    # below MBPO's published mean; mixed-step files (150.15k / 154.1k) are not compared
    only_mixed = {"h_150k": results["h_150k"], "public_references": COMMITTED_REFERENCES}
    assert "No checkpoint" in section_text(headline, "headline.md.j2", only_mixed)
    results["h_200k"] = data([200_000, 200_000], 900, 3000)
    verdict = " ".join(section_text(headline, "headline.md.j2", results).split())
    verdict = verdict[verdict.index("**Verdict") : verdict.index("The comparison with MBPO")]
    earlier = "env steps (earlier replicate), BOOTS-MBSAC's"
    two = "(start-state interval, n = 2 x 5)"  # under 3 seeds: the start states resampled
    assert f"At 100k {earlier} 2000 [2000, 2000] {two} is **above**" in verdict
    assert f"At 200k {earlier} 3000 [3000, 3000] {two} is **below**" in verdict
    assert "is above MBPO on 0 of 2 seeds and beats MBSAC on 2 of 2" in verdict
    assert "150" not in verdict
    # the figure: one point per file for MBSAC and BOOTS-MBSAC, public MBPO beside them
    fig = plot_headline(loaded(results), tmp_path / "headline.png")
    series = {bars.get_label(): bars.lines[0] for bars in fig.axes[0].containers}
    earlier = " (earlier replicate)"  # rows that name no bundle: drawn faded, labelled so
    assert list(series["MBSAC (policy)" + earlier].get_ydata()) == [400, 500, 600, 900]
    assert list(series["BOOTS-MBSAC, k = 4" + earlier].get_xdata()) == [50, 100, 152.125, 200]
    assert (tmp_path / "headline.png").stat().st_size > 0


def test_the_mbpo_verdict_resamples_seeds_once_three_were_evaluated():
    """Three seeds, two far above public MBPO (4991 at 300k) and one below: the start-state
    interval (runs fixed) lies above MBPO, the run-level one (seeds resampled) does not, and
    the verdict needs both: level, above on 2 of 3 seeds."""
    from boots_trl.report.sections import headline

    rows = []
    for seed, boots in enumerate((6000.0, 6100.0, 4000.0)):
        for variant, k, value in (("policy", 0, 3000.0), ("model", 4, boots)):
            episodes = [{"start_seed": 10_000 + j, "return": value + j, "length": 1000}
                        for j in range(5)]  # fmt: skip
            rows.append({"run": f"s{seed}", "identity": f"Humanoid-mbsac_boots-seed{seed}",
                         "frames": 300_000, "variant": variant, "k": k, "episodes": episodes,
                         "return": value, "agent": f"docs/results/agents/h-s{seed}"})  # fmt: skip
    results = {
        "public_references": COMMITTED_REFERENCES,
        "h_300k": {"rows": rows, "summary": [], "config": {}, "provenance": {}},
    }
    (point,) = headline.headline_points(loaded(results))
    assert point["boots"]["return_low"] > 4991  # the start-state interval alone: "above"
    assert point["verdict_interval"]["over_seeds"] and point["versus_mbpo"] == 0
    verdict = " ".join(section_text(headline, "headline.md.j2", results).split())
    assert "(start-state interval, n = 3 x 5; run-level [" in verdict
    assert "]) is **level with** public MBPO's 4991" in verdict
    assert "it is above MBPO on 2 of 3 seeds and beats MBSAC on 3 of 3" in verdict


def test_humanoid_sac_files_get_the_boots_sac_table_with_public_sac_not_the_mbsac_one(tmp_path):
    """A Humanoid SAC ablation is the headline section's second table (BOOTS-SAC vs SAC, public
    SAC at its step, its reading by the paired interval's side); never a row of the MBSAC table
    or a generic ablation subsection."""
    from boots_trl.report.sections import ablations, headline

    def data(recipe: str, frames: int, policy: float, boots: float) -> dict:
        rows = []
        for seed in range(3):
            for variant, k, value in (("policy", 0, policy), ("model", 4, boots + seed)):
                episodes = [{"start_seed": 10_000 + j, "return": value + j, "length": 100,
                             "x_distance": 0.1} for j in range(5)]  # fmt: skip
                rows.append({"run": f"s{seed}", "identity": f"Humanoid-{recipe}-seed{seed}",
                             "frames": frames, "variant": variant, "k": k,
                             "episodes": episodes, "return": value})  # fmt: skip
        return {"rows": rows, "summary": [], "config": {}, "provenance": {}}

    results = {"public_references": COMMITTED_REFERENCES,
               "m_100k": data("mbsac_boots", 100_000, 600, 1200),
               "s_100k": data("sac_boots", 100_000, 400, 380)}  # fmt: skip
    assert headline.headline_agent(loaded(results)["s_100k"]) == "SAC"
    text = section_text(headline, "headline.md.j2", results)
    rows = {li.split("`")[1]: li for li in text.splitlines() if li.startswith("| 100k (`")}
    assert set(rows) == {"m_100k", "s_100k"}
    public_sac = COMMITTED_REFERENCES["sac"]["Humanoid"]
    at_100k = [e["returns"]["100000"] for e in public_sac if "100000" in e["returns"]]
    assert rows["s_100k"].endswith(f"| {at_100k[0]} | 542 | - | not kept (earlier replicate) |")
    assert "| BOOTS-SAC vs SAC" not in text and "| SAC | length / x distance | BOOTS-SAC |" in text
    reading = " ".join(text[text.index("**BOOTS-SAC vs SAC") :].split())
    assert "At 100k env steps (3 x 5) BOOTS-SAC is **below** SAC: -19 [" in reading
    assert "better on 0 of 3 seeds" in reading
    assert "| 100k | BOOTS-SAC | earlier replicate | 100 |" in text  # what its return is made of
    assert ablations.context(loaded(results), WHERE)["ablations"] == []
    from boots_trl.report.figures import plot_headline

    fig = plot_headline(loaded(results), tmp_path / "headline.png")
    series = {bars.get_label(): bars.lines[0] for bars in fig.axes[0].containers}
    bundled = " (bundled agents)"
    assert list(series["BOOTS-SAC, k = 4" + bundled].get_xdata()) == [97]  # beside MBSAC's
    assert list(series["SAC (policy)" + bundled].get_ydata()) == [402]


EVAL_CONFIG = {"interval": 10_000, "episodes": 3, "max_steps": 1000}


def test_sac_settings_runs_become_a_table_of_variants_with_paired_differences():
    """HalfCheetah SAC runs are grouped by their stored SAC settings (ours first), averaged
    over seeds with each seed shown, and differenced against ours seed by seed."""
    from boots_trl.report.sections import sac_settings

    def run(seed, returns, **sac):
        evals = [{"frames": 10_000 * (i + 1), "policy_return": r, "stochastic_return": r - 1}
                 for i, r in enumerate(returns)]  # fmt: skip
        config = {"sac": {"lr": 3e-4, **sac}, "eval": EVAL_CONFIG}
        return {"run": f"r{seed}", "recipe": "sac_boots", "env": "HalfCheetah", "seed": seed,
                "total_frames": 20_000, "frames": 20_000, "wall_seconds": 600.0,
                "evals": evals, "config": config}  # fmt: skip

    runs = [
        run(1, [400.0, 900.0], qvalue_lr=1e-3, alpha_lr=1e-3, actor_update_every=2),
        run(0, [10.0, 20.0]),
        run(1, [30.0, 60.0], qvalue_lr=None),
        run(0, [100.0, 700.0], qvalue_lr=1e-3, alpha_lr=1e-3, actor_update_every=2),
    ]
    results = {"sac": {"kind": "training_curves", "runs": runs}}
    text = section_text(sac_settings, "sac_settings.md.j2", results)
    table = [li for li in text.splitlines() if li.startswith("| ")]
    assert table[2].startswith(
        "| ours: lr 0.0003 for all, actor every update | 2 (0, 1) | 20 (10, 30)"
    )
    assert table[3] == (
        "| critic / alpha lr 0.001 / 0.001 + 2 actor steps every 2 updates | 2 (0, 1) "
        "| 250 (100, 400) | 800 (700, 900) | 10 min | 33 |"
    )
    assert "+760 (n = 2: seed 0 +680, seed 1 +840)" in " ".join(text.split())


def test_each_env_of_sac_settings_gets_a_subsection_with_the_final_ci_from_episodes():
    """SAC-settings files of two envs become two subsections (HalfCheetah first), each with
    its own command (the variants' overrides) and, from the stored episode returns, the
    final evaluation's mean over seeds x episodes with a stratified-bootstrap CI."""
    from boots_trl.report.sections import sac_settings
    from boots_trl.report.sections.sac_settings import final_estimates

    def run(env, seed, episodes, **sac):
        returns = [sum(episodes) / len(episodes)]
        evals = [{"frames": 10_000, "policy_return": returns[0], "stochastic_return": 0.0,
                  "policy_episodes": episodes}]  # fmt: skip
        config = {"sac": {"lr": 3e-4, **sac}, "eval": EVAL_CONFIG}
        return {"run": f"{env}{seed}", "recipe": "sac_boots", "env": env, "seed": seed,
                "total_frames": 10_000, "frames": 10_000, "wall_seconds": 60.0,
                "evals": evals, "config": config}  # fmt: skip

    cleanrl = dict(qvalue_lr=1e-3, alpha_lr=1e-3, actor_update_every=2)
    hopper = [run("Hopper", 0, [1.0, 2.0, 3.0]), run("Hopper", 1, [5.0, 5.0, 5.0]),
              run("Hopper", 0, [10.0, 10.0, 10.0], **cleanrl),
              run("Hopper", 1, [20.0, 20.0, 20.0], **cleanrl)]  # fmt: skip
    cheetah = [run("HalfCheetah", 0, [7.0, 7.0, 7.0])]
    results = {
        "sac_hopper": {"kind": "training_curves", "runs": hopper},
        "sac_cheetah": {"kind": "training_curves", "runs": cheetah},
    }
    text = section_text(sac_settings, "sac_settings.md.j2", results)
    assert text.index("### HalfCheetah") < text.index("### Hopper")
    hopper_text = text[text.index("### Hopper") :]
    assert "env=hopper total_frames=10000" in hopper_text
    overrides = "sac.qvalue_lr=0.001 sac.alpha_lr=0.001 sac.actor_update_every=2"
    assert f"as it is (ours), with `{overrides}`" in " ".join(hopper_text.split())
    final = final_estimates(hopper)["variants"]
    # ours: seeds' episodes (1, 2, 3) and (5, 5, 5): mean 3.5; the CI stays inside the data
    assert final[0]["variant"] == "ours: lr 0.0003 for all, actor every update"
    assert (final[0]["seeds"], final[0]["episodes"]) == (2, 3) and final[0]["value"] == 3.5
    assert 2 <= final[0]["low"] <= 3.5 <= final[0]["high"] <= 5
    # the cleanrl runs have constant episodes per seed: the CI is the point (15)
    assert "actor steps every 2 updates: 15 [15, 15] (n = 2 x 3)" in " ".join(hopper_text.split())
    assert final_estimates([{**r, "evals": [{"frames": 10_000}]} for r in hopper]) is None


def test_public_sac_numbers_appear_only_at_steps_the_runs_were_evaluated_at():
    """The public SAC line names each source and gives its numbers at the runs' own steps."""
    from boots_trl.report.sections.sac_settings import public_references, public_sac

    references = public_references(loaded({"public_references": COMMITTED_REFERENCES}))
    found = public_sac("Hopper", [10_000, 100_000], references)
    assert [p["source"].split()[0] for p in found][:2] == ["fuyw/jrlzoo", "thu-ml/tianshou"]
    assert found[0]["at"] == [(100_000, 1269)]  # not 50k: the runs were not evaluated there
    assert public_sac("Hopper", [10_000], references) == []
    assert (20_000, 2641) in public_sac("HalfCheetah", [20_000], references)[1]["at"]
    assert public_sac("Ant", [100_000], references) == []
    assert public_references({}) == {"sac": {}, "model_based": {"Humanoid": {}, "Ant": {}}}
    assert set(references["model_based"]["Humanoid"]) == {"MBPO", "DHMBPO"}
    assert references["model_based"]["Ant"]["MBPO"]["returns"][100_000] == 1616


def test_the_ablation_shortfall_names_what_the_files_cover_and_what_they_leave_out():
    """The 'falls short' paragraph is written from the ablation files: each one's agent, env,
    budget and episode cap, then the envs, agents and sweeps that none of them has."""
    from boots_trl.report.sections.ablations import coverage, covered_once

    def ablation(env, frames, cap, ks):
        rows = [{"recipe": "sac_boots", "frames": frames, "max_steps": cap, "variant": "model",
                 "k": k, "run": f"s{seed}"} for k in ks for seed in (0, 1)]  # fmt: skip
        return {"rows": rows, "config": {"max_steps": cap},
                "run_configs": {"r": {"config": {"env": env}}}}  # fmt: skip

    files = [ablation("HalfCheetah", 30_000, 300, [1, 2]), ablation("Hopper", 100_000, 1000, [4])]
    covered = [coverage(f) for f in files]
    context = {"ablations": [], "covered": covered, "swept": any(c["swept"] for c in covered),
               "has_mbsac": False, "missing_envs": ["Walker2d", "Ant"]}  # fmt: skip
    text = " ".join(render_template("shortfall.md.j2", context).split())
    assert (
        "SAC on HalfCheetah at 30k env steps (2 seeds, 300-step episodes); SAC on Hopper at 100k"
        in text
    )
    assert "SAC on Walker2d, Ant; MBPO" in text
    assert "horizon sweeps" not in text  # HalfCheetah's file sweeps k
    twin = ablation("Hopper", 100_000, 1000, [4])  # retrained runs beside an earlier replicate
    assert covered_once([*files, twin]) == covered


def test_a_headline_checkpoint_gets_its_own_subsection_only_when_it_adds_to_the_table():
    """A k = 4 learned-model file is all in the headline table; other horizons, the oracle or
    the plan-error diagnosis earn it a subsection of its own."""
    from boots_trl.report.sections.headline import adds_to_headline_table

    policy = {"variant": "policy", "k": 0}
    k4 = {"variant": "model", "k": 4}
    assert not adds_to_headline_table({"rows": [policy, k4]})
    assert adds_to_headline_table({"rows": [policy, k4, {"variant": "model", "k": 1}]})
    assert adds_to_headline_table({"rows": [policy, k4, {"variant": "oracle", "k": 4}]})
    assert adds_to_headline_table({"rows": [policy, k4], "plan_errors": [{"k": 4}]})
    assert adds_to_headline_table({"rows": [policy, k4], "model_fits": [{"refit_steps": 9}]})
    short = [{**row, "max_steps": 300} for row in (policy, k4)]  # the k = 16 sweep's episodes
    assert adds_to_headline_table({"rows": short})


def test_a_file_of_300_step_episodes_is_no_row_of_the_headline_table():
    """The table's returns are full-length episodes (MBPO's too): a file whose episodes stop
    at 300 steps (the k = 16 sweep) is left out of it, whatever its k = 4 row says."""
    from boots_trl.report.sections import headline

    def data(max_steps: int) -> dict:
        rows = []
        for seed in range(2):
            for variant, k in (("policy", 0), ("model", 4), ("model", 16)):
                episodes = [{"start_seed": 10_000 + j, "return": 100.0 + k + j, "length": 300}
                            for j in range(5)]  # fmt: skip
                rows.append({"run": f"s{seed}", "identity": f"Humanoid-mbsac_boots-seed{seed}",
                             "frames": 200_000, "variant": variant, "k": k, "episodes": episodes,
                             "return": 100.0 + k, "max_steps": max_steps})  # fmt: skip
        return {"rows": rows, "summary": [], "config": {}, "provenance": {}}

    results = {"public_references": COMMITTED_REFERENCES, "h_300": data(300)}
    assert headline.headline_points(loaded(results)) == []
    results["h_full"] = data(1000)
    assert [p["name"] for p in headline.headline_points(loaded(results))] == ["h_full"]


def test_a_refit_model_file_is_a_subsection_evaluated_from_run_directories_not_a_table_row():
    """BOOTS-SAC with the model refit on the run's replay is not a cell of the table (which
    plans with each run's model as trained, re-evaluable from bundles): it gets a subsection
    saying it was evaluated from run directories, not labelled an earlier replicate."""
    from boots_trl.report.sections import headline

    rows = []
    for seed in range(3):
        for variant, k, value in (("policy", 0, 600.0), ("model", 4, 640.0 + seed)):
            episodes = [{"start_seed": 10_000 + j, "return": value + j, "length": 120,
                         "x_distance": 0.2} for j in range(5)]  # fmt: skip
            rows.append({"run": f"s{seed}", "identity": f"Humanoid-sac_boots-seed{seed}",
                         "frames": 100_000, "variant": variant, "k": k,
                         "episodes": episodes, "return": value, "method": "cem_noise",
                         "keep_elites": 13, "num_candidates": 128,
                         "num_iterations": 5})  # fmt: skip
    refit = {"rows": rows, "summary": [], "config": {"max_steps": 1000}, "provenance": {},
             "model_fits": [{"run": f"s{s}", "refit_steps": 20_000} for s in range(3)]}  # fmt: skip
    results = {"public_references": COMMITTED_REFERENCES, "s_100k_refit": refit}
    assert headline.headline_points(loaded(results), "SAC") == []
    text = " ".join(section_text(headline, "headline.md.j2", results).split())
    assert "(`s_100k_refit`)" not in text  # no table row
    assert "### Humanoid-sac_boots-seed0, Humanoid-sac_boots-seed1" in text
    assert "refit 20000 more steps" in text
    assert "evaluated from the training runs' directories" in text
    assert "earlier replicate and cannot be re-evaluated" not in text
    # beside the table's (no-refit) file at the same step, the reading gives both
    results["s_100k"] = {**refit, "model_fits": []}
    text = " ".join(section_text(headline, "headline.md.j2", results).split())
    assert "| 100k (`s_100k`) |" in text and "(`s_100k_refit`) |" not in text
    assert (
        "With the model fit 20000 more Adam steps on each run's replay buffer before planning "
        "(`refit_steps=20000`, the subsection `s_100k_refit` below; the same agents and starts), "
        "at 100k env steps (3 x 5) BOOTS-SAC is **above** SAC: +41 [" in text
    )


def test_a_bundled_data_file_gives_the_command_that_reevaluates_its_cells():
    from boots_trl.report.sections.ablations import reevaluate_command

    agent = "docs/results/agents/humanoid-mbsac-s0-100k"
    rows = [
        {"variant": "policy", "k": 0, "agent": agent, "num_episodes": 5, "max_steps": 1000},
        {"variant": "model", "k": 4, "agent": agent, "num_episodes": 5, "max_steps": 1000},
    ]
    data = {"rows": rows, "config": {"episodes": 2, "max_steps": 10, "planner": []}}
    assert reevaluate_command(data) == (
        "python recipes/boots_ablation.py runs=[docs/results/agents/humanoid-mbsac-s0-100k] "
        "horizons=[4] dynamics=[model] episodes=5 max_steps=1000 planner.cem.search=paper"
    )  # rows that did not record their search were measured with the authors' 500 x 5
    rows[1].update(num_candidates=128, num_iterations=5, num_elites=13, keep_elites=13)
    assert reevaluate_command(data).endswith(
        " planner.cem.num_candidates=128 planner.cem.num_iterations=5 planner.cem.num_elites=13"
        " planner.cem.keep_elites=13"
    )
    rows.insert(1, {**rows[1], "k": 1})  # a k sweep: a comparison table's cell is k = 4
    assert "horizons=[1]" in reevaluate_command(data)
    assert "horizons=[4]" in reevaluate_command(data, k=4)
    data["rows"] = [{**row, "agent": None} for row in rows]
    assert reevaluate_command(data) is None


def test_commands_on_the_page_carry_no_machine_paths():
    from boots_trl.provenance import portable_command, portable_paths

    assert (
        portable_command(
            "python /work/runs/code/recipes/planner_frontier.py runs=[/work/runs/sac_s0,"
            "docs/results/agents/x] out_dir=/tmp/abl"
        )
        == "python recipes/planner_frontier.py runs=[RUNS/sac_s0,docs/results/agents/x] "
        "out_dir=RUNS/abl"
    )
    assert portable_paths({"a": ["/work/x/docs/results/agents/b"], "n": 3}) == {
        "a": ["docs/results/agents/b"],
        "n": 3,
    }


def test_a_recorded_command_pastes_back_into_a_shell_as_the_words_that_ran(monkeypatch):
    """Hydra's normalised ``planner=['cem.search=fast']`` is recorded (and shown, also from
    records written before) in double quotes, so bash passes the same words back."""
    import subprocess
    import sys

    from boots_trl.provenance import recipe_command, shown_command

    def words(command: str) -> list[str]:  # what bash hands the program, one per line
        out = subprocess.run(["bash", "-c", f"printf '%s\\n' {command}"], capture_output=True,
                             text=True, check=True).stdout  # fmt: skip
        return out.splitlines()

    argv = ["recipes/boots_ablation.py", "runs=[/work/r/s0]", "planner=['cem.search=fast']",
            "note=a \"b\" $x", "hydra.searchpath=[file:///x]"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    recorded = recipe_command()
    assert words(recorded) == ["python", *argv[:-1]]
    old_record = "python recipes/boots_ablation.py runs=[/work/r/s0] planner=['cem.search=fast']"
    assert words(shown_command(old_record)) == [
        "python", "recipes/boots_ablation.py", "runs=[RUNS/s0]", "planner=['cem.search=fast']"
    ]  # fmt: skip
    assert shown_command(shown_command(old_record)) == shown_command(old_record)  # quoted stays


def test_a_variant_walks_only_farther_than_a_fall_and_at_least_a_metre_per_1000_steps():
    from boots_trl.report.sections.headline import made_of

    def walks(length: int, metres: float) -> bool:
        episode = {"return": 5.0 * length, "length": length, "x_distance": metres}
        return made_of([{"variant": "policy", "k": 0, "episodes": [episode]}], "policy", 0)["walks"]

    assert not walks(100, 0.55)  # a short episode that falls forward
    assert walks(550, 1.47) and not walks(1000, 0.95) and walks(1000, 1.0)
    assert not walks(3000, 2.5)  # farther than a fall, but under 1 m per 1000 steps


def test_publish_recomputes_a_stale_summary_and_refuses_a_file_without_rows(tmp_path, capsys):
    """A results.json summarised by an older boots_trl (no seed means) is published with the
    summary its rows give today, so the page's check passes; a file that is no ablation's
    results (no rows) is one line and exit 2, nothing written."""
    from boots_trl.report import publish
    from boots_trl.report.data import stale_summary

    source = json.loads((ROOT / "docs/results/humanoid_sac_boots_100k.json").read_text())
    for entry in source["summary"]:
        entry.pop("seed_returns")
    assert "seed_returns" in stale_summary("old", source)
    (tmp_path / "old.json").write_text(json.dumps(source))
    target = tmp_path / "docs" / "new.json"
    assert publish.main([str(tmp_path / "old.json"), str(target)]) == 0
    assert stale_summary("new", json.loads(target.read_text())) is None
    del source["rows"]
    (tmp_path / "bad.json").write_text(json.dumps(source))
    assert publish.main([str(tmp_path / "bad.json"), str(tmp_path / "bad_out.json")]) == 2
    assert "no list 'rows'" in capsys.readouterr().err
    assert not (tmp_path / "bad_out.json").exists()


def test_the_agents_table_names_the_data_files_that_cite_each_shipped_bundle():
    """Each committed bundle's row names the data files whose rows evaluate it, or says no
    table cites it yet (a bundle committed as soon as training wrote it); the total beside the
    budget."""
    from boots_trl.report.data import load_results
    from boots_trl.report.sections import agents

    committed = agents.context(load_results(WHERE["results_dir"]), WHERE)
    cited = {b["name"]: b["cited_by"] for b in committed["bundles"]}
    assert "humanoid_sac_boots_100k" in cited["humanoid-sac-s0-100k"]
    assert "humanoid_sac_boots_100k" not in cited["humanoid-mbsac-s0-100k"]
    text = section_text(agents, "agents.md.j2", {})  # no data files: no bundle cited
    lines = [li for li in text.splitlines() if li.startswith("| `humanoid-sac-s0-100k`")]
    assert lines and lines[0].endswith("| no table yet |")
    assert "MB (of 100 MB) |" in text


def test_a_seed_whose_bundles_come_from_two_training_runs_is_named_under_the_table(tmp_path):
    """Seed 0's 50k and 100k bundles do not record their run, its 200k one does: two runs,
    said under the table; seed 2's three bundles share one start: not named."""
    from boots_trl.report.sections import headline

    def bundle(name: str, seed: int, frames: int, started: str | None) -> None:
        folder = tmp_path / "agents" / name
        folder.mkdir(parents=True)
        meta = {"format": 1, "frames": frames}
        if started:
            meta["run_started"] = started
        (folder / "config.json").write_text(json.dumps({"config": {"seed": seed}, "bundle": meta}))

    points = []
    for frames, tag in ((50_000, "50k"), (100_000, "100k"), (200_000, "200k")):
        bundle(f"h-s0-{tag}", 0, frames, "2026-12-24 00:22 UTC" if tag == "200k" else None)
        bundle(f"h-s2-{tag}", 2, frames, "2026-12-23 18:29 UTC")
        points.append({"kept": True, "bundles": [f"h-s0-{tag}", f"h-s2-{tag}"]})
    points.append({"kept": True, "bundles": ["h-s1-400k"]})  # not shipped: nothing to tell
    several = headline.seeds_from_several_runs(points, str(tmp_path))
    assert several == [{"seed": 0, "runs": [
        {"started": "2026-12-24 00:22 UTC", "frames": [200_000]},
        {"started": "not recorded", "frames": [50_000, 100_000]},
    ]}]  # fmt: skip
    context = headline.context(loaded({"public_references": COMMITTED_REFERENCES}), WHERE)
    two_seeds = several + [{**several[0], "seed": 1}]
    text = " ".join(
        render_template("headline.md.j2", {**context, "several_runs": two_seeds}).split()
    )
    assert (
        "Seed 0's bundled agents come from 2 training runs: 200k from the run started "
        "2026-12-24 00:22 UTC; 50k, 100k from a run that did not record its start. Seed 1's" in text
    )


def test_bundled_checkpoints_on_fewer_than_three_seeds_are_named_under_the_verdict():
    """200k on seed 2 alone is named (its interval cannot see seeds); 100k on 3 seeds and an
    earlier replicate on 2 are not."""
    from boots_trl.report.data import load_results
    from boots_trl.report.sections import headline

    def checkpoint(kept: bool, frames: int, seeds: list[int]) -> dict:
        over_seeds = len(seeds) >= 3  # the run-level interval exists
        return {"kept": kept, "frames": [frames], "seeds": seeds,
                "verdict_interval": {"over_seeds": over_seeds}}  # fmt: skip

    points = [checkpoint(True, 100_000, [0, 1, 2]), checkpoint(False, 200_000, [0, 1]),
              checkpoint(True, 200_000, [2])]  # fmt: skip
    under = headline.under_three_seeds(points)
    assert under == [{"frames": [200_000], "seeds": [2]}]
    committed = headline.context(load_results(WHERE["results_dir"]), WHERE)
    text = " ".join(
        render_template("headline.md.j2", {**committed, "under_three_seeds": under}).split()
    )
    assert "Fewer than three seeds so far: at 200k env steps, seed 2 (their intervals" in text


def test_the_horizon_reading_compares_each_k_with_k4_from_the_same_starts():
    """`fig:ablation-horizon`: k = 1 far above k = 4 on both seeds reads better; k = 8 above
    and below k = 4 from start to start (by +1 on one seed, -1 on the other) reads level; a
    file without k = 4 adds no reading."""
    import re

    from boots_trl.report.sections import headline

    spread = {0: [-50.0, -20.0, 0.0, 20.0, 45.0], 1: [-45.0, -20.0, 0.0, 20.0, 50.0]}
    rows = []
    for seed in (0, 1):
        for variant, k in (("policy", 0), ("model", 1), ("model", 4), ("model", 8)):
            value = {0: [800.0] * 5, 1: [1500.0 + j for j in range(5)], 4: [1000.0] * 5,
                     8: [1000.0 + d for d in spread[seed]]}[k]  # fmt: skip
            episodes = [{"start_seed": 10_000 + j, "length": 1000, "return": value[j]}
                        for j in range(5)]  # fmt: skip
            mean = sum(e["return"] for e in episodes) / 5
            rows.append({"run": f"s{seed}", "identity": f"Humanoid-mbsac_boots-seed{seed}",
                         "frames": 200_000, "variant": variant, "k": k, "episodes": episodes,
                         "return": mean, "agent": f"docs/results/agents/h-s{seed}"})  # fmt: skip

    def rendered(rows: list[dict]) -> str:  # the committed page's section, these horizons
        results = {"h_200k": {"rows": rows, "summary": [], "config": {}, "provenance": {}}}
        horizons = headline.horizon_points(loaded(results))
        context = headline.context(loaded({"public_references": COMMITTED_REFERENCES}), WHERE)
        page = render_template("headline.md.j2", {**context, "horizons": horizons})
        return " ".join(page.split())

    text = rendered(rows)
    reading = (
        r"BOOTS-MBSAC at 200k env steps \(2 x 5, episodes of up to 1000 steps, `h_200k`\): "
        r"k = 1 is \*\*better than\*\* k = 4, \+502 \[\+501, \+503\] \(better on 2 of 2 seeds: "
        r"s0 \+502, s1 \+502\); k = 8 is \*\*level with\*\* k = 4, \+0 \[-\d+, \+\d+\] "
        r"\(better on 1 of 2 seeds: s0 -1, s1 \+1\)\."
    )
    assert re.search(reading, text), text[text.index("Planning horizon") :][:700]
    assert "Planning horizon" not in rendered([r for r in rows if r["k"] in (0, 4)])


def test_a_retired_bundle_is_listed_with_its_restore_command_and_its_rows_say_so(tmp_path):
    """The agents table counts only shipped bundles; retired ones get their own table with the
    git command from their recorded path; the headline labels the rows citing one."""
    from boots_trl.report.sections import agents

    folder = tmp_path / "agents"
    (folder / "h-s0").mkdir(parents=True)
    (folder / "h-s0" / "config.json").write_text(json.dumps({"bundle": {"frames": 100_000}}))
    entry = {"commit": "a" * 40, "path": "docs/results/agents/h-s1", "frames": 50_000,
             "size": 5_000_000, "run_started": None, "reason": "size budget"}  # fmt: skip
    (folder / "retired.json").write_text(json.dumps({"h-s1": entry}))
    results = {"f": {"rows": [{"agent": "docs/results/agents/h-s1"}]}}
    context = agents.context(results, {"results_dir": str(tmp_path)})
    assert [b["name"] for b in context["bundles"]] == ["h-s0"]
    assert context["total"] == (folder / "h-s0" / "config.json").stat().st_size
    text = render_template("agents.md.j2", context)
    assert (
        "| `h-s1` | 50000 | 5.0 MB | - | size budget | "
        f"`git checkout {'a' * 12} -- docs/results/agents/h-s1` | `f` |" in text
    )


def test_a_verdict_needs_the_run_level_interval_to_agree_where_there_is_one():
    """One rule for every reading: the start-state interval's side, kept with 3 or more seeds
    only where the run-level interval lies on the same side (the 200k k = 2 sweep: start-state
    [+28, +261] but run-level [-1, +265] reads level)."""
    from boots_trl.report.sections.ablations import paired_side, verdict_side

    assert verdict_side((28, 261), None) == 1  # two seeds: no run-level interval
    assert verdict_side((28, 261), (-1, 265)) == 0
    assert verdict_side((28, 261), (5, 265)) == 1
    assert verdict_side((-19, -9), (-32, 3)) == 0
    assert verdict_side((-10, 40), (5, 30)) == 0  # the run-level side alone is not enough
    row = {"difference_low": 4593.0, "difference_high": 4825.0,
           "run_difference_low": 4556.0, "run_difference_high": 4856.0}  # fmt: skip
    assert paired_side(row, offset=3323) == 1 and paired_side(row, offset=4600) == 0
    assert paired_side({"difference_low": -5.0, "difference_high": -1.0}) == -1


def test_each_seed_s_difference_is_labelled_by_its_own_row_in_any_row_order():
    from boots_trl.report.sections.ablations import summary_rows

    rows = []
    for seed, gain in ((2, 30.0), (0, -10.0), (1, 5.0)):  # not in seed order
        for variant, k, value in (("policy", 0, 100.0), ("model", 4, 100.0 + gain)):
            episodes = [{"start_seed": 10_000 + j, "length": 10, "return": value + j}
                        for j in range(3)]  # fmt: skip
            rows.append({"run": f"r{seed}", "identity": f"Hopper-sac_boots-seed{seed}",
                         "frames": 1000, "variant": variant, "k": k, "episodes": episodes,
                         "return": value + 1})  # fmt: skip
    (boots,) = [s for s in summary_rows(rows) if s["variant"] == "model"]
    assert boots["by_seed"] == [
        {"seed": "s2", "difference": 30.0}, {"seed": "s0", "difference": -10.0},
        {"seed": "s1", "difference": 5.0},
    ]  # fmt: skip


def test_ant_files_get_their_own_section_read_against_public_mbpo_on_ant(tmp_path):
    """MBSAC and SAC ablations on Ant are the Ant section's tables (public MBPO on Ant beside
    them, BOOTS against its agent and BOOTS-MBSAC against MBPO by the one rule), never rows of
    the Humanoid headline or a generic ablation subsection; with no Ant file, no section."""
    from boots_trl.report.sections import ablations, headline

    def data(recipe: str, frames: int, policy: float, boots: float) -> dict:
        rows = []
        for seed in range(2):
            for variant, k, value in (("policy", 0, policy), ("model", 4, boots + 10 * seed)):
                episodes = [{"start_seed": 10_000 + j, "return": value + j, "length": 400,
                             "x_distance": 2.0} for j in range(5)]  # fmt: skip
                rows.append({"run": f"s{seed}", "identity": f"Ant-{recipe}-seed{seed}",
                             "frames": frames, "variant": variant, "k": k, "episodes": episodes,
                             "return": value,
                             "agent": f"docs/results/agents/a-s{seed}"})  # fmt: skip
        return {"rows": rows, "summary": [], "config": {"episodes": 5, "max_steps": 1000},
                "provenance": {}}  # fmt: skip

    results = {"public_references": COMMITTED_REFERENCES,
               "a_100k": data("mbsac_boots", 100_000, 900, 1200),
               "a_200k": data("mbsac_boots", 200_000, 4000, 4600),
               "as_200k": data("sac_boots", 200_000, 700, 650)}  # fmt: skip
    assert headline.headline_points(loaded(results)) == []  # not Humanoid's
    assert ablations.context(loaded(results), WHERE)["ablations"] == []
    assert "Ant" not in ablations.context(loaded(results), WHERE)["missing_envs"]
    text = render_template("ant.md.j2", headline.ant_context(loaded(results), WHERE))
    rows = {li.split("`")[1]: li for li in text.splitlines() if li.startswith("| ") and "(`" in li}
    assert set(rows) == {"a_100k", "a_200k", "as_200k"}
    assert rows["a_100k"].endswith("| 1616 | bundled |")  # public MBPO on Ant at 100k
    assert "| 400 / +2.00 m |" in rows["a_100k"]  # length / x distance beside the return
    reading = " ".join(text[text.index("**Reading") :].split())
    assert "At 100k env steps (2 x 5) BOOTS-MBSAC is **above** MBSAC: +305 [" in reading
    assert "better on 2 of 2 seeds (s0 +300, s1 +310)" in reading
    assert "At 200k env steps (2 x 5) BOOTS-SAC is **below** SAC: -45 [" in reading
    assert "BOOTS-MBSAC's 1207 [1206, 1208] (n = 2 x 5) is **below** public MBPO's 1616" in reading
    assert "BOOTS-MBSAC's 4607 [4606, 4608] (n = 2 x 5) is **above** public MBPO's 4324" in reading
    assert "with fewer than three seeds the intervals resample start states only" in reading
    assert "runs=[docs/results/agents/a-s" in text  # the re-evaluate command
    assert "do not see" not in text  # the runs' configs name no hidden group
    results["a_100k"]["run_configs"] = {"s0": {"config": {"agent_ignored_groups": ["cfrc_ext"]}}}
    text = render_template("ant.md.j2", headline.ant_context(loaded(results), WHERE))
    assert "the actor and critics do not see cfrc_ext, where" in " ".join(text.split())
    only_humanoid = {"public_references": COMMITTED_REFERENCES}
    assert headline.ant_context(loaded(only_humanoid), WHERE) is None
    from boots_trl.report.figures import plot_headline

    fig = plot_headline(loaded(results), tmp_path / "ant.png", "Ant")
    series = {bars.get_label(): bars.lines[0] for bars in fig.axes[0].containers}
    assert list(series["BOOTS-MBSAC, k = 4 (bundled agents)"].get_ydata()) == [1207, 4607]
    assert fig.axes[0].get_title() == "Ant-v5: 2 seeds x 5 paired starts"


def test_the_ant_reading_says_what_the_returns_are_made_of_and_where_it_falls_short():
    """Forward reward per step survived and the episodes that end early, from the episodes'
    reward parts; "faster and falls sooner" only where both hold (10% faster is the bar); the
    shortfall against the paper's Ant panel only where BOOTS-MBSAC lies below MBSAC."""
    from boots_trl.report.sections import headline

    def episodes(length: int, forward: float, value: float, count: int = 5) -> list[dict]:
        return [{"start_seed": 10_000 + j, "return": value + j, "length": length,
                 "terminated": length < 1000, "x_distance": 1.0,
                 "reward_parts": {"forward": forward * length, "survive": float(length)}}
                for j in range(count)]  # fmt: skip

    committed = json.loads((ROOT / "docs/results/ant_mbsac_boots_100k.json").read_text())
    settings = {key: value for key, value in committed["rows"][-1].items()  # the planner's
                if key in ("method", "keep_elites", "num_candidates", "num_iterations",
                           "num_elites", "init_std", "action_init", "compile")}  # fmt: skip

    def data(boots_length: int, boots_forward: float, boots: float) -> dict:
        rows = [{**settings, "run": "s0", "identity": "Ant-mbsac_boots-seed0", "frames": 100_000,
                 "variant": variant, "k": k, "episodes": eps, "return": value,
                 "max_steps": 1000, "agent": "docs/results/agents/a-s0"}
                for variant, k, eps, value in (
                    ("policy", 0, episodes(1000, 2.0, 900.0), 900.0),
                    ("model", 4, episodes(boots_length, boots_forward, boots), boots))]  # fmt: skip
        return {"rows": rows, "summary": [], "config": {"episodes": 5, "max_steps": 1000},
                "provenance": {}}  # fmt: skip

    def reading(file: dict) -> str:
        results = {"public_references": COMMITTED_REFERENCES, "a_100k": file}
        text = render_template("ant.md.j2", headline.ant_context(loaded(results), WHERE))
        return " ".join(text.split())

    text = reading(data(300, 3.0, 400.0))
    assert "BOOTS-MBSAC earns 3.00 forward reward per step it stays up (MBSAC: 2.00)" in text
    assert "5 of its 5 episodes end before the 1000-step cap" in text
    assert "0 of MBSAC's: it moves faster and falls sooner" in text
    assert "BOOTS-MBSAC falls short of the paper's Ant panel, where BOOTS improves its" in text
    text = reading(data(300, 2.1, 400.0))  # under 10% faster: no trade read into it
    assert "0 of MBSAC's." in text and "moves faster" not in text
    assert "falls short" not in reading(data(1000, 2.0, 1500.0))  # above MBSAC
    assert "scored through the true dynamics" not in text  # no plan errors in the file
    plans = {"run": "s0", "states": 32, "model_plan": 0.0, "oracle_plan": 0.0,
             "model_policy": 0.0, "oracle_policy": 0.0}  # fmt: skip
    for promised, delivered, said in ((3.0, -1.0, "the gain BOOTS finds is the model's error"),
                                      (3.0, 1.0, "most of the gain BOOTS finds is the model's"),
                                      (3.0, 2.0, "do not explain the loss")):  # fmt: skip
        file = data(300, 3.0, 400.0)
        file["plan_errors"] = [{**plans, "k": k, "promised_gain": promised,
                                "delivered_gain": delivered, "flattery": promised - delivered}
                               for k in (1, 4)]  # fmt: skip
        assert said in reading(file)
    file = data(300, 3.0, 400.0)  # BOOTS through the oracle too: the model is what it lacks
    file["rows"].append({**file["rows"][1], "variant": "oracle",
                         "episodes": episodes(1000, 3.0, 3000.0)})  # fmt: skip
    text = reading(file)
    assert "BOOTS-MBSAC at 100k env steps scores 3002 [3001, 3003], +2100 [" in text
    assert "over MBSAC from the same starts (public MBPO: 1616): the critic plans well" in text


def test_the_plan_error_reading_says_when_the_gain_found_is_the_model_s_error():
    """Per k, the mean over runs of what the plan promises through the model and what the true
    dynamics give; "the model's error" only where the promise is not delivered at all."""
    from boots_trl.report.sections.ablations import ablation

    data = json.loads((ROOT / "docs/results/ant_mbsac_boots_100k.json").read_text())
    base = {key: value for key, value in data["plan_errors"][0].items()
            if not isinstance(value, float)}  # fmt: skip
    data["plan_errors"] = [
        {**base, "run": run, "k": k, "states": 32, "promised_gain": promised,
         "delivered_gain": delivered, "flattery": promised - delivered, "model_plan": 0.0,
         "oracle_plan": 0.0, "model_policy": 0.0, "oracle_policy": 0.0}
        for run, k, promised, delivered in (("a", 1, 2.0, 1.0), ("b", 1, 4.0, 2.0),
                                            ("a", 4, 3.0, -1.0), ("b", 4, 5.0, 0.0))
    ]  # fmt: skip
    text = " ".join(render_template("ablation.md.j2", {"a": ablation("x", data)}).split())
    assert "At k = 1 the plan promises +3.0 over the policy's own actions through the learned " \
           "model; the true dynamics give +1.5 (flattery +1.5)." in text  # fmt: skip
    assert "the true dynamics give -0.5 (flattery +4.5): the gain the search finds is the " \
           "model's error, not the env's." in text  # fmt: skip
    assert text.count("the model's error") == 1
    from boots_trl.report.sections.ablations import plan_verdict

    assert plan_verdict(3.0, -1.0) == plan_verdict(3.0, 0.0) == "model error"
    assert plan_verdict(3.0, 1.4) == "mostly model error"  # under half of the promise
    assert plan_verdict(3.0, 1.5) == "delivered" and plan_verdict(-1.0, 2.0) == "none promised"
