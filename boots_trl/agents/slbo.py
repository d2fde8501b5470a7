"""SLBO of the toy experiments (`app:implement_toy`, "TRPO"): PPO inside the learned model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import ReplayBuffer, TensorSpec
from torchrl.modules import EGreedyModule, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from boots_trl import keys
from boots_trl.agents.categorical import GreedyPolicy, make_categorical_actor, relu_mlp
from boots_trl.agents.dqn import toy_epsilon
from boots_trl.agents.imagination import imagine_rollouts
from boots_trl.agents.updates import gradient_step


@dataclass(frozen=True)
class SLBOConfig:
    """`app:implement_toy` "TRPO" list (PPO as the policy optimiser), plus PPO's own knobs."""

    policy_width: int = 512  # "number of hidden neurons in policy-net: 512"
    value_width: int = 512  # "number of hidden neurons in value-net: 512"
    lr: float = 1e-3  # "Adam with learning rate 0.001"
    policy_steps: int = 5  # "number of policy optimization step: 5" (PPO iterations per batch)
    virtual_episodes: int = 256  # model episodes of H steps per PPO iteration
    epochs: int = 1  # passes over each iteration's virtual data
    batch_size: int = 128  # PPO minibatch (DQN's batch size)
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.01
    gae_lambda: float = 0.95
    gamma: float = 1.0
    epsilon_decay: float = 20_000.0  # eps = 0.01 + 0.89 exp(-t / 20000) per real episode


@dataclass
class SLBOAgent:
    """What :func:`make_slbo` returns: the TorchRL pieces of SLBO with PPO."""

    cfg: SLBOConfig
    logits_net: torch.nn.Module  # bare policy MLP [*B, d] -> [*B, A] (piece counting)
    actor: ProbabilisticActor  # samples "action", writes its log-probability
    critic: ValueOperator  # V(s) -> "state_value"
    greedy: GreedyPolicy  # argmax of the logits: the evaluated policy
    exploration: EGreedyModule
    policy: TensorDictSequential  # actor then epsilon-greedy (real-env collection)
    loss: ClipPPOLoss
    advantage: GAE
    optimizer: torch.optim.Optimizer

    def epsilon(self, episode: int) -> float:
        """Behaviour epsilon at the ``episode``-th real episode."""
        return toy_epsilon(episode, self.cfg.epsilon_decay)


def make_slbo(
    action_spec: TensorSpec,
    observation_dim: int = 1,
    cfg: SLBOConfig | None = None,
    *,
    observation_key: str = keys.OBSERVATION,
    dtype: torch.dtype = torch.float32,
) -> SLBOAgent:
    """PPO (``ClipPPOLoss`` + ``GAE``) with 512-unit policy and value nets (`app:implement_toy`)."""
    cfg = cfg or SLBOConfig()
    for name in ("policy_steps", "virtual_episodes", "epochs", "batch_size"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    logits_net, actor = make_categorical_actor(
        action_spec, observation_dim, cfg.policy_width, observation_key=observation_key, dtype=dtype
    )
    critic = ValueOperator(relu_mlp(observation_dim, 1, cfg.value_width, dtype), [observation_key])
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        loss_critic_type="l2",
        normalize_advantage=True,
    )
    advantage = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=critic)
    exploration = EGreedyModule(action_spec, eps_init=1.0, eps_end=1.0)
    exploration.eps.fill_(toy_epsilon(0, cfg.epsilon_decay))
    policy = TensorDictSequential(actor, exploration)
    optimizer = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    return SLBOAgent(
        cfg,
        logits_net,
        actor,
        critic,
        GreedyPolicy(logits_net),
        exploration,
        policy,
        loss,
        advantage,
        optimizer,
    )


def real_start_states(real_buffer: ReplayBuffer, num: int) -> TensorDictBase:
    """``num`` start states (``step_count == 0``) drawn uniformly from the real replay."""
    stored = real_buffer[:]
    starts = stored[stored.get(keys.STEP_COUNT)[..., 0] == 0]
    if starts.numel() == 0:
        raise ValueError("the real replay holds no start state (step_count == 0): collect first")
    index = torch.randint(starts.numel(), (num,))
    return starts[index].select(keys.OBSERVATION, keys.STEP_COUNT)


def slbo_iteration(
    agent: SLBOAgent,
    model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    reward_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    real_buffer: ReplayBuffer,
    horizon: int,
    *,
    time_feature: bool = False,
) -> TensorDictBase:
    """SLBO's inner loop (Luo et al. 2019, Alg. 2 with PPO): ``policy_steps`` PPO iterations.

    Each iteration imagines ``virtual_episodes`` whole H-step episodes in the learned model
    (known reward, starts = real start states), computes GAE advantages and makes ``epochs``
    passes of clipped-PPO minibatch steps. Returns the last step's losses.
    """
    cfg = agent.cfg
    for _ in range(cfg.policy_steps):
        start = real_start_states(real_buffer, cfg.virtual_episodes)
        rollout, _ = imagine_rollouts(
            model, reward_fn, agent.actor, start, horizon, horizon, time_feature=time_feature
        )
        with torch.no_grad():
            agent.advantage(rollout)
        flat = rollout.reshape(-1)
        for _ in range(cfg.epochs):
            for index in torch.randperm(flat.numel()).split(cfg.batch_size):
                losses = gradient_step(agent.loss, agent.optimizer, flat[index])
    return losses
