"""Usage example: put BOOTS on top of your own TorchRL agent and your own model env.

Copy this file's test body to start. You bring a TorchRL actor (``ProbabilisticActor`` with a
``TanhNormal``) and critic (``ValueOperator``), a dynamics model and a model env around it;
``BootsPlanner.from_model_env`` turns them into a policy that plans `equ:boots-q` and acts in
the real env through ``env.rollout`` or a collector. No ``planner.reset()`` between episodes:
the env's ``step_count`` (``StepCounter``, part of ``make_mujoco_env``) marks episode starts.
"""

from __future__ import annotations

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from boots_trl.envs import LearnedModelEnv, make_mujoco_env, reward_fn, termination_fn
from boots_trl.models import DeltaMLPDynamics, fit_dynamics_model
from boots_trl.planners import BootsPlanner, CEMConfig


def build(seed: int):
    """The real env, your agent, your model env and the BOOTS planner over them."""
    torch.manual_seed(seed)
    env = make_mujoco_env("HalfCheetah", sim_state=False)  # GymEnv + DoubleToFloat + StepCounter
    env.set_seed(seed)
    obs_dim = env.observation_spec["observation"].shape[-1]  # 18
    action_spec = env.full_action_spec_unbatched["action"]  # Bounded [-1, 1]^6
    act_dim = action_spec.shape[-1]

    # your agent: a tanh-Gaussian actor and a Q critic, plain TorchRL modules
    actor_net = nn.Sequential(
        MLP(
            in_features=obs_dim, out_features=2 * act_dim, num_cells=[32], activation_class=nn.ReLU
        ),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        spec=action_spec,
    )
    critic = ValueOperator(
        MLP(
            in_features=obs_dim + act_dim, out_features=1, num_cells=[32], activation_class=nn.ReLU
        ),
        in_keys=["observation", "action"],  # writes "state_action_value"
    )

    # your model: fit a small delta-MLP on a few random transitions of the real env
    model = DeltaMLPDynamics(obs_dim, act_dim, cells=(32, 32))
    buffer = ReplayBuffer(storage=LazyTensorStorage(200))
    with torch.no_grad():
        buffer.extend(env.rollout(100, break_when_any_done=False))
    fit_dynamics_model(model, buffer, steps=20, batch_size=32)

    # your model env: the model plus the known reward and termination of (s, a, s')
    model_env = LearnedModelEnv(
        model, reward_fn("HalfCheetah"), termination_fn("HalfCheetah"), action_spec, obs_dim
    )
    planner = BootsPlanner.from_model_env(
        model_env,
        critic,
        policy=actor,  # CEM over the policy's noise ("cem_noise"), as BOOTS-SAC
        horizon=3,
        gamma=0.99,
        cem=CEMConfig(num_candidates=32, num_iterations=2, num_elites=4),
        seed=seed,
        compile=False,
    )
    return env, planner, action_spec


def test_boots_on_your_own_agent_and_model_env():
    env, planner, spec = build(seed=0)
    with torch.no_grad():
        first = env.rollout(20, planner)  # BOOTS acts in the real env
        second = env.rollout(20, planner)  # next episode: no planner.reset() needed
    for episode in (first, second):
        action = episode["action"]
        assert episode.batch_size == (20,) and action.shape == (20, 6)
        assert torch.isfinite(action).all() and torch.isfinite(episode["boots", "value"]).all()
        assert ((action >= spec.space.low) & (action <= spec.space.high)).all()
        assert episode["step_count"][0].item() == 0  # each rollout is a fresh episode
    # the second episode starts exactly as a freshly built planner would from its first state
    _, fresh, _ = build(seed=0)
    start = second[0].select("observation", "step_count")
    torch.testing.assert_close(fresh(start)["action"], second["action"][0], rtol=0, atol=0)

    # the same seed gives the same episodes
    env_again, planner_again, _ = build(seed=0)
    with torch.no_grad():
        first_again = env_again.rollout(20, planner_again)
        second_again = env_again.rollout(20, planner_again)
    torch.testing.assert_close(first_again["action"], first["action"], rtol=0, atol=0)
    torch.testing.assert_close(second_again["action"], second["action"], rtol=0, atol=0)
