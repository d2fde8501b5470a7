"""MBPO's probabilistic ensemble dynamics model (Janner et al. 2019; Chua et al. 2018, PETS).

``E`` members, each an MLP of ``layers`` swish layers of ``hidden`` units predicting a Gaussian
``N(mu_e, exp(logvar_e))`` over the normalized state delta, all members in one batched matmul
per layer (weights ``[E, in, out]``, never a Python loop over members). As in jannerm/mbpo
(``mbpo/models/bnn.py``, ``constructor.py``; the numbers are in docs/mbpo.md):

- log-variance soft-bounded by learned ``max_logvar`` (init 0.5) and ``min_logvar`` (init -10):
  ``logvar = max - softplus(max - raw)``, then ``min + softplus(logvar - min)``;
- loss per member ``mean((mu - y)^2 * exp(-logvar)) + mean(logvar)`` (Gaussian NLL up to
  constants), summed over members, plus ``0.01 * (sum(max_logvar) - sum(min_logvar))`` and
  per-layer weight decay ``wd_l * ||W_l||^2 / 2`` (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4);
- each member trains on its own bootstrap batch; a held-out split picks the ``num_elites``
  (5) members with the lowest held-out MSE, and :func:`fit_gaussian_ensemble` stops when no
  member improved its held-out loss by more than 1% for ``patience`` epochs (MBPO: 5),
  keeping each member's best weights.

Departures, on purpose: the target is the delta normalized by running statistics (the other
models here do the same) and the reward is not predicted (the MuJoCo rewards are known
functions of ``(s, a, s')``).

Predictions (``prediction``): ``"mean"`` (the elites' mean of ``mu``: deterministic, what
BOOTS plans with by default), ``"sample"`` (a random elite per sample and a draw from its
Gaussian: MBPO's rollouts, PETS' trajectory sampling per step).
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F
from torchrl.data import ReplayBuffer

from boots_trl.models.base import NormalizedDeltaDynamics
from boots_trl.models.config import PREDICTIONS, STOP_ON
from boots_trl.models.data import holdout_split, replay_transitions

MBPO_WEIGHT_DECAYS = (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4)


def mbpo_weight_decays(layers: int) -> tuple[float, ...]:
    """MBPO's per-layer decays for ``layers`` hidden layers (+ the output layer): its four
    hidden values, the last repeated for deeper nets, then 1e-4."""
    hidden = list(MBPO_WEIGHT_DECAYS[:-1][:layers])
    hidden += [MBPO_WEIGHT_DECAYS[-2]] * (layers - len(hidden))
    return (*hidden, MBPO_WEIGHT_DECAYS[-1])


class EnsembleLinear(torch.nn.Module):
    """``E`` independent linear layers applied in one batched matmul: ``[E, *B, in] -> out``."""

    def __init__(self, num_members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.weight = torch.nn.Parameter(torch.empty(num_members, in_features, out_features))
        self.bias = torch.nn.Parameter(torch.zeros(num_members, 1, out_features))
        # MBPO: truncated normal, std 1 / (2 sqrt(in))
        torch.nn.init.trunc_normal_(self.weight, std=1.0 / (2.0 * math.sqrt(in_features)))

    def forward(self, x: torch.Tensor, members: torch.Tensor | None = None) -> torch.Tensor:
        """``x [E', N, in]`` -> ``[E', N, out]``: all members, or the ``members [E']`` listed."""
        if members is None:
            return torch.baddbmm(self.bias, x, self.weight)
        return torch.baddbmm(self.bias[members], x, self.weight[members])


def soft_bound_logvar(
    raw: torch.Tensor, max_logvar: torch.Tensor, min_logvar: torch.Tensor
) -> torch.Tensor:
    """MBPO's soft clamp of the log-variance into ``(min_logvar, max_logvar)``."""
    logvar = max_logvar - F.softplus(max_logvar - raw)
    return min_logvar + F.softplus(logvar - min_logvar)


def gaussian_nll_per_member(
    mean: torch.Tensor, logvar: torch.Tensor, target: torch.Tensor
) -> torch.Tensor:
    """``[E]``: ``mean((mu - y)^2 exp(-logvar)) + mean(logvar)`` over rows and dims."""
    reduce = tuple(range(1, mean.ndim))
    return ((mean - target).pow(2) * torch.exp(-logvar)).mean(reduce) + logvar.mean(reduce)


class GaussianEnsembleDynamics(NormalizedDeltaDynamics):
    """MBPO's ensemble as a :class:`~boots_trl.models.WorldModel` (see the module docstring).

    Args:
        obs_dim, action_dim: sizes.
        num_members: ensemble size ``E`` (MBPO: 7).
        num_elites: members used for predictions (MBPO: 5).
        hidden, layers: width and number of swish hidden layers (MBPO: 200, 4).
        weight_decays: per linear layer (``layers + 1`` values; default
            :func:`mbpo_weight_decays`, MBPO's values for 4 layers).
        normalize_action: normalize the action input (else ``clip(a, -1, 1)``).
        prediction: ``"mean"`` or ``"sample"``.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        num_members: int = 7,
        num_elites: int = 5,
        hidden: int = 200,
        layers: int = 4,
        weight_decays: tuple[float, ...] | None = None,
        normalize_action: bool = True,
        prediction: str = "mean",
    ) -> None:
        if not 1 <= num_elites <= num_members:
            raise ValueError(
                f"num_elites must be in [1, num_members={num_members}], got {num_elites}"
            )
        if hidden < 1 or layers < 1:
            raise ValueError(f"hidden and layers must be >= 1, got {hidden}, {layers}")
        weight_decays = mbpo_weight_decays(layers) if weight_decays is None else weight_decays
        if len(weight_decays) != layers + 1:
            raise ValueError(
                f"weight_decays needs one value per linear layer ({layers + 1}), got "
                f"{len(weight_decays)}"
            )
        sizes = [obs_dim + action_dim] + [hidden] * layers + [2 * obs_dim]
        net = torch.nn.ModuleList(
            EnsembleLinear(num_members, a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        )
        super().__init__(obs_dim, action_dim, net, normalize_action)
        self.num_members, self.num_elites = num_members, num_elites
        self.weight_decays = tuple(weight_decays)
        self.prediction = prediction
        self.max_logvar = torch.nn.Parameter(torch.full((obs_dim,), 0.5))
        self.min_logvar = torch.nn.Parameter(torch.full((obs_dim,), -10.0))
        self.register_buffer("elites", torch.arange(num_elites))
        self.set_prediction(prediction)

    def set_prediction(self, prediction: str) -> GaussianEnsembleDynamics:
        """Choose ``"mean"`` or ``"sample"`` predictions; returns ``self``."""
        if prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {PREDICTIONS}, got {prediction!r}")
        self.prediction = prediction
        return self

    def network_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``[norm(s), norm(a) or clip(a)]``, the input every member sees."""
        action_in = (
            self.action_norm.normalize(action) if self.normalize_action else action.clamp(-1, 1)
        )
        return torch.cat([self.obs_norm.normalize(obs), action_in], -1)

    def member_distributions(
        self, x: torch.Tensor, members: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x [E', N, in]`` (a row set per member: all ``E``, or the ``members`` listed) ->
        ``(mu, logvar)`` ``[E', N, d]``."""
        for layer in self.net[:-1]:
            x = F.silu(layer(x, members))
        mean, raw = self.net[-1](x, members).chunk(2, dim=-1)
        return mean, soft_bound_logvar(raw, self.max_logvar, self.min_logvar)

    def predict_members(
        self, obs: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member on the same ``obs [*B, d]``: ``(mu, logvar)`` ``[E, *B, d]``."""
        x = self.network_input(obs, action)
        batch = x.shape[:-1]
        rows = x.reshape(1, -1, x.shape[-1]).expand(self.num_members, -1, -1)
        mean, logvar = self.member_distributions(rows)
        return mean.reshape(self.num_members, *batch, -1), logvar.reshape(
            self.num_members, *batch, -1
        )

    def predict_normalized_delta(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The elites' mean ``mu`` (``"mean"``), a random elite's Gaussian draw (``"sample"``),
        or (``"trajectory"``) row ``r`` of the call's flattened batch by elite ``r mod E``'s
        ``mu``: a planner whose candidate layout is the same at every depth keeps each
        candidate with one member (PETS's trajectory sampling, TS-inf, without the noise)."""
        if self.prediction == "trajectory":
            rows = torch.arange(obs[..., 0].numel(), device=obs.device)
            pick = (rows % self.num_elites).reshape(obs.shape[:-1])
            return self.predict_picked(obs, action, pick)[0]
        if self.prediction == "mean":
            x = self.network_input(obs, action)
            rows = x.reshape(1, -1, x.shape[-1]).expand(self.num_elites, -1, -1)
            mean, _ = self.member_distributions(rows, self.elites)
            return mean.mean(0).reshape(*obs.shape[:-1], -1)
        pick = torch.randint(self.num_elites, obs.shape[:-1], device=obs.device)
        mu, logvar = self.predict_picked(obs, action, pick)
        return mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)

    def predict_picked(
        self, obs: torch.Tensor, action: torch.Tensor, pick: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mu, logvar) [*B, d]`` of elite ``elites[pick]`` for each row, each row computed by
        its own member only: rows grouped by member, padded to the largest group, one batched
        call (no Python loop over members, ~1/E of computing every member on every row)."""
        x = self.network_input(obs, action).reshape(-1, self.obs_dim + self.action_dim)
        pick = pick.reshape(-1)
        counts = torch.bincount(pick, minlength=self.num_elites)
        order = torch.argsort(pick, stable=True)
        group = pick[order]
        position = torch.arange(len(pick), device=pick.device) - (counts.cumsum(0) - counts)[group]
        padded = x.new_zeros(self.num_elites, int(counts.max()), x.shape[-1])
        padded[group, position] = x[order]
        mean, logvar = self.member_distributions(padded, self.elites)
        mu, lv = (
            mean.new_empty(len(pick), mean.shape[-1]),
            mean.new_empty(len(pick), mean.shape[-1]),
        )
        mu[order], lv[order] = mean[group, position], logvar[group, position]
        return mu.reshape(*obs.shape[:-1], -1), lv.reshape(*obs.shape[:-1], -1)

    def training_loss(
        self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """MBPO's loss on per-member batches ``[E, N, *]``: ``(total, nll per member [E])``."""
        mean, logvar = self.member_distributions(self.network_input(obs, action))
        nll = gaussian_nll_per_member(mean, logvar, self.delta_norm.normalize(next_obs - obs))
        decay = sum(
            wd * layer.weight.pow(2).sum() / 2
            for wd, layer in zip(self.weight_decays, self.net, strict=True)
        )
        bound = 0.01 * (self.max_logvar.sum() - self.min_logvar.sum())
        return nll.sum() + decay + bound, nll.detach()

    @torch.no_grad()
    def member_nll(
        self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
    ) -> torch.Tensor:
        """``[E]``: each member's Gaussian NLL (up to constants, the training loss's term) of
        the normalized delta."""
        mean, logvar = self.predict_members(obs, action)
        target = self.delta_norm.normalize(next_obs - obs)
        return gaussian_nll_per_member(mean, logvar, target)

    @torch.no_grad()
    def member_mse(
        self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
    ) -> torch.Tensor:
        """``[E]``: each member's MSE of ``mu`` against the normalized delta."""
        mean, _ = self.predict_members(obs, action)
        target = self.delta_norm.normalize(next_obs - obs)
        return (mean - target).pow(2).mean(tuple(range(1, mean.ndim)))


def fit_gaussian_ensemble(
    model: GaussianEnsembleDynamics,
    replay_buffer: ReplayBuffer,
    max_steps: int,
    batch_size: int = 256,
    *,
    optimizer: torch.optim.Optimizer | None = None,
    validation_fraction: float = 0.2,
    patience: int = 5,
    grad_clip: float = 1000.0,
    generator: torch.Generator | None = None,
    stop_on: str = "mse",
) -> dict:
    """MBPO's model training: bootstrap batches, held-out early stopping, elites.

    Per epoch (``ceil(n_train / batch_size)`` Adam steps, each member on its own bootstrap
    rows) the held-out MSE of every member is measured; a member's weights are kept when it
    improved by more than 1%; training stops after ``patience`` epochs without any
    improvement, or at ``max_steps``. Each member ends on its best weights; the ``elites``
    are the members with the lowest held-out score. ``stop_on``: the held-out score, ``"mse"``
    of the mean (MBPO's), or ``"nll"``, the Gaussian negative log-likelihood the members are
    trained on, which also watches the variance head. Returns ``train_loss``, ``val_mse`` (of
    the elites' mean prediction), ``member_val_mse``, ``member_val_nll``, ``elites``,
    ``steps``, ``epochs``.
    """
    if stop_on not in STOP_ON:
        raise ValueError(f"stop_on must be one of {STOP_ON}, got {stop_on!r}")
    if max_steps < 0 or batch_size < 1 or patience < 1:
        raise ValueError(
            f"max_steps must be >= 0, batch_size and patience >= 1, got {max_steps}, "
            f"{batch_size}, {patience}"
        )
    obs, action, next_obs = replay_transitions(model, replay_buffer)
    train_index, val_index = holdout_split(obs.shape[0], validation_fraction)
    if optimizer is None:
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    members = model.num_members
    steps_per_epoch = max(1, math.ceil(len(train_index) / batch_size))
    score = model.member_mse if stop_on == "mse" else model.member_nll
    best = torch.full((members,), float("inf"))
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    stale, steps, epochs, train_loss = 0, 0, 0, float("nan")
    model.train()
    while steps < max_steps and stale < patience:
        for _ in range(min(steps_per_epoch, max_steps - steps)):
            rows = train_index[
                torch.randint(len(train_index), (members, batch_size), generator=generator)
            ]
            loss, _ = model.training_loss(obs[rows], action[rows], next_obs[rows])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
            optimizer.step()
            steps, train_loss = steps + 1, float(loss.detach())
        epochs += 1
        held_out = score(obs[val_index], action[val_index], next_obs[val_index])
        # MBPO: by more than 1% (of |best|: the NLL may be negative)
        improved = torch.isinf(best) | (best - held_out > 0.01 * best.abs())
        if improved.any():
            state = model.state_dict()
            for name, value in state.items():
                if name.startswith("net."):  # member weights live on dim 0
                    best_state[name][improved] = value.detach()[improved]
                else:
                    best_state[name] = value.detach().clone()
            best = torch.where(improved, held_out, best)
            stale = 0
        else:
            stale += 1
    model.load_state_dict(best_state)
    model.eval()
    member_val = model.member_mse(obs[val_index], action[val_index], next_obs[val_index])
    member_nll = model.member_nll(obs[val_index], action[val_index], next_obs[val_index])
    ranking = member_val if stop_on == "mse" else member_nll
    model.elites.copy_(ranking.argsort()[: model.num_elites].sort().values)
    with torch.no_grad():
        prediction, model.prediction = model.prediction, "mean"
        delta = model.predict_normalized_delta(obs[val_index], action[val_index])
        model.prediction = prediction
        target = model.delta_norm.normalize(next_obs[val_index] - obs[val_index])
        val_mse = float((delta - target).pow(2).mean())
    return {
        "train_loss": train_loss,
        "val_mse": val_mse,
        "member_val_mse": member_val.tolist(),
        "member_val_nll": member_nll.tolist(),
        "elites": model.elites.tolist(),
        "steps": steps,
        "epochs": epochs,
    }


class EnsemblePredictionView(torch.nn.Module):
    """``(obs, action) -> next obs`` of ``model`` predicting with ``prediction``, whatever the
    model's own setting (which training and imagination use) is; for planners."""

    def __init__(self, model: GaussianEnsembleDynamics, prediction: str) -> None:
        super().__init__()
        if prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {PREDICTIONS}, got {prediction!r}")
        self.model, self.prediction = model, prediction

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        saved = self.model.prediction
        self.model.prediction = self.prediction
        try:
            return self.model.next_observation(obs, action)
        finally:
            self.model.prediction = saved
