"""Learned MuJoCo dynamics for BOOTS (`alg:boots`, step 3): an MLP on the normalized delta.

``s' = s + mean_d + std_d * f([norm(s), norm(a)])``: the network predicts the normalized state
delta; running mean/std normalizers (buffers, so they are saved with ``state_dict``) for the
state, the action and the delta are updated from the replay data, as in the authors' model.
Two networks share that wrapper (:class:`~boots_trl.models.base.NormalizedDeltaDynamics`, a
:class:`~boots_trl.models.base.WorldModel`): :class:`DeltaMLPDynamics` (a plain ReLU MLP,
BOOTS-SAC's default) and :class:`~boots_trl.models.fixup.FixupDynamics` (the authors' MBSAC
model). Losses: ``"mse"`` (squared, ours for BOOTS-SAC) or ``"rms"`` (the authors' per-sample
root mean square of the normalized delta error, not squared).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torchrl.data import ReplayBuffer
from torchrl.modules import MLP

from boots_trl import keys
from boots_trl.models.base import NormalizedDeltaDynamics, RunningNormalizer
from boots_trl.models.config import LOSSES, DynamicsConfig
from boots_trl.models.data import holdout_split, replay_transitions
from boots_trl.models.ensemble import (
    GaussianEnsembleDynamics,
    fit_gaussian_ensemble,
)
from boots_trl.models.fixup import FixupDynamics

__all__ = [  # the model classes stay importable from here, where they used to live
    "DeltaMLPDynamics",
    "DynamicsConfig",
    "FixupDynamics",
    "NormalizedDeltaDynamics",
    "RunningNormalizer",
    "fit_dynamics_model",
    "fit_with_config",
    "make_dynamics_model",
    "normalized_delta_loss",
    "open_loop_errors",
]


class DeltaMLPDynamics(NormalizedDeltaDynamics):
    """The delta model with a plain ReLU MLP (``cells`` hidden layers)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        cells: tuple[int, ...] = (200,) * 4,
        normalize_action: bool = True,
    ) -> None:
        net = MLP(
            in_features=obs_dim + action_dim,
            out_features=obs_dim,
            num_cells=list(cells),
            activation_class=torch.nn.ReLU,
        )
        super().__init__(obs_dim, action_dim, net, normalize_action)


def make_dynamics_model(
    cfg: DynamicsConfig, obs_dim: int, action_dim: int
) -> NormalizedDeltaDynamics:
    """The model ``cfg.kind`` names."""
    cfg.validate()
    if cfg.kind == "ensemble":
        return GaussianEnsembleDynamics(
            obs_dim,
            action_dim,
            cfg.ensemble_members,
            cfg.ensemble_elites,
            cfg.ensemble_hidden,
            cfg.ensemble_layers,
            normalize_action=cfg.normalize_action,
            prediction=cfg.ensemble_prediction,
        )
    if cfg.kind == "fixup":
        return FixupDynamics(
            obs_dim, action_dim, cfg.fixup_units, cfg.fixup_blocks, cfg.normalize_action
        )
    return DeltaMLPDynamics(obs_dim, action_dim, cfg.cells, cfg.normalize_action)


def make_model_optimizer(model: torch.nn.Module, cfg: DynamicsConfig) -> torch.optim.Adam:
    """Adam at ``cfg.lr``; ``cfg.weight_decay`` except for an ensemble, whose per-layer decays
    are part of its loss (MBPO)."""
    decay = 0.0 if isinstance(model, GaussianEnsembleDynamics) else cfg.weight_decay
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=decay)


def normalized_delta_loss(
    model: NormalizedDeltaDynamics,
    obs: torch.Tensor,
    action: torch.Tensor,
    next_obs: torch.Tensor,
    kind: str = "mse",
) -> torch.Tensor:
    """Batch mean of the normalized-delta error: squared (``"mse"``) or per-sample RMS (authors)."""
    target = model.delta_norm.normalize(next_obs - obs)
    error = (model.predict_normalized_delta(obs, action) - target).pow(2).mean(-1)
    if kind == "rms":
        return (error + 1e-12).sqrt().mean()
    if kind == "mse":
        return error.mean()
    raise ValueError(f"loss must be one of {LOSSES}, got {kind!r}")


def fit_dynamics_model(
    model: NormalizedDeltaDynamics,
    replay_buffer: ReplayBuffer,
    steps: int,
    batch_size: int = 256,
    *,
    optimizer: torch.optim.Optimizer | None = None,
    validation_fraction: float = 0.1,
    grad_clip: float = 1000.0,
    loss: str = "mse",
    validate: bool = True,
    observation_key: str = keys.OBSERVATION,
    action_key: str = keys.ACTION,
    next_observation_key: tuple[str, str] = (keys.NEXT, keys.OBSERVATION),
    generator: torch.Generator | None = None,
) -> dict[str, float]:
    """``steps`` Adam steps on the buffer's transitions (`alg:boots` step 3, `alg:mbsac`).

    The normalizers first absorb the transitions added since the last call (all of them when
    the buffer has not wrapped). A fixed ``validation_fraction`` of storage slots (a hash of
    the index) is held out. Trains on ``loss`` (``"mse"`` or the authors' ``"rms"``); returns
    the last batch's ``train_loss`` and, if ``validate``, the validation MSE of the normalized
    delta (``val_mse``, NaN otherwise) and its RMS (``val_rms``).
    """
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    if steps < 0 or batch_size < 1:
        raise ValueError(f"steps must be >= 0 and batch_size >= 1, got {steps}, {batch_size}")
    obs, action, next_obs = replay_transitions(
        model, replay_buffer, observation_key, action_key, next_observation_key
    )
    train_index, val_index = holdout_split(obs.shape[0], validation_fraction)
    if optimizer is None:
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-5)

    def loss_on(idx: torch.Tensor, kind: str) -> torch.Tensor:
        return normalized_delta_loss(model, obs[idx], action[idx], next_obs[idx], kind)

    model.train()
    train_loss = torch.tensor(float("nan"))
    for _ in range(steps):
        pick = torch.randint(len(train_index), (batch_size,), generator=generator)
        batch_loss = loss_on(train_index[pick], loss)
        optimizer.zero_grad(set_to_none=True)
        batch_loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
        optimizer.step()
        train_loss = batch_loss.detach()
    model.eval()
    out = {"train_loss": float(train_loss), "val_mse": float("nan"), "val_rms": float("nan")}
    if validate and len(val_index):
        with torch.no_grad():
            out["val_mse"] = float(loss_on(val_index, "mse"))
            out["val_rms"] = float(loss_on(val_index, "rms"))
    return out


@torch.no_grad()
def open_loop_errors(
    model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    reward_fn: Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor],
    observations: torch.Tensor,
    actions: torch.Tensor,
    rewards: torch.Tensor,
    horizons: Sequence[int],
    state_scale: torch.Tensor | None = None,
) -> list[dict[str, float]]:
    """h-step open-loop errors of ``model`` along one real trajectory (BOOTS's k-step lookahead).

    From every start ``t``, apply the real actions ``a_t .. a_{t+h-1}`` in the model and compare
    with the real trajectory: the RMS state error at ``t + h`` (divided by ``state_scale``
    per dimension when given) and the mean absolute error of the h-step reward sum.

    Args:
        observations: ``[T + 1, d]`` real states ``s_0 .. s_T`` of one episode.
        actions: ``[T, m]``; rewards: ``[T]`` or ``[T, 1]`` (the real ones).
        horizons: the h to report (each ``1 <= h <= T``).
    """
    num_steps = actions.shape[0]
    if observations.shape[0] != num_steps + 1:
        raise ValueError(
            f"need T + 1 = {num_steps + 1} observations for {num_steps} actions, "
            f"got {observations.shape[0]}"
        )
    if not horizons or min(horizons) < 1 or max(horizons) > num_steps:
        raise ValueError(f"horizons must lie in [1, {num_steps}], got {list(horizons)}")
    rewards = rewards.reshape(num_steps)
    longest = max(horizons)
    starts = num_steps - longest + 1  # the same start states for every h
    state = observations[:starts]
    reward_sum = torch.zeros(starts, dtype=observations.dtype, device=observations.device)
    true_sum = torch.zeros_like(reward_sum)
    scale = 1.0 if state_scale is None else state_scale.to(observations.dtype)
    out = []
    for h in range(1, longest + 1):  # sequential in h by nature; batched over starts
        action = actions[h - 1 : h - 1 + starts]
        next_state = model(state, action).to(observations.dtype)
        reward_sum += reward_fn(state, action, next_state).reshape(starts)
        true_sum += rewards[h - 1 : h - 1 + starts]
        state = next_state
        if h in horizons:
            error = (state - observations[h : h + starts]) / scale
            out.append(
                {
                    "h": h,
                    "state_rms": float(error.pow(2).mean().sqrt()),
                    "reward_sum_mae": float((reward_sum - true_sum).abs().mean()),
                    "true_reward_sum_mean_abs": float(true_sum.abs().mean()),
                }
            )
    return out


def fit_with_config(
    model: NormalizedDeltaDynamics,
    replay_buffer: ReplayBuffer,
    steps: int,
    cfg: DynamicsConfig,
    optimizer: torch.optim.Optimizer,
    *,
    validate: bool = True,
) -> dict[str, float]:
    """:func:`fit_dynamics_model` with ``cfg``'s batch size, split, clip and loss (for an
    ensemble :func:`~boots_trl.models.ensemble.fit_gaussian_ensemble`, at most ``steps``)."""
    shared = {
        "optimizer": optimizer,
        "validation_fraction": cfg.validation_fraction,
        "grad_clip": cfg.grad_clip,
    }
    if isinstance(model, GaussianEnsembleDynamics):
        fit = fit_gaussian_ensemble(
            model,
            replay_buffer,
            steps,
            cfg.batch_size,
            patience=cfg.ensemble_patience,
            stop_on=cfg.ensemble_stop_on,
            **shared,
        )
        return {**fit, "val_rms": float("nan")}
    return fit_dynamics_model(
        model, replay_buffer, steps, cfg.batch_size, loss=cfg.loss, validate=validate, **shared
    )
