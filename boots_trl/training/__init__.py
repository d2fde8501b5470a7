"""Training: the online MuJoCo trainer and the loop pieces the toy agents share.

- the online trainer (:mod:`~boots_trl.training.online`, :mod:`~boots_trl.training.algorithms`,
  :mod:`~boots_trl.training.boots_eval`, :mod:`~boots_trl.training.run_dir`): ``train``,
  ``load_run``, the configs;
- the toy loop pieces: collection, replay, gradient steps, imagination, evaluation;
- the typed records the evaluations write (:mod:`~boots_trl.training.records`).

Every name loads its module on first use, so the configs import no torch.
"""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_LAZY = {
    "NormalizedReturn": "evaluation",
    "evaluate_return": "evaluation",
    "imagine_rollouts": "loop",
    "CollectionStats": "loop",
    "collect_and_train": "loop",
    "gradient_step": "loop",
    "horizon_as_terminal": "loop",
    "make_replay_buffer": "loop",
    "quiet_torchrl": "loop",
    "ALGORITHMS": "algorithms",
    "Algorithm": "algorithms",
    "train": "algorithms",
    "sac_update": "algorithms",
    "make_mbsac_update": "algorithms",
    "OnlineRun": "run",
    "RunState": "run",
    "AblationRow": "records",
    "EpisodeRecord": "records",
    "OnlineTrainer": "online",
    "build_run": "online",
    "EvalConfig": "config",
    "SacBootsConfig": "config",
    "MbsacBootsConfig": "config",
    "MbpoBootsConfig": "config",
    "validate_mbpo_boots": "config",
    "validate_sac_boots": "config",
    "validate_mbsac_boots": "config",
    "load_run": "algorithms",
    "load_bundle": "algorithms",
    "write_bundle": "bundle",
    "read_config": "algorithms",
    "make_boots_planner": "boots_eval",
    "Variant": "paired",
    "paired_episodes": "paired",
    "start_seeds": "paired",
    "summarise_paired": "paired",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
__all__ = sorted(_LAZY)
