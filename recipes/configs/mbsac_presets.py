"""Per-env presets of recipes/mbsac_boots.py (``section.key=value`` overrides, as sac_presets.py).

The authors' numbers (``shared/reference/official-code.md``): fixed alpha, updates per env step,
Fixup model units x blocks, policy width. Every paper-scale preset runs 400k env steps after
10k random ones. ``halfcheetah_cpu`` is the budget this project's 2-core CPU affords.
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import import_script

SMOKE_SHARED = import_script(Path(__file__).with_name("sac_presets.py")).SMOKE_SHARED

_PAPER = ["total_frames=400000", "init_random_frames=10000", "mbsac.pretrain_steps=10000"]

PRESETS: dict[str, list[str]] = {
    "halfcheetah": [
        "env=HalfCheetah",
        *_PAPER,
        "sac.alpha_init=0.2",
        "mbsac.policy_updates_per_step=8",
        "model.fixup_units=200",
        "model.fixup_blocks=2",
        "sac.actor_cells=[256,256]",
    ],
    "walker2d": [
        "env=Walker2d",
        *_PAPER,
        "sac.alpha_init=0.2",
        "mbsac.policy_updates_per_step=8",
        "model.fixup_units=200",
        "model.fixup_blocks=2",
        "sac.actor_cells=[32,32]",
    ],
    "ant": [
        "env=Ant",
        *_PAPER,
        "sac.alpha_init=0.05",
        "mbsac.policy_updates_per_step=1",
        "model.fixup_units=500",
        "model.fixup_blocks=1",
        "sac.actor_cells=[256,256]",
    ],
    "humanoid": [
        "env=Humanoid",
        *_PAPER,
        "sac.alpha_init=0.05",
        "mbsac.policy_updates_per_step=1",
        "model.fixup_units=500",
        "model.fixup_blocks=1",
        "sac.actor_cells=[256,256]",
    ],
    # HalfCheetah on this 2-core CPU: 50k steps, 1 policy update per env step instead of 8
    "halfcheetah_cpu": [
        "env=HalfCheetah",
        "total_frames=50000",
        "init_random_frames=10000",
        "mbsac.pretrain_steps=10000",
        "sac.alpha_init=0.2",
        "mbsac.policy_updates_per_step=1",
        "model.fixup_units=200",
        "model.fixup_blocks=2",
        "eval.interval=10000",
    ],
    # sac_presets.py's smoke run with a tiny Fixup model and tiny MBSAC batches
    "smoke": [
        *SMOKE_SHARED,
        "model.fixup_units=32",
        "model.fixup_blocks=1",
        "mbsac.pretrain_steps=20",
        "mbsac.policy_updates_per_step=0.5",
        "mbsac.real_batch_size=16",
        "mbsac.virtual_starts=8",
    ],
}
