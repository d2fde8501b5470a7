"""Paired evaluation: every variant plays from the same seeded start states."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from torchrl.envs import ExplorationType

from boots_trl.envs import make_mujoco_env
from boots_trl.training.paired import (
    Variant,
    paired_episodes,
    start_seeds,
    summarise_paired,
)
from boots_trl.training.records import EpisodeRecord


class RecordingPolicy:
    """Zero actions (or a seeded random one); records the first observation of each episode."""

    def __init__(self, action_dim: int, random: bool = False) -> None:
        self.action_dim, self.random = action_dim, random
        self.first: list[torch.Tensor] = []
        self.generator = torch.Generator()
        self.fresh = False

    def set_seed(self, seed: int) -> None:
        self.generator.manual_seed(seed)

    def reset(self) -> None:
        self.fresh = True

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        if self.fresh:
            self.first.append(td["observation"].clone())
            self.fresh = False
        action = torch.zeros(self.action_dim)
        if self.random:
            action = torch.rand(self.action_dim, generator=self.generator) * 2 - 1
        return td.set("action", action)


def test_every_variant_starts_from_the_same_states_whatever_ran_before():
    env = make_mujoco_env("Hopper", sim_state=False, max_episode_steps=30)
    still, shaky = RecordingPolicy(3), RecordingPolicy(3, random=True)
    seeds = start_seeds(run_seed=2, episodes=3)
    assert seeds == [10_002, 10_003, 10_004]
    variants = {"policy": Variant(still), "shaky": Variant(shaky, ExplorationType.RANDOM)}
    episodes = paired_episodes(env, variants, seeds, max_steps=20)
    assert [e.start_seed for e in episodes["shaky"]] == seeds
    for a, b in zip(still.first, shaky.first, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert not torch.equal(still.first[0], still.first[1])  # distinct starts
    # the same episode alone, in another order: the same return (depends on its start only)
    alone = paired_episodes(env, {"shaky": variants["shaky"]}, seeds[::-1], max_steps=20)
    returns = [e.episode_return for e in episodes["shaky"]]
    assert [e.episode_return for e in alone["shaky"][::-1]] == returns
    assert all(1 <= e.length <= 20 for e in episodes["policy"])
    # an interrupted evaluation keeps its finished episodes
    calls = []
    kept = paired_episodes(
        env, variants, seeds, 20, done={"policy": episodes["policy"][:2]},
        on_episode=lambda name, record: calls.append((name, record.start_seed)),
    )  # fmt: skip
    assert calls[0] == ("policy", seeds[2]) and len(calls) == 4
    assert kept["policy"][:2] == episodes["policy"][:2]
    with pytest.raises(ValueError, match="at least one start seed"):
        paired_episodes(env, variants, [], 20)


def test_summarise_paired_pairs_by_start_seed_across_runs():
    def records(returns, seeds):
        return [
            EpisodeRecord(start_seed=s, episode_return=r, length=10)
            for r, s in zip(returns, seeds, strict=True)
        ]

    runs = [
        {"policy": records([10, 20], [1, 2]), "boots": records([25, 12], [2, 1])},
        {"policy": records([30, 40], [3, 4]), "boots": records([33, 44], [3, 4])},
    ]
    summary = summarise_paired(runs)
    # pairs: (12, 10), (25, 20), (33, 30), (44, 40): differences 2, 5, 3, 4
    assert summary["boots"]["difference"] == pytest.approx(3.5)
    assert summary["boots"]["episodes"] == 4 and summary["boots"]["runs"] == 2
    assert summary["boots"]["gain"] == pytest.approx(14 / 100)
    assert summary["boots"]["p_improvement"] == 1.0
    assert "difference" not in summary["policy"]
