"""MBSAC pieces (`alg:mbsac`): Fixup model, RMS loss, the learned-model env, imagined batches."""

from __future__ import annotations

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
from boots_trl.models import (
    DynamicsConfig,
    FixupBlock,
    FixupDynamics,
    fit_dynamics_model,
    make_dynamics_model,
    normalized_delta_loss,
)
from tests.conftest import transition_buffer
from tests.test_dynamics_model import _linear_buffer


def test_fixup_starts_as_identity_blocks_and_mean_delta():
    torch.manual_seed(0)
    block = FixupBlock(16, 2)
    x = torch.rand(5, 16)  # post-ReLU inputs are >= 0
    torch.testing.assert_close(block(x), x)  # zero second layer, zero biases: identity
    model = FixupDynamics(3, 2, units=16, num_blocks=2)
    model.update_normalizers(torch.randn(100, 3), torch.rand(100, 2), torch.randn(100, 3) + 4.0)
    obs, action = torch.randn(7, 3), torch.rand(7, 2)
    with torch.no_grad():
        predicted = model(obs, action)
    mean_delta = model.delta_norm.mean.float()
    torch.testing.assert_close(predicted, obs + mean_delta, atol=1e-3, rtol=0)


def test_fixup_uses_clipped_unnormalized_actions_when_asked():
    model = FixupDynamics(2, 1, units=8, num_blocks=1, normalize_action=False)
    torch.nn.init.normal_(model.net.output.weight)  # make the output depend on the input
    obs = torch.zeros(2, 2)
    with torch.no_grad():
        inside = model.predict_normalized_delta(obs, torch.full((2, 1), 1.0))
        outside = model.predict_normalized_delta(obs, torch.full((2, 1), 7.0))
    torch.testing.assert_close(inside, outside)  # clip(a, -1, 1) as the authors' model


def test_rms_loss_is_the_mean_of_per_sample_root_mean_squares():
    model = FixupDynamics(2, 1, units=4, num_blocks=1)
    obs, action = torch.zeros(3, 2), torch.zeros(3, 1)
    with torch.no_grad():
        base = model(obs, action)  # ~ zero delta (unfit normalizers: mean 0, std 1)
    errors = torch.tensor([[3.0, 4.0], [0.0, 0.0], [1.0, 1.0]])
    next_obs = base + errors
    with torch.no_grad():
        rms = normalized_delta_loss(model, obs, action, next_obs, "rms")
        mse = normalized_delta_loss(model, obs, action, next_obs, "mse")
    expected_rms = (math.sqrt(12.5) + 0.0 + 1.0) / 3
    assert float(rms) == pytest.approx(expected_rms, abs=1e-4)
    assert float(mse) == pytest.approx((12.5 + 0 + 1) / 3, abs=1e-4)
    with pytest.raises(ValueError, match="loss must be one of"):
        normalized_delta_loss(model, obs, action, next_obs, "huber")


def test_fixup_model_learns_a_linear_system_with_the_rms_loss():
    torch.manual_seed(0)
    buffer, _, _ = _linear_buffer(2000)
    model = make_dynamics_model(
        DynamicsConfig(kind="fixup", fixup_units=64, fixup_blocks=2, loss="rms"), 4, 2
    )
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3, weight_decay=1e-5)
    before = fit_dynamics_model(model, buffer, 0, optimizer=optimizer, loss="rms")
    after = fit_dynamics_model(model, buffer, 1500, 64, optimizer=optimizer, loss="rms")
    assert after["val_mse"] < 0.02 * before["val_mse"] and after["val_rms"] < before["val_rms"]
    with pytest.raises(ValueError, match="model.kind must be one of"):
        make_dynamics_model(DynamicsConfig(kind="gru"), 4, 2)


def _hopper_model_env(fall: bool):
    env = make_mujoco_env("Hopper", sim_state=False)
    obs_dim = env.observation_spec["observation"].shape[-1]

    def model(obs, action):  # moves forward; optionally drops the torso to the floor
        nxt = obs.clone()
        nxt[..., 0] += 0.01 * action.sum(-1)
        if fall:
            nxt[..., 1] = 0.1  # z below the healthy range
        return nxt

    model_env = LearnedModelEnv(
        model,
        reward_fn("Hopper"),
        termination_fn("Hopper"),
        env.full_action_spec["action"],
        obs_dim,
    )
    starts = env.rollout(5, break_when_any_done=False)["observation"]
    return env, model_env, model, starts


def test_learned_model_env_step_matches_model_and_known_functions():
    env, model_env, model, starts = _hopper_model_env(fall=False)
    td = model_env.reset(TensorDict({"observation": starts}, [5]))
    td["action"] = torch.rand(5, 3) * 2 - 1
    out = model_env.step(td)["next"]
    expected = model(starts, td["action"])
    torch.testing.assert_close(out["observation"], expected)
    torch.testing.assert_close(out["reward"], reward_fn("Hopper")(starts, td["action"], expected))
    assert torch.equal(out["terminated"], termination_fn("Hopper")(expected))
    assert not model_env.batch_locked
    with pytest.raises(ValueError, match="no start-state distribution"):
        model_env.reset()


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
