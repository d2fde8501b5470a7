"""Learned dynamics of the 1-D toy MDPs (`app:implement_toy`: model-net 32 hidden, Adam 1e-3)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer
from torchrl.modules import MLP

from boots_trl import keys
from boots_trl.models.base import WorldModel


class ToyDynamicsModel(WorldModel):
    """``f_hat(s, a)``: ``[s, one_hot(a)] -> s'`` with one hidden ReLU layer of 32 units.

    A :class:`~boots_trl.models.base.WorldModel`: ``model(observation [*B, d], action [*B] int)
    -> next state [*B, state_dim]`` (the first ``state_dim`` entries of the observation are the
    state; a time feature is not predicted), or ``model(td)`` writing ``("next",
    "observation")``. With ``clamp=True`` (the default) outputs are clipped into the state
    space ``[0, 1)``, so planning never queries ``Q`` outside the states it was trained on;
    training uses the raw output (``clamp=False``) so the MSE gradient is never cut.
    """

    def __init__(self, num_actions: int, hidden: int = 32, state_dim: int = 1) -> None:
        super().__init__()
        if num_actions < 1 or hidden < 1:
            raise ValueError(f"num_actions and hidden must be >= 1, got {num_actions}, {hidden}")
        self.num_actions = num_actions
        self.state_dim = state_dim
        self.net = MLP(
            in_features=state_dim + num_actions,
            out_features=state_dim,
            num_cells=[hidden],
            activation_class=torch.nn.ReLU,
        )

    def next_observation(
        self, observation: torch.Tensor, action: torch.Tensor, clamp: bool = True
    ) -> torch.Tensor:
        """Predicted next state ``[*B, state_dim]`` (clipped into ``[0, 1)`` if ``clamp``)."""
        state = observation[..., : self.state_dim]
        one_hot = torch.nn.functional.one_hot(action.long(), self.num_actions).to(state.dtype)
        weight = self.net[0].weight
        out = self.net(torch.cat((state, one_hot), -1).to(weight.dtype)).to(state.dtype)
        if clamp:
            out = out.clamp(0.0, 1.0 - 1e-6)
        return out


def fit_dynamics(
    model: ToyDynamicsModel,
    optimizer: torch.optim.Optimizer,
    buffer: ReplayBuffer,
    num_steps: int,
) -> float:
    """``num_steps`` Adam steps of MSE ``||f_hat(s, a) - s'||^2`` on replay batches; last loss."""
    if num_steps < 0:
        raise ValueError(f"num_steps must be >= 0, got {num_steps}")
    if len(buffer) == 0:
        raise ValueError("the replay buffer is empty: collect data before fitting the model")
    loss = torch.tensor(float("nan"))
    model.train()
    for _ in range(num_steps):
        batch: TensorDictBase = buffer.sample()
        prediction = model(batch.get(keys.OBSERVATION), batch.get(keys.ACTION), clamp=False)
        target = batch.get((keys.NEXT, keys.OBSERVATION))[..., : model.state_dim]
        loss = torch.nn.functional.mse_loss(prediction, target.to(prediction.dtype))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    model.eval()
    return float(loss.detach())
