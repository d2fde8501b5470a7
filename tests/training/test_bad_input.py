"""Bad input, one test per input class (config values, ablation inputs, merge inputs, output
paths, data files the report reads), each over its cases: every one is refused with one line
naming the problem before any work, and writes nothing; an output that would replace results
keeps them, numbered. A few cases run as real subprocesses: exit status 2 and one stderr line.

Here, beside the training tests, to share their finished smoke run (``finished_run``)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from boots_trl.config import ConfigError
from tests.conftest import load_recipe
from tests.training.helpers import _copy, _snapshot, _train

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ["preset=smoke", "eval.boots=false"]


def _files(root: Path) -> dict[str, str]:
    return _snapshot(root) if root.exists() else {}


def _row(run: str, variant: str, k: int, value: float, env: str = "HalfCheetah", frames=200):
    episodes = [{"start_seed": 10_000 + j, "return": value + j, "length": 10} for j in range(2)]
    return {
        "run": run, "identity": f"{env}-sac_boots-seed0", "recipe": "sac_boots", "frames": frames,
        "variant": variant, "k": k, "episodes": episodes, "return": value + 0.5, "max_steps": 10,
    }  # fmt: skip


def _results(path: Path, rows: list[dict], **config) -> Path:
    """A results.json an ablation would write (its summary aside), with ``rows``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"config": {"episodes": 2, "max_steps": 10, **config}, "rows": rows, "summary": []}
    path.write_text(json.dumps(payload))
    return path


def _cells(run: str, env: str = "HalfCheetah", frames: int = 200) -> list[dict]:
    return [_row(run, "policy", 0, 10.0, env, frames), _row(run, "model", 1, 12.0, env, frames)]


def _as_env(run_dir: Path, env: str) -> Path:
    """``run_dir`` relabelled as a run of ``env`` (config.json and checkpoints agree)."""
    from boots_trl.training.checkpoints import list_checkpoints, write_checksums

    for path in [run_dir / "config.json", *run_dir.glob("checkpoints/*/components/*config/*")]:
        payload = json.loads(path.read_text())
        (payload["config"] if "config" in payload else payload)["env"] = env
        path.write_text(json.dumps(payload))
    for checkpoint in list_checkpoints(run_dir / "checkpoints"):
        (checkpoint / "checksums.json").unlink()
        write_checksums(checkpoint)
    return run_dir


@pytest.mark.parametrize(
    ("recipe", "overrides", "message"),
    [
        ("sac_boots", ["env=hopper", "preset=halfcheetah"],
         "'preset=halfcheetah' has moved: give env=halfcheetah instead"),
        ("mbsac_boots", ["preset=halfcheetah_cpu"],
         "'preset=halfcheetah_cpu' has moved: give env=halfcheetah preset=cpu instead"),
        ("sac_boots", [*SMOKE, "buffer_size=16"], r"buffer_size=16 is below sac.batch_size=32"),
        ("sac_boots", [*SMOKE, "init_random_frames=200"],
         "init_random_frames=200 must be below total_frames=200"),
        ("sac_boots", ["eval.planner.model_members=3"], "eval.planner.model_members is set from"),
        ("sac_boots", ["eval.episodes=0"], "eval.episodes must be >= 1, got 0"),
        ("sac_boots", ["eval.boots_episodes=0"], r"eval.boots_episodes must be in \[1, eval."),
        ("sac_boots", ["eval.episodes=2", "eval.boots_episodes=3"],
         r"eval.boots_episodes must be in \[1, eval.episodes=2\]"),
        ("boots_ablation", ["horizons=[1,2,1]"], r"horizons must not repeat, got \[1, 2, 1\]"),
        ("toy_boots", ["seeds=[0,0]"], r"seeds must not repeat"),
        ("toy_boots", ["output_dir="], "output_dir must name a directory"),
        ("sac_boots", ["frames_per_batch=200000"], "frames_per_batch=200000 must be <= total_"),
        ("sac_boots", [f"seed={2**31}"], r"seed must be an int in \[0, 2\*\*31 - 1"),
        ("mbpo_boots", [f"seed={2**64}"], r"seed must be an int in \[0, 2\*\*31 - 1"),
        ("sac_boots", ["device=mps"], "device must be 'cpu' or 'cuda'"),
        ("sac_boots", ["device=meta"], "device must be 'cpu' or 'cuda'"),
        ("boots_ablation", [f"seed={2**32}"], r"seed must be an int in \[0, 2\*\*31 - 1"),
        ("boots_ablation", ["device=mps"], "device must be 'cpu' or 'cuda'"),
        ("toy_boots", [f"seeds=[0,{2**40}]"], r"seeds must be an int in \[0, 2\*\*31 - 1"),
        ("q_complexity", [f"seed={2**33}"], r"seed must be an int in \[0, 2\*\*31 - 1"),
        ("sweep", ["dry_run=true", 'ablation_overrides=["horizons=[0]"]'],
         r"ablation_overrides: horizons must be >= 1"),
        ("sweep", ["dry_run=true", 'ablation_overrides=["episodes=0"]'],
         "ablation_overrides: episodes must be >= 1"),
        ("sweep", ["dry_run=true", 'ablation_overrides=["planner.cem.num_elites=5000"]'],
         r"ablation_overrides: planner \(merged with trial halfcheetah-seed0.*num_elites"),
        ("sweep", ["dry_run=true", 'ablation_overrides=["planner.model_members=4"]'],
         "ablation_overrides: planner .*model_members is set from the model"),
    ],
)  # fmt: skip
def test_bad_config_values_are_one_line_before_anything_is_written(
    tmp_path, recipe, overrides, message
):
    module = load_recipe(recipe)
    before = _files(tmp_path)
    with pytest.raises(ConfigError, match=message):
        cfg = module.resolve_config(overrides)
        if recipe == "sweep":  # the dry run checks every trial and the ablation's overrides
            module.main(cfg)
    assert _files(tmp_path) == before


@pytest.mark.parametrize("case", ["further_trained", "two_envs", "two_checkpoints",
                                  "edited_config", "truncated_results", "pooled_envs"])  # fmt: skip
def test_ablation_inputs_that_would_mix_or_crash_are_refused_up_front(finished_run, tmp_path, case):
    ablation = load_recipe("boots_ablation")
    run = _copy(finished_run, tmp_path)  # tmp_path/run: checkpoints at 100 and 200 env steps
    out = tmp_path / "ablation"
    runs = [run]
    if case == "further_trained":  # the ablation's cells are of the checkpoint at 100 steps
        _results(out / "results.json", _cells("run", frames=100))
        message = "holds cells of run at 100 env steps, but its checkpoint is now at 200"
    elif case in ("two_envs", "pooled_envs"):
        runs.append(_as_env(_copy(finished_run, tmp_path / "other"), "Hopper"))
        (tmp_path / "other" / "run").rename(tmp_path / "other" / "hopper")
        runs[-1] = tmp_path / "other" / "hopper"
        message = r"the runs are of 2 envs \(HalfCheetah, Hopper\).*give pool=true"
    elif case == "two_checkpoints":
        early = shutil.copytree(run, tmp_path / "early")
        shutil.rmtree(early / "checkpoints" / "checkpoint-000000000200")
        runs.append(early)
        message = r"checkpoints at different env steps \(early at 100, run at 200\)"
    elif case == "edited_config":
        payload = json.loads((run / "config.json").read_text())
        payload["config"]["sac"]["actor_cells"] = [64, 64]
        (run / "config.json").write_text(json.dumps(payload))
        message = r"checkpoint-000000000200 was written with other settings \(sac.actor_cells"
        with pytest.raises(ConfigError, match="was config.json edited"):  # resumed with them
            _train(run, "resume=true", "total_frames=300", "sac.actor_cells=[64,64]")
    else:  # an earlier ablation killed mid-write of results.json by hand
        out.mkdir()
        (out / "results.json").write_text('{"config": {}, "rows": [{"run": "run", "vari')
        message = r"results.json cannot be read as an ablation's results.json \(truncated"
    before = {"run": _snapshot(run), "out": _files(out)}
    overrides = [f"runs=[{','.join(map(str, runs))}]", f"out_dir={out}", "horizons=[1]"]
    if case == "pooled_envs":  # asked for: accepted (the table says so, see the merge test)
        assert ablation.resolve_config([*overrides, "pool=true"]).pool
    else:
        with pytest.raises(ConfigError, match=message):
            ablation.resolve_config(overrides)
    assert {"run": _snapshot(run), "out": _files(out)} == before


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"rows": [', "cannot be read as an ablation's results.json"),
        ("\xff\xfe", "cannot be read as an ablation's results.json"),
        ("[1, 2]", "is not an ablation's results.json \\(no list 'rows'\\)"),
        ({"rows": [{"run": "a", "variant": "model", "k": 1}]}, "row 0 has no valid return"),
        ({"rows": [{"run": "a", "variant": "banana", "k": 1, "return": 1.0}]},
         "row 0 has no valid variant"),
        ({"rows": [{"run": "a", "variant": "policy", "k": 0, "return": 1, "episodes": 3}]},
         "row 0 has no valid episodes"),
        ({"rows": [], "provenance": "x"}, "'provenance' is not an object"),
        ({"rows": _cells("b", env="Hopper")}, r"the runs are of 2 envs \(HalfCheetah, Hopper\)"),
        ({"rows": _cells("b", frames=100)},
         r"checkpoints at different env steps \(a at 200, b at 100\)"),
    ],
)  # fmt: skip
def test_malformed_or_mixed_merge_inputs_are_one_line(tmp_path, content, message):
    ablation = load_recipe("boots_ablation")
    good = _results(tmp_path / "a" / "results.json", _cells("a"))
    bad = tmp_path / "b" / "results.json"
    bad.parent.mkdir()
    if isinstance(content, dict):
        bad.write_text(json.dumps(content))
    else:
        bad.write_bytes(content.encode("latin-1"))
    with pytest.raises(ConfigError, match=message):
        ablation.resolve_config([f"merge=[{good},{bad}]", f"out_dir={tmp_path / 'out'}"])
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "case",
    ["run_dir_below_a_file", "tb_a_file", "tb_read_only", "resume_smaller_total_frames",
     "ablation_out_dir_a_file", "curves_out_a_directory", "curves_out_exists",
     "toy_output_dir_a_file", "sweep_dir_a_file", "report_page_a_directory",
     "merge_into_results", "ablation_restarted_twice"],
)  # fmt: skip
def test_output_paths_are_checked_first_and_results_are_never_replaced(
    finished_run, tmp_path, monkeypatch, case
):
    run = _copy(finished_run, tmp_path)
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder")
    before = _snapshot(tmp_path)
    if case == "run_dir_below_a_file":
        with pytest.raises(ConfigError, match=r"a_file/run: .*a_file is a file, not a directory"):
            _train(a_file / "run")
    elif case in ("tb_a_file", "tb_read_only"):
        (run / "tb").mkdir()  # a run of the earlier layout: its events in <run_dir>/tb/
        for event in run.glob("events.out.tfevents.*"):
            event.rename(run / "tb" / event.name)
        if case == "tb_a_file":
            shutil.rmtree(run / "tb")
            (run / "tb").write_text("")
        else:  # chmod does not stop root: the check asks os.access, answered here for tb/
            access = os.access
            monkeypatch.setattr(os, "access", lambda p, m: Path(p).name != "tb" and access(p, m))
        before = _snapshot(tmp_path)
        with pytest.raises(ConfigError, match=r"run_dir=.*/run: its tb/ is not a writable folder"):
            _train(run, "resume=true", "total_frames=300")
    elif case == "resume_smaller_total_frames":  # config.json keeps the budget the run had
        with pytest.raises(ConfigError, match=r"total_frames=150, but the run in .* is at 200"):
            _train(run, "resume=true", "total_frames=150")
    elif case == "ablation_out_dir_a_file":
        with pytest.raises(ConfigError, match=r"out_dir=.*a_file is a file, not a directory"):
            load_recipe("boots_ablation").resolve_config([f"runs=[{run}]", f"out_dir={a_file}"])
    elif case.startswith("curves_out"):
        curves = load_recipe("training_curves")
        out = run if case == "curves_out_a_directory" else a_file
        message = "is a directory, not a file" if out == run else "already exists: give a new"
        with pytest.raises(ConfigError, match=message):
            curves.main(curves.resolve_config([f"runs=[{run}]", f"out={out}"]))
    elif case == "toy_output_dir_a_file":
        with pytest.raises(ConfigError, match=r"output_dir=.*a_file is a file, not a directory"):
            load_recipe("toy_boots").resolve_config(["budget=tiny", f"output_dir={a_file}"])
    elif case == "sweep_dir_a_file":
        with pytest.raises(ConfigError, match=r"sweep_dir=.*a_file is a file, not a directory"):
            load_recipe("sweep").resolve_config([f"sweep_dir={a_file}", "dry_run=true"])
    elif case == "report_page_a_directory":
        report = load_recipe("report")
        with pytest.raises(ConfigError, match=r"page=.*/run is a directory, not a file"):
            report.resolve_config([f"results_dir={ROOT / 'docs' / 'results'}", f"page={run}"])
    elif case == "merge_into_results":  # the out_dir's results.json is kept, numbered
        ablation = load_recipe("boots_ablation")
        a = _results(tmp_path / "a" / "results.json", _cells("a"))
        b = _results(tmp_path / "b" / "results.json", _cells("b", env="Hopper"))
        out = tmp_path / "out"
        first = _results(out / "results.json", _cells("first"))
        first_text = first.read_text()
        result = ablation.main(ablation.resolve_config([f"merge=[{a},{b}]", f"out_dir={out}",
                                                        "pool=true"]))  # fmt: skip
        assert len(result["rows"]) == 4
        assert (out / "results.previous.json").read_text() == first_text
        assert "Pooled (pool=true): envs HalfCheetah, Hopper" in (out / "table.md").read_text()
        second_text = (out / "results.json").read_text()
        ablation.main(ablation.resolve_config([f"merge=[{a}]", f"out_dir={out}"]))
        assert (out / "results.previous.json").read_text() == first_text
        assert (out / "results.previous-1.json").read_text() == second_text
        assert "Pooled" not in (out / "table.md").read_text()
        return
    else:  # resume=false twice in one out_dir: both earlier results stay
        from boots_trl.experiments.ablation import earlier_results

        cfg = load_recipe("boots_ablation").resolve_config(
            [f"runs=[{run}]", f"out_dir={tmp_path / 'out'}", "resume=false"]
        )
        texts = []
        for name in ("first", "second"):
            texts.append(_results(tmp_path / "out" / "results.json", _cells(name)).read_text())
            assert earlier_results(cfg)["rows"] == []
        kept = [tmp_path / "out" / f"results.previous{s}.json" for s in ("", "-1")]
        assert [p.read_text() for p in kept] == texts
        return
    assert _snapshot(tmp_path) == before  # nothing written, nothing replaced


def test_data_files_the_report_reads_are_checked(tmp_path):
    """An ablation data file's stored summary must be what its rows give (``check=true``);
    a file that is not JSON, not an object, or has a broken row is one line."""
    from boots_trl.report import ReportConfig, run

    results = tmp_path / "results"
    results.mkdir()
    data = results / "boots_sac_walker2d_50k.json"
    shutil.copy(ROOT / "docs" / "results" / data.name, data)
    page = tmp_path / "results.md"
    run(ReportConfig(results_dir=str(results), page=str(page), figures=False))
    check = ReportConfig(results_dir=str(results), page=str(page), check=True)
    assert run(check)["checked"]
    payload = json.loads(data.read_text())
    payload["summary"][1]["gain"] += 0.01  # edited by hand: the page (from rows) is unchanged
    data.write_text(json.dumps(payload))
    with pytest.raises(ConfigError, match=r"summary model k=1 gain is .*, its rows give"):
        run(check)
    del payload["rows"][3]["return"]
    data.write_text(json.dumps(payload))
    with pytest.raises(
        ConfigError, match=r"boots_sac_walker2d_50k.json: row 3 has no valid return"
    ):
        run(check)
    for text, message in (("[1]", "holds a JSON object, got list"), ('{"a": ', "not valid JSON")):
        data.write_text(text)
        with pytest.raises(ConfigError, match=message):
            run(check)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sac_boots", "env=hopper", "preset=halfcheetah"],
         "error: 'preset=halfcheetah' has moved: give env=halfcheetah instead"),
        (["sac_boots", "eval.episodes=0"], "error: eval.episodes must be >= 1, got 0"),
        (["boots_ablation", "merge=[broken.json]"], "error: merge: broken.json cannot be read"),
        (["training_curves", "runs=[x]", "out=."], "error: out=. is a directory, not a file"),
    ],
)  # fmt: skip
def test_the_command_line_answers_bad_input_with_one_line_and_exit_2(tmp_path, argv, message):
    (tmp_path / "broken.json").write_text('{"rows": [')
    recipe, *overrides = argv
    done = subprocess.run(
        [sys.executable, str(ROOT / "recipes" / f"{recipe}.py"), *overrides],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.splitlines() == [done.stderr.strip()] and message in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.json"]
