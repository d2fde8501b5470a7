"""MBPO of the toy experiments (`app:implement_toy`): discrete SAC on learned-model rollouts."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import ReplayBuffer, TensorSpec
from torchrl.modules import EGreedyModule, ProbabilisticActor
from torchrl.objectives import DiscreteSACLoss, HardUpdate

from boots_trl import keys
from boots_trl.agents.categorical import GreedyPolicy, make_categorical_actor, relu_mlp
from boots_trl.agents.dqn import toy_epsilon
from boots_trl.agents.imagination import imagine_rollouts
from boots_trl.agents.updates import gradient_step, make_replay_buffer


@dataclass(frozen=True)
class ToyMBPOConfig:
    """`app:implement_toy` MBPO list; "other hyper-parameters are kept the same as DQN"."""

    policy_width: int = 512  # not listed: the value-net's width (and SLBO's policy-net)
    value_width: int = 512  # "number of hidden neurons in value-net: 512"
    lr: float = 1e-3  # Adam for actor and critics (SAC's optimiser; the list names Adam 1e-3)
    alpha: float = 0.01  # "temperature tau = 0.01", fixed
    model_rollouts: int = 5  # M: model rollouts per iteration, from real replay states
    rollout_length: int = 5  # k: length of each model rollout
    policy_steps: int = 5  # G: SAC gradient steps per iteration, on model data
    target_update_interval: int = 50  # DQN's hard target copy, in SAC updates
    batch_size: int = 128
    buffer_size: int = 10_000  # real and model replay
    gamma: float = 1.0
    epsilon_decay: float = 200.0  # DQN's behaviour schedule on top of the sampled SAC action


@dataclass
class ToyMBPOAgent:
    """What :func:`make_toy_mbpo` returns: the TorchRL pieces of discrete MBPO."""

    cfg: ToyMBPOConfig
    logits_net: torch.nn.Module  # bare policy MLP [*B, d] -> [*B, A] (piece counting)
    qvalue: TensorDictModule  # Q template; the loss trains two functional copies of it
    actor: ProbabilisticActor  # samples "action" from softmax(logits)
    greedy: GreedyPolicy  # argmax of the logits: the evaluated policy
    exploration: EGreedyModule
    policy: TensorDictSequential  # actor then epsilon-greedy (real-env collection)
    loss: DiscreteSACLoss
    target_updater: HardUpdate
    optimizer: torch.optim.Optimizer
    model_buffer: ReplayBuffer  # D_model of MBPO

    def critic_net(self, index: int = 0) -> torch.nn.Module:
        """The trained ``index``-th Q MLP ``[*B, d] -> [*B, A]`` (a copy, for piece counting)."""
        qvalue = copy.deepcopy(self.qvalue)
        self.loss.qvalue_network_params[index].detach().clone().to_module(qvalue)
        return qvalue.module

    def epsilon(self, episode: int) -> float:
        """Behaviour epsilon at the ``episode``-th real episode."""
        return toy_epsilon(episode, self.cfg.epsilon_decay)


def make_toy_mbpo(
    action_spec: TensorSpec,
    observation_dim: int = 1,
    cfg: ToyMBPOConfig | None = None,
    *,
    observation_key: str = keys.OBSERVATION,
    dtype: torch.dtype = torch.float32,
) -> ToyMBPOAgent:
    """Discrete SAC (``DiscreteSACLoss``, fixed alpha = tau), 512 units (`app:implement_toy`)."""
    cfg = cfg or ToyMBPOConfig()
    for name in ("model_rollouts", "rollout_length", "policy_steps"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    if cfg.alpha <= 0:
        raise ValueError(f"alpha (temperature) must be > 0, got {cfg.alpha}")
    num_actions = int(action_spec.space.n)
    logits_net, actor = make_categorical_actor(
        action_spec, observation_dim, cfg.policy_width, observation_key=observation_key, dtype=dtype
    )
    qnet = relu_mlp(observation_dim, num_actions, cfg.value_width, dtype)
    qvalue = TensorDictModule(qnet, [observation_key], [keys.ACTION_VALUE])
    loss = DiscreteSACLoss(
        actor,
        qvalue,
        action_space="categorical",
        num_actions=num_actions,
        loss_function="l2",
        fixed_alpha=True,
        alpha_init=cfg.alpha,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    target_updater = HardUpdate(loss, value_network_update_interval=cfg.target_update_interval)
    exploration = EGreedyModule(action_spec, eps_init=1.0, eps_end=1.0)
    exploration.eps.fill_(toy_epsilon(0, cfg.epsilon_decay))
    policy = TensorDictSequential(actor, exploration)
    optimizer = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    model_buffer = make_replay_buffer(cfg.buffer_size, cfg.batch_size)
    return ToyMBPOAgent(
        cfg,
        logits_net,
        qvalue,
        actor,
        GreedyPolicy(logits_net),
        exploration,
        policy,
        loss,
        target_updater,
        optimizer,
        model_buffer,
    )


def toy_mbpo_iteration(
    agent: ToyMBPOAgent,
    model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    reward_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    real_buffer: ReplayBuffer,
    horizon: int,
    *,
    time_feature: bool = False,
) -> TensorDictBase:
    """One MBPO iteration (Janner et al. 2019, Alg. 2): M k-step rollouts, then G SAC steps.

    The ``M`` start states (with their time steps) are drawn uniformly from the real replay
    ``D_env``; the valid imagined transitions go to ``agent.model_buffer`` (``D_model``); the
    ``G`` SAC updates sample from ``D_model`` only. Returns the last update's losses.
    """
    cfg = agent.cfg
    if len(real_buffer) == 0:
        raise ValueError("the real replay buffer is empty: collect data before MBPO updates")
    index = torch.randint(len(real_buffer), (cfg.model_rollouts,))
    start = real_buffer[index].select(keys.OBSERVATION, keys.STEP_COUNT)
    rollout, valid = imagine_rollouts(
        model, reward_fn, agent.actor, start, cfg.rollout_length, horizon, time_feature=time_feature
    )
    agent.model_buffer.extend(rollout[valid].select(*_TRANSITION_KEYS))
    for _ in range(cfg.policy_steps):
        losses = gradient_step(agent.loss, agent.optimizer, agent.model_buffer.sample())
        agent.target_updater.step()
    return losses


_TRANSITION_KEYS = (
    keys.OBSERVATION,
    keys.STEP_COUNT,
    keys.ACTION,
    (keys.NEXT, keys.OBSERVATION),
    (keys.NEXT, keys.STEP_COUNT),
    (keys.NEXT, keys.REWARD),
    (keys.NEXT, keys.DONE),
    (keys.NEXT, keys.TERMINATED),
    (keys.NEXT, keys.TRUNCATED),
)
