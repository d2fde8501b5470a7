"""BOOTS ablations on trained SAC / MBSAC runs (`fig:oracle-planning`, `fig:oracle-planning-gain`,
`fig:ablation-horizon`).

Loads each run directory of ``recipes/sac_boots.py`` / ``recipes/mbsac_boots.py``, evaluates
the deterministic policy and BOOTS with the learned model and with the oracle for every
planning horizon k from the same start states, and writes results.json, table.md, a PNG and
TensorBoard runs under ``out_dir``. The experiment lives in ``boots_trl.experiments.ablation``.

    python recipes/boots_ablation.py runs=[outputs/sac_hc_s0,outputs/sac_hc_s1] \\
        horizons=[1,2,4,8,16] dynamics=[model,oracle] max_steps=200
    python recipes/boots_ablation.py merge=[a/results.json,b/results.json] out_dir=outputs/all
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.ablation_config import AblationConfig, validate

NAME = "boots_ablation"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> AblationConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(AblationConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: AblationConfig) -> dict:
    """Evaluate, summarise, plot; return the summary (tables printed by the experiment)."""
    from boots_trl.experiments.ablation import run  # torch: after the check

    result = run(cfg)
    print(
        f"{NAME}: {len(result['rows'])} rows in {result['seconds']:.0f} s; outputs in {cfg.out_dir}"
    )
    return result


if __name__ == "__main__":
    run_cli(NAME, AblationConfig, validate, main, CONFIG_DIR, dir_key="out_dir")
