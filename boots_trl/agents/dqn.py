"""DQN of the toy experiments (`app:implement_toy`): TorchRL's ``DQNLoss`` + ``QValueActor``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictSequential
from torchrl.data import TensorSpec
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from boots_trl import keys


@dataclass(frozen=True)
class DQNConfig:
    """`app:implement_toy` hyper-parameters (PyTorch-tutorial DQN)."""

    width: int = 64  # one hidden ReLU layer
    lr: float = 1e-3  # SGD
    momentum: float = 0.9
    target_update_interval: int = 50  # updates between hard target copies
    batch_size: int = 128
    buffer_size: int = 10_000
    gamma: float = 1.0  # the listed MDP is undiscounted over H = 10
    # l2, not the PyTorch tutorial's smooth_l1: with a stationary Q (no time input) the Huber
    # loss regresses towards the median TD target, ignores the 10% terminal targets and Q
    # grows without bound (measured: Q ~ 40 after 1e3 trajectories; docs/toy.md)
    loss_function: str = "l2"


@dataclass
class DQNAgent:
    """What :func:`make_dqn` returns: the TorchRL pieces of one DQN."""

    qnet: torch.nn.Module  # the bare MLP: observation [*B, d] -> Q [*B, A]
    actor: QValueActor  # greedy: writes "action", "action_value", "chosen_action_value"
    exploration: EGreedyModule  # set ``exploration.eps`` with :func:`toy_epsilon`
    policy: TensorDictSequential  # actor then epsilon-greedy (collection policy)
    loss: DQNLoss
    target_updater: HardUpdate
    optimizer: torch.optim.Optimizer


def toy_epsilon(episode: int | float, decay: float = 200.0) -> float:
    """`app:implement_toy`: ``eps = 0.01 + 0.89 exp(-t / decay)`` at the ``t``-th episode.

    ``decay`` is 200 for DQN (and BOOTS, model-based planning, MBPO) and 20000 for SLBO.
    """
    if decay <= 0:
        raise ValueError(f"epsilon decay must be > 0, got {decay}")
    return 0.01 + 0.89 * math.exp(-float(episode) / decay)


def make_dqn(
    action_spec: TensorSpec,
    observation_dim: int = 1,
    cfg: DQNConfig | None = None,
    *,
    observation_key: str = keys.OBSERVATION,
    dtype: torch.dtype = torch.float32,
) -> DQNAgent:
    """DQN of `app:implement_toy`: one-hidden-layer ReLU Q-net, SGD(1e-3, 0.9), target every 50.

    Args:
        action_spec: the *unbatched* categorical action spec (``env.action_spec_unbatched``).
        observation_dim: input size of the Q-net (1, or 2 with the time feature).
        cfg: hyper-parameters; ``DQNConfig()`` by default.
        observation_key: key the Q-net reads.
        dtype: parameter dtype (match the env's observation dtype).
    """
    cfg = cfg or DQNConfig()
    if cfg.width < 1:
        raise ValueError(f"width must be >= 1, got {cfg.width}")
    num_actions = int(action_spec.space.n)
    qnet = MLP(
        in_features=observation_dim,
        out_features=num_actions,
        num_cells=[cfg.width],
        activation_class=torch.nn.ReLU,
    ).to(dtype)
    actor = QValueActor(qnet, in_keys=[observation_key], spec=action_spec)
    exploration = EGreedyModule(action_spec, eps_init=toy_epsilon(0), eps_end=toy_epsilon(0))
    policy = TensorDictSequential(actor, exploration)
    loss = DQNLoss(actor, loss_function=cfg.loss_function, delay_value=True)
    loss.make_value_estimator(gamma=cfg.gamma)
    target_updater = HardUpdate(loss, value_network_update_interval=cfg.target_update_interval)
    optimizer = torch.optim.SGD(qnet.parameters(), lr=cfg.lr, momentum=cfg.momentum)
    return DQNAgent(qnet, actor, exploration, policy, loss, target_updater, optimizer)
