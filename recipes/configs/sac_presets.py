"""Per-env presets of recipes/sac_boots.py as ``key=value`` overrides (applied before the CLI's).

PyYAML is not installed in this project's environment, so the presets are Python lists of the
same ``section.key=value`` strings a YAML file would hold; unknown keys fail the same way.
"""

from __future__ import annotations

# the smoke settings mbsac_presets.py shares: tiny run, tiny networks, tiny CEM
SMOKE_SHARED: list[str] = [
    "env=HalfCheetah",
    "total_frames=200",
    "init_random_frames=100",
    "max_episode_steps=100",
    "frames_per_batch=50",
    "buffer_size=10000",
    "sac.actor_cells=[32,32]",
    "sac.qvalue_cells=[32,32]",
    "eval.interval=200",
    "eval.episodes=1",
    "eval.max_steps=50",
    "eval.boots_episodes=1",
    "eval.num_candidates=16",
    "eval.num_iterations=2",
    "eval.num_elites=4",
    "checkpoint_interval=100",
]

PRESETS: dict[str, list[str]] = {
    # the authors' MBSAC fixes alpha = 0.2 on HalfCheetah; plain SAC here keeps auto alpha
    "halfcheetah": ["env=HalfCheetah", "total_frames=100000", "init_random_frames=5000"],
    "hopper": ["env=Hopper", "total_frames=100000", "init_random_frames=5000"],
    # a few hundred steps, tiny networks and a tiny CEM: the recipe smoke test
    "smoke": [
        *SMOKE_SHARED,
        "sac.batch_size=32",
        "model.cells=[32,32]",
        "model.steps_per_fit=20",
        "model.batch_size=32",
    ],
}
