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

    A :class:`~boots_trl.models.base.WorldModel`: ``model(observation [*B, d], action [*B] int)``
    or ``model(td)`` writing ``("next", "observation")``. The first ``state_dim`` observation
    entries are the state. Without ``horizon`` the output is the next state
    ``[*B, state_dim]`` (:func:`~boots_trl.training.imagine_rollouts` adds the time itself);
    with ``horizon`` an observation that carries the time feature ``t / H`` after the state
    gets the full next observation ``[s', (t + 1) / H]``, which is what a planner needs.
    With ``clamp=True`` (the default) predicted states are clipped into the state space
    ``[0, 1)``, so planning never queries ``Q`` outside the states it was trained on;
    training uses the raw output (:meth:`next_state` with ``clamp=False``) so the MSE gradient
    is never cut.
    """

    def __init__(
        self, num_actions: int, hidden: int = 32, state_dim: int = 1, horizon: int | None = None
    ) -> None:
        super().__init__()
        if num_actions < 1 or hidden < 1:
            raise ValueError(f"num_actions and hidden must be >= 1, got {num_actions}, {hidden}")
        if horizon is not None and horizon < 1:
            raise ValueError(f"horizon must be >= 1 (or None), got {horizon}")
        self.num_actions = num_actions
        self.state_dim = state_dim
        self.horizon = horizon
        self.net = MLP(
            in_features=state_dim + num_actions,
            out_features=state_dim,
            num_cells=[hidden],
            activation_class=torch.nn.ReLU,
        )

    def next_state(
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

    def next_observation(
        self, observation: torch.Tensor, action: torch.Tensor, clamp: bool = True
    ) -> torch.Tensor:
        """The next state, followed by the advanced time feature when the model has ``horizon``."""
        next_state = self.next_state(observation, action, clamp)
        extra = observation.shape[-1] - self.state_dim
        if self.horizon is None or extra == 0:
            return next_state
        if extra != 1:
            raise ValueError(
                f"observation has {observation.shape[-1]} entries; a model with horizon expects "
                f"the state ({self.state_dim}) and at most one time feature t / H"
            )
        time = observation[..., self.state_dim :] + 1.0 / self.horizon
        return torch.cat((next_state, time), -1)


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
        prediction = model.next_state(
            batch.get(keys.OBSERVATION), batch.get(keys.ACTION), clamp=False
        )
        target = batch.get((keys.NEXT, keys.OBSERVATION))[..., : model.state_dim]
        loss = torch.nn.functional.mse_loss(prediction, target.to(prediction.dtype))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    model.eval()
    return float(loss.detach())
