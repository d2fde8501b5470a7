"""MBPO and SLBO factories and imagined rollouts of the toy experiments (`app:implement_toy`)."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss, DiscreteSACLoss

from boots_trl.agents import (
    SLBOConfig,
    ToyMBPOConfig,
    make_slbo,
    make_toy_mbpo,
    slbo_iteration,
    toy_epsilon,
    toy_mbpo_iteration,
)
from boots_trl.envs import PiecewiseLinearMDPEnv, paper_semi_rand_mdp
from boots_trl.models import ToyDynamicsModel
from boots_trl.piecewise import greedy_policy_pieces
from boots_trl.training import imagine_rollouts, make_replay_buffer

SMALL_MBPO = ToyMBPOConfig(policy_width=16, value_width=16)
SMALL_SLBO = SLBOConfig(policy_width=16, value_width=16, virtual_episodes=16, batch_size=40)


def _env_and_replay(seed: int = 0):
    mdp = paper_semi_rand_mdp()
    env = PiecewiseLinearMDPEnv(mdp, [8], seed=seed)
    buffer = make_replay_buffer(10_000, 32)
    buffer.extend(env.rollout(mdp.horizon, break_when_any_done=False).reshape(-1))
    return mdp, env, buffer


def test_factories_use_the_listed_hyperparameters():
    env = PiecewiseLinearMDPEnv(paper_semi_rand_mdp(), [4], seed=0)
    mbpo, slbo = make_toy_mbpo(env.action_spec_unbatched), make_slbo(env.action_spec_unbatched)
    assert isinstance(mbpo.loss, DiscreteSACLoss) and isinstance(slbo.loss, ClipPPOLoss)
    assert mbpo.loss.fixed_alpha and float(mbpo.loss._alpha) == pytest.approx(0.01)
    assert (mbpo.cfg.model_rollouts, mbpo.cfg.rollout_length, mbpo.cfg.policy_steps) == (5, 5, 5)
    assert mbpo.logits_net[0].out_features == 512 and mbpo.critic_net()[0].out_features == 512
    assert slbo.logits_net[0].out_features == 512 and slbo.cfg.policy_steps == 5
    for agent in (mbpo, slbo):
        group = agent.optimizer.param_groups[0]
        assert isinstance(agent.optimizer, torch.optim.Adam) and group["lr"] == 1e-3
        td = agent.policy(env.reset())
        assert td["action"].shape == (4,) and td["logits"].shape == (4, 2)
        assert agent.greedy(torch.rand(7, 1)).shape == (7,)
    assert mbpo.epsilon(200) == pytest.approx(toy_epsilon(200))
    assert slbo.epsilon(20_000) == pytest.approx(0.01 + 0.89 / math.e)
    with pytest.raises(ValueError, match="rollout_length"):
        make_toy_mbpo(env.action_spec_unbatched, cfg=ToyMBPOConfig(rollout_length=0))
    with pytest.raises(ValueError, match="width"):
        make_slbo(env.action_spec_unbatched, cfg=SLBOConfig(policy_width=0))
    with pytest.raises(ValueError, match="decay"):
        toy_epsilon(1, decay=0.0)


def test_imagined_rollouts_respect_horizon_and_use_known_reward():
    torch.manual_seed(0)
    mdp = paper_semi_rand_mdp()
    env = PiecewiseLinearMDPEnv(mdp, [4], seed=0)
    agent = make_toy_mbpo(env.action_spec_unbatched, cfg=SMALL_MBPO)
    model = ToyDynamicsModel(mdp.num_actions)
    start = TensorDict(
        observation=torch.tensor([[0.1], [0.5], [0.7], [0.9]]),
        step_count=torch.tensor([[0], [6], [8], [10]]),
        batch_size=[4],
    )
    rollout, valid = imagine_rollouts(model, mdp.reward, agent.actor, start, 5, mdp.horizon)
    assert rollout.shape == valid.shape == (4, 5)
    expected = torch.tensor([[1] * 5, [1, 1, 1, 1, 0], [1, 1, 0, 0, 0], [0] * 5], dtype=bool)
    assert torch.equal(valid, expected)
    kept = rollout[valid]
    assert (kept["step_count"] < mdp.horizon).all()
    assert torch.equal(kept["next", "terminated"], kept["next", "step_count"] == mdp.horizon)
    # the known reward r(s, a) = s, and next states from the (clamped) model
    torch.testing.assert_close(
        kept["next", "reward"], mdp.reward(kept["observation"], kept["action"])
    )
    torch.testing.assert_close(kept["next", "reward"], kept["observation"])
    torch.testing.assert_close(
        kept["next", "observation"], model(kept["observation"], kept["action"])
    )
    torch.testing.assert_close(
        rollout["observation"][:, 1:], rollout["next", "observation"][:, :-1]
    )
    with pytest.raises(ValueError, match="length"):
        imagine_rollouts(model, mdp.reward, agent.actor, start, 0, mdp.horizon)


@torch.no_grad()
def _imagine_by_hand(model, reward_fn, policy, start, length, horizon, time_feature):
    """The reference: a plain step loop, the clock clamped at the horizon."""

    def observation(state, step):
        return torch.cat((state, step.to(state.dtype) / horizon), -1) if time_feature else state

    state, step = start["observation"][..., :1], start["step_count"]
    steps, masks = [], []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(length):
            td = policy(TensorDict(observation=observation(state, step), step_count=step,
                                   batch_size=start.batch_size))  # fmt: skip
            action = td["action"]
            next_state = model(td["observation"], action)[..., :1].to(state.dtype)
            end = step + 1 >= horizon
            td["next"] = TensorDict(
                observation=observation(next_state, step + 1), step_count=step + 1,
                reward=reward_fn(state, action).to(state.dtype), done=end,
                terminated=end.clone(), truncated=torch.zeros_like(end),
                batch_size=start.batch_size,
            )  # fmt: skip
            steps.append(td)
            masks.append(step[..., 0] < horizon)
            state, step = next_state, (step + 1).clamp(max=horizon)
    return torch.stack(steps, 1), torch.stack(masks, 1)


@pytest.mark.parametrize("time_feature", [False, True])
def test_imagined_rollouts_equal_a_plain_loop(time_feature):
    """Through the toy model env, the valid steps are the plain loop's, bit for bit, with
    the same draws of the policy (steps past the horizon are masked, their clock unclamped)."""
    mdp = paper_semi_rand_mdp()
    env = PiecewiseLinearMDPEnv(mdp, [6], seed=0, time_feature=time_feature)
    agent = make_toy_mbpo(env.action_spec_unbatched, cfg=SMALL_MBPO,
                          observation_dim=1 + int(time_feature))  # fmt: skip
    model = ToyDynamicsModel(mdp.num_actions, horizon=mdp.horizon if time_feature else None)
    state = torch.tensor([[0.1], [0.5], [0.7], [0.9], [0.3], [0.2]])
    step = torch.tensor([[0], [6], [8], [9], [10], [3]])
    obs = torch.cat((state, step / mdp.horizon), -1) if time_feature else state
    start = TensorDict(observation=obs, step_count=step, batch_size=[6])
    torch.manual_seed(4)
    got, valid = imagine_rollouts(model, mdp.reward, agent.actor, start, 5, mdp.horizon,
                                  time_feature=time_feature)  # fmt: skip
    torch.manual_seed(4)
    expected, expected_valid = _imagine_by_hand(
        model, mdp.reward, agent.actor, start, 5, mdp.horizon, time_feature
    )
    assert torch.equal(valid, expected_valid) and valid.sum() == 5 + 4 + 2 + 1 + 0 + 5
    for key in expected.keys(True, True):
        torch.testing.assert_close(got[valid].get(key), expected[valid].get(key), rtol=0, atol=0)
    torch.testing.assert_close(got["action"], expected["action"], rtol=0, atol=0)  # same draws


@pytest.mark.parametrize("method", ["mbpo", "slbo"])
def test_updates_finite_change_parameters_and_seeded(method):
    def run():
        torch.manual_seed(0)
        mdp, env, buffer = _env_and_replay()
        model = ToyDynamicsModel(mdp.num_actions)
        if method == "mbpo":
            agent, update = (
                make_toy_mbpo(env.action_spec_unbatched, cfg=SMALL_MBPO),
                toy_mbpo_iteration,
            )
        else:
            agent, update = make_slbo(env.action_spec_unbatched, cfg=SMALL_SLBO), slbo_iteration
        before = [p.detach().clone() for p in agent.logits_net.parameters()]
        losses = [update(agent, model, mdp.reward, buffer, mdp.horizon) for _ in range(3)]
        after = list(agent.logits_net.parameters())
        changed = any(not torch.equal(b, p) for b, p in zip(before, after, strict=True))
        values = [float(v) for td in losses for v in td.values()]
        return agent, values, changed

    agent, first, changed = run()
    assert changed and all(math.isfinite(v) for v in first)
    if method == "mbpo":
        assert len(agent.model_buffer) > 0
        assert (agent.model_buffer[:]["step_count"] < 10).all()
    _, second, _ = run()
    assert first == second
    _, _, policy = greedy_policy_pieces(agent.logits_net)
    assert policy.num_pieces >= 1
