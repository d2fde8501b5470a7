"""Categorical policy heads shared by the toy MBPO and SLBO agents (`app:implement_toy`)."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor

from boots_trl import keys

LOGITS = "logits"  # written by the policy net, read by the categorical distribution


def relu_mlp(in_features: int, out_features: int, width: int, dtype: torch.dtype) -> MLP:
    """One hidden ReLU layer (`app:implement_toy`: "one hidden-layer"), countable by pieces."""
    if width < 1:
        raise ValueError(f"width must be >= 1, got {width}")
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=[width],
        activation_class=torch.nn.ReLU,
    ).to(dtype)


class GreedyPolicy(torch.nn.Module):
    """``a = argmax_a logits(s)``: the greedy (evaluation) policy of a categorical net."""

    def __init__(self, logits_net: torch.nn.Module) -> None:
        super().__init__()
        self.logits_net = logits_net

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.logits_net(observation).argmax(-1)


def make_categorical_actor(
    action_spec: TensorSpec,
    observation_dim: int,
    width: int,
    *,
    observation_key: str = keys.OBSERVATION,
    dtype: torch.dtype = torch.float32,
) -> tuple[MLP, ProbabilisticActor]:
    """``pi(a | s) = softmax(logits_net(s))`` as a TorchRL ``ProbabilisticActor`` (int actions).

    Returns the bare logits MLP (``[*B, d] -> [*B, A]``, for :func:`greedy_policy_pieces`)
    and the actor, which writes ``"logits"``, ``"action"`` ``[*B]`` and its log-probability.
    """
    num_actions = int(action_spec.space.n)
    logits_net = relu_mlp(observation_dim, num_actions, width, dtype)
    actor = ProbabilisticActor(
        TensorDictModule(logits_net, [observation_key], [LOGITS]),
        in_keys=[LOGITS],
        distribution_class=torch.distributions.Categorical,
        spec=action_spec,
        return_log_prob=True,
    )
    return logits_net, actor
