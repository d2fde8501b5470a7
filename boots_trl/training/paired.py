"""Paired evaluation: every variant (the policy, BOOTS through a model or the oracle, any k)
plays full episodes from the *same* seeded start states, so their returns pair up.

Episode ``j`` of every variant starts from ``env.set_seed(start_seeds[j])``'s reset and a
planner is seeded with the same number, so an episode depends only on its start and what
plays it, not on which variants ran before. :func:`summarise_paired` turns the episodes of
several runs (the strata) into the paired statistics of :mod:`boots_trl.stats`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type

from boots_trl import keys, stats
from boots_trl.planners.config import PLANNER
from boots_trl.seeding import eval_start_seeds
from boots_trl.training.records import EpisodeRecord

start_seeds = eval_start_seeds  # the reset seeds of a run's evaluation episodes


@dataclass(frozen=True)
class Variant:
    """What plays an episode: a policy (or planner) and the exploration type it runs under."""

    policy: Callable
    exploration: ExplorationType = ExplorationType.DETERMINISTIC


# rollout -> extra fields of its record (EpisodeRecord's x_distance, reward_parts)
Breakdown = Callable[[TensorDictBase], dict]


def play_episode(
    env: EnvBase,
    variant: Variant,
    start_seed: int,
    max_steps: int,
    breakdown: Breakdown | None = None,
) -> EpisodeRecord:
    """One episode from ``start_seed``'s reset, at most ``max_steps`` steps: its record.

    The record: start seed, return, length, whether it terminated, ms per action (and the
    planner's mean planned value); ``breakdown(rollout)`` adds its fields (the MuJoCo envs'
    :func:`~boots_trl.envs.episode_breakdown`: forward distance and the return's parts)."""
    policy = variant.policy
    env.set_seed(start_seed)
    if hasattr(policy, "set_seed"):
        policy.set_seed(start_seed)
    if hasattr(policy, "reset"):
        policy.reset()
    tic = time.perf_counter()
    with torch.no_grad(), set_exploration_type(variant.exploration):
        rollout = env.rollout(max_steps, policy, break_when_any_done=True)
    seconds = time.perf_counter() - tic
    done = rollout.get((keys.NEXT, keys.DONE))
    planned = None
    if (PLANNER, "value") in rollout.keys(True, True):
        planned = float(rollout.get((PLANNER, "value")).float().mean())
    record = EpisodeRecord(
        start_seed=int(start_seed),
        episode_return=float(rollout[keys.NEXT, keys.REWARD].sum()),
        length=int(rollout.numel()),
        terminated=bool(rollout.get((keys.NEXT, keys.TERMINATED), done)[-1].item()),
        ms_per_action=1e3 * seconds / max(rollout.numel(), 1),
        planned_value=planned,
    )
    if breakdown is not None:
        record = dataclasses.replace(record, **breakdown(rollout))
    return record


def paired_episodes(
    env: EnvBase,
    variants: Mapping[str, Variant],
    seeds: Sequence[int],
    max_steps: int,
    done: Mapping[str, Sequence[EpisodeRecord]] | None = None,
    on_episode: Callable[[str, EpisodeRecord], None] | None = None,
    breakdown: Breakdown | None = None,
) -> dict[str, list[EpisodeRecord]]:
    """``{variant: [episode record per start seed]}``, every variant from the same ``seeds``.

    ``done`` holds records kept from an earlier, interrupted evaluation (same seeds): those
    episodes are not played again. ``on_episode(name, record)`` is called after each episode;
    ``breakdown`` adds fields to each record (:func:`play_episode`).
    """
    if not seeds:
        raise ValueError("paired_episodes needs at least one start seed")
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    results: dict[str, list[EpisodeRecord]] = {}
    for name, variant in variants.items():
        kept = {r.start_seed: r for r in (done or {}).get(name, [])}
        records = []
        for seed in seeds:
            record = kept.get(int(seed))
            if record is None:
                record = play_episode(env, variant, int(seed), max_steps, breakdown)
                if on_episode is not None:
                    on_episode(name, record)
            records.append(record)
        results[name] = records
    return results


def returns_of(episodes: Sequence[EpisodeRecord], seeds: Sequence[int]) -> list[float]:
    """The returns of ``episodes`` in the order of ``seeds`` (``KeyError`` naming a missing one)."""
    by_seed = {e.start_seed: e.episode_return for e in episodes}
    missing = [s for s in seeds if s not in by_seed]
    if missing:
        raise KeyError(f"no episode from start seed(s) {missing}")
    return [by_seed[s] for s in seeds]


def mean_return(records: Sequence[EpisodeRecord]) -> float:
    """The mean return of episode records."""
    return sum(r.episode_return for r in records) / max(len(records), 1)


def ms_per_action(records: Sequence[EpisodeRecord]) -> float:
    """Planner (or policy) milliseconds per action over the records' steps."""
    steps = sum(r.length for r in records)
    return sum(r.ms_per_action * r.length for r in records) / max(steps, 1)


def paired_statistics(
    arm: Sequence[Sequence[float]], base: Sequence[Sequence[float]] | None, seed: int = 0
) -> dict:
    """Flat numbers for one variant's returns ``arm`` (one list per run): mean with its CI,
    IQM, sample std, each seed's mean (with >= 3 runs the run-level CI of their mean) and,
    paired with ``base`` (the control's returns from the same starts), BOOTS - policy, the
    relative gain (ratio of means) and P(better), each with its start-state CI, plus the
    seed-level readings (:func:`boots_trl.stats.run_level_paired`).

    The relative gain and its CI are ``None`` when the control's mean is within noise of zero
    (:func:`boots_trl.stats.gain_is_defined`): a ratio over such a mean says nothing."""
    mean = stats.mean_estimate(arm, seed=seed)
    row: dict = {
        "runs": mean.strata,
        "episodes": mean.n,
        "return_mean": mean.value,
        "return_low": mean.low,
        "return_high": mean.high,
        "return_iqm": stats.iqm_estimate(arm, seed=seed).value,
        "return_std": stats.sample_std([v for run in arm for v in run]),
        **stats.run_level_mean(arm, seed=seed),
    }
    if base is None:
        return row
    difference = stats.paired_difference(arm, base, seed=seed)
    row.update(
        difference=difference.value,
        difference_low=difference.low,
        difference_high=difference.high,
        gain=None,
        gain_low=None,
        gain_high=None,
    )
    if stats.gain_is_defined(base, seed=seed):
        gain = stats.paired_relative_gain(arm, base, seed=seed)
        row.update(gain=gain.value, gain_low=gain.low, gain_high=gain.high)
    row["p_improvement"] = stats.probability_of_improvement(arm, base, seed=seed).value
    levels = stats.run_level_paired(arm, base, seed=seed)
    if row["gain"] is None:  # the same rule per seed and over seeds
        levels = {k: v for k, v in levels.items() if "gain" not in k}
    row.update(levels)
    return row


def summarise_paired(
    strata: Sequence[Mapping[str, Sequence[EpisodeRecord]]], control: str = "policy", seed: int = 0
) -> dict[str, dict]:
    """:func:`paired_statistics` per variant, against ``control``. ``strata``: one
    ``{variant: episodes}`` per trained run; within a run the episodes pair up by start seed."""
    names = [n for n in strata[0] if all(n in s for s in strata)]
    seeds = [[e.start_seed for e in run[control]] for run in strata]
    base = [returns_of(run[control], s) for run, s in zip(strata, seeds, strict=True)]
    summary = {}
    for name in names:
        arm = [returns_of(run[name], s) for run, s in zip(strata, seeds, strict=True)]
        summary[name] = paired_statistics(arm, None if name == control else base, seed)
    return summary
