"""MBSAC pieces (`boots_trl/agents/mbsac.py`, `alg:mbsac`): imagined rollouts through
the learned-model env, imagined batches, the update."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.envs.utils import step_mdp

from boots_trl.agents import MBSACConfig, SACConfig, imagine, make_sac, mbsac_batch, mbsac_update
from boots_trl.agents.mbsac import SAC_KEYS
from boots_trl.envs import LearnedModelEnv, make_mujoco_env, reward_fn, termination_fn
from boots_trl.models import DynamicsConfig, make_dynamics_model
from tests.conftest import transition_buffer
from tests.envs.helpers import _hopper_model_env


def test_imagine_drops_transitions_after_a_termination():
    env, model_env, _, starts = _hopper_model_env(fall=False)
    agent = make_sac(env, SACConfig(actor_cells=(8,), qvalue_cells=(8,)))
    rolled = imagine(model_env, agent.actor, starts, 3)
    assert rolled.batch_size == (15,) and not rolled["next", "terminated"].any()
    _, falling_env, _, _ = _hopper_model_env(fall=True)
    rolled = imagine(falling_env, agent.actor, starts, 3)
    assert rolled.batch_size == (5,) and rolled["next", "terminated"].all()  # step 1 only


@torch.no_grad()
def _imagine_by_hand(model_env, policy, starts, length):
    """The reference: a plain step loop that keeps stepping after a termination, then drops."""
    td = model_env.reset(TensorDict({"observation": starts}, [starts.shape[0]]))
    steps = []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(length):
            td = model_env.step(policy(td))
            steps.append(td.select(*SAC_KEYS))
            td = step_mdp(td, exclude_action=True)
    rows = []
    for i in range(starts.shape[0]):  # per start state: keep steps up to the first done
        for t in range(length):
            rows.append(steps[t][i])
            if steps[t][i]["next", "done"].item():
                break
    return torch.stack(rows)


def test_imagine_by_rollout_equals_a_plain_loop_with_mixed_terminations():
    env = make_mujoco_env("Hopper", sim_state=False)
    agent = make_sac(env, SACConfig(actor_cells=(8,), qvalue_cells=(8,)))

    def model(obs, action):  # start states 0-2 fall at step 1, states 3-4 at step 2, 5-7 never
        nxt = obs.clone()
        nxt[..., 0] += 0.01 * action.sum(-1)
        clock = nxt[..., 11] + 1.0  # the last entry counts the steps taken
        nxt[..., 11] = clock
        falls = clock >= nxt[..., 10]  # entry 10 holds the step at which to fall
        nxt[..., 1] = torch.where(falls, torch.full_like(clock, 0.1), torch.full_like(clock, 1.25))
        return nxt

    model_env = LearnedModelEnv(
        model, reward_fn("Hopper"), termination_fn("Hopper"), env.full_action_spec["action"], 12
    )
    starts = torch.zeros(8, 12)
    starts[:, 1] = 1.25
    starts[:, 10] = torch.tensor([1.0, 1, 1, 2, 2, 99, 99, 99])
    torch.manual_seed(3)
    got = imagine(model_env, agent.actor, starts, 3)
    torch.manual_seed(3)
    expected = _imagine_by_hand(model_env, agent.actor, starts, 3)
    assert got.batch_size == (3 * 1 + 2 * 2 + 3 * 3,)
    for key in SAC_KEYS:
        torch.testing.assert_close(got.get(key), expected.get(key), rtol=0, atol=0)
    assert int(got["next", "terminated"].sum()) == 5
    # one dense batch, not a lazy stack of one TensorDict per kept transition (which the
    # compiled SAC update would trace element by element: minutes of compiling per update)
    assert type(got) is TensorDict
    mixed = mbsac_batch(
        transition_buffer(starts, 3), model_env, agent.actor, MBSACConfig(virtual_starts=8)
    )
    assert type(mixed) is TensorDict


def test_mbsac_batch_and_update():
    torch.manual_seed(0)
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    agent = make_sac(env, SACConfig(actor_cells=(16,), qvalue_cells=(16,), fixed_alpha=True))
    model_cfg = DynamicsConfig(
        kind="fixup", fixup_units=16, fixup_blocks=1, loss="rms", batch_size=8
    )
    model = make_dynamics_model(model_cfg, 18, 6)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    buffer = ReplayBuffer(storage=LazyTensorStorage(1000))
    with torch.no_grad():
        buffer.extend(env.rollout(100, break_when_any_done=False).exclude("episode_reward"))
    model_env = LearnedModelEnv(
        model, reward_fn("HalfCheetah"), None, env.full_action_spec["action"], 18
    )
    cfg = MBSACConfig()
    batch = mbsac_batch(buffer, model_env, agent.actor, cfg)
    assert batch.batch_size == (64 + 64 * 3,)
    assert set(batch.keys(True, True)) >= {("next", "reward"), ("next", "terminated"), "action"}
    before = [p.detach().clone() for p in model.parameters()]
    losses = mbsac_update(agent, model, optimizer, model_env, buffer, cfg, model_cfg)
    assert math.isfinite(float(losses["loss_qvalue"])) and int(model.num_seen) == 100
    assert math.isfinite(float(losses["loss_model"]))  # the model's last batch loss
    # virtual_reward: the mean reward of the batch's imagined part (the same draws)
    frozen = dataclasses.replace(cfg, model_updates_per_policy_update=0)
    torch.manual_seed(1)
    imagined = mbsac_batch(buffer, model_env, agent.actor, frozen)[64:]
    torch.manual_seed(1)
    losses = mbsac_update(agent, model, optimizer, model_env, buffer, frozen, model_cfg)
    assert "loss_model" not in losses.keys()  # no model step, no model loss
    expected = imagined.get(("next", "reward")).mean()
    torch.testing.assert_close(losses["virtual_reward"], expected)
    assert any(not torch.equal(b, p) for b, p in zip(before, model.parameters(), strict=True))
    with pytest.raises(ValueError, match="policy_updates_per_step"):
        MBSACConfig(policy_updates_per_step=0).validate()


@pytest.mark.slow
def test_first_compiled_mbsac_update_on_humanoid_takes_under_a_minute():
    """The Humanoid preset's first compiled update (terminations drop imagined steps)."""
    import time

    torch.manual_seed(0)
    env = make_mujoco_env("Humanoid", sim_state=False)
    obs_dim, act_dim = 351, 17
    agent = make_sac(env, SACConfig(compile=True, alpha_init=0.05, fixed_alpha=True))
    model_cfg = DynamicsConfig(kind="fixup", fixup_units=500, fixup_blocks=1, loss="rms")
    model = make_dynamics_model(model_cfg, obs_dim, act_dim)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    buffer = ReplayBuffer(storage=LazyTensorStorage(1000))
    with torch.no_grad():
        buffer.extend(env.rollout(300, break_when_any_done=False).exclude("episode_reward"))
    model_env = LearnedModelEnv(
        model, reward_fn("Humanoid"), termination_fn("Humanoid"), env.full_action_spec["action"],
        obs_dim,
    )  # fmt: skip
    tic = time.process_time()  # CPU seconds: other jobs on the machine do not count
    losses = mbsac_update(agent, model, optimizer, model_env, buffer, MBSACConfig(), model_cfg)
    assert math.isfinite(float(losses["loss_qvalue"]))
    assert time.process_time() - tic < 60.0  # ~25 s on a 2-core Xeon; ~10 min before the fix
