"""DQN factory, toy dynamics model and training loop pieces (`app:implement_toy`)."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.objectives import DQNLoss, HardUpdate

from boots_trl.agents import DQNConfig, make_dqn, toy_epsilon
from boots_trl.envs import PiecewiseLinearMDPEnv, paper_semi_rand_mdp
from boots_trl.models import ToyDynamicsModel, fit_dynamics
from boots_trl.piecewise import solve
from boots_trl.planners import BootsPlanner
from boots_trl.training import collect_and_train, evaluate_return, make_replay_buffer


def test_toy_epsilon_schedule():
    assert toy_epsilon(0) == pytest.approx(0.9)
    assert toy_epsilon(200) == pytest.approx(0.01 + 0.89 / math.e)
    assert toy_epsilon(1e6) == pytest.approx(0.01)


def test_make_dqn_pieces_and_hyperparameters():
    env = PiecewiseLinearMDPEnv(paper_semi_rand_mdp(), [4], seed=0)
    agent = make_dqn(env.action_spec_unbatched, cfg=DQNConfig(width=8))
    assert isinstance(agent.loss, DQNLoss) and isinstance(agent.target_updater, HardUpdate)
    assert agent.qnet[0].out_features == 8 and agent.qnet[-1].out_features == 2
    assert agent.loss.loss_function == "l2"  # smooth_l1 diverges without a time input
    group = agent.optimizer.param_groups[0]
    assert isinstance(agent.optimizer, torch.optim.SGD)
    assert (group["lr"], group["momentum"]) == (1e-3, 0.9)
    td = agent.actor(env.reset())
    assert td["action"].shape == (4,) and td["action_value"].shape == (4, 2)
    with pytest.raises(ValueError, match="width"):
        make_dqn(env.action_spec_unbatched, cfg=DQNConfig(width=0))


def test_collect_and_train_marks_horizon_terminal_and_updates_seeded():
    def run() -> list[float]:
        torch.manual_seed(0)
        mdp = paper_semi_rand_mdp()
        env = PiecewiseLinearMDPEnv(mdp, [8], seed=0)
        agent = make_dqn(env.action_spec_unbatched, cfg=DQNConfig(width=16))
        buffer = make_replay_buffer(10_000, 32)
        losses = []

        def on_batch(data, stats):
            assert data.shape == (8, mdp.horizon)
            terminal = data["next", "terminated"][..., 0]
            assert terminal[:, -1].all() and not terminal[:, :-1].any()
            buffer.extend(data.reshape(-1))
            loss = agent.loss(buffer.sample())["loss"]
            agent.optimizer.zero_grad()
            loss.backward()
            agent.optimizer.step()
            agent.target_updater.step()
            losses.append(float(loss.detach()))

        def before_batch(stats):
            agent.exploration.eps.fill_(toy_epsilon(stats.trajectories))

        stats = collect_and_train(env, agent.policy, 24, on_batch, before_batch=before_batch)
        assert (stats.batches, stats.trajectories, stats.frames) == (3, 24, 240)
        assert agent.exploration.eps.item() == pytest.approx(toy_epsilon(16))
        return losses

    first, second = run(), run()
    assert all(math.isfinite(x) for x in first)
    assert first == second


def test_toy_model_learns_dynamics_and_plans_near_optimally():
    torch.manual_seed(0)
    mdp = paper_semi_rand_mdp()
    env = PiecewiseLinearMDPEnv(mdp, [200], seed=0)
    buffer = make_replay_buffer(10_000, 128)
    buffer.extend(env.rollout(mdp.horizon, break_when_any_done=False).reshape(-1))
    model = ToyDynamicsModel(mdp.num_actions)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    loss = fit_dynamics(model, optimizer, buffer, 3000)
    assert loss < 1e-2
    states, actions = torch.rand(1000, 1), torch.randint(0, 2, (1000,))
    prediction = model(states, actions)
    assert prediction.shape == (1000, 1) and (prediction >= 0).all() and (prediction < 1).all()
    assert (prediction - mdp.dynamics(states, actions)).abs().mean() < 0.06
    optimum = solve(mdp).optimal_return

    def zero_q(obs):
        return torch.zeros(*obs.shape[:-1], 2, dtype=obs.dtype)

    planner = BootsPlanner.from_env(
        env,
        model,
        lambda s, a, s2: mdp.reward(s, a),
        zero_q,
        horizon=mdp.horizon,
        gamma=1.0,
        max_episode_steps=mdp.horizon,
    )
    result = evaluate_return(mdp, planner, optimum, num_states=1000, chunk_size=500)
    assert result.num_states == 1000
    assert result.normalized > 0.75  # random actions ~0.67


def test_fit_dynamics_and_evaluate_errors():
    model = ToyDynamicsModel(2)
    optimizer = torch.optim.Adam(model.parameters())
    with pytest.raises(ValueError, match="empty"):
        fit_dynamics(model, optimizer, make_replay_buffer(10, 2), 1)
    with pytest.raises(ValueError, match="optimal_return"):
        evaluate_return(paper_semi_rand_mdp(), lambda obs: obs[..., 0] > 0.5, 0.0)


def test_toy_model_with_horizon_advances_the_time_feature():
    model = ToyDynamicsModel(2, horizon=10)
    obs = torch.tensor([[0.2, 0.3], [0.7, 0.0]])
    action = torch.tensor([0, 1])
    next_obs = model(obs, action)
    assert next_obs.shape == (2, 2)
    torch.testing.assert_close(next_obs[:, 1], torch.tensor([0.4, 0.1]))
    torch.testing.assert_close(next_obs[:, :1], model.next_state(obs, action))
    assert model(obs[:, :1], action).shape == (2, 1)  # no time feature: the state only
    assert ToyDynamicsModel(2)(obs, action).shape == (2, 1)  # no horizon: the state only
    with pytest.raises(ValueError, match="at most one time feature"):
        model(torch.rand(2, 3), action)
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        ToyDynamicsModel(2, horizon=0)
