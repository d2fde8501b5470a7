"""MBPO on MuJoCo (Janner et al. 2019, Alg. 2): branched model rollouts and mixed SAC batches.

The pure pieces; the loop lives in :mod:`boots_trl.training.algorithms` (``mbpo_boots``):
every ``model_train_interval`` env steps the ensemble is trained on the real data and
``rollout_batch_size`` real states are rolled ``k`` steps through it by the current policy
(a random elite and a Gaussian draw per sample and step); each env step then runs ``G``
(``updates_per_step``) SAC updates on batches of ``real_ratio`` real and ``1 - real_ratio``
model transitions. Defaults: the authors' HalfCheetah settings (examples/config/*/0.py of
jannerm/mbpo, docs/mbpo.md).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer

from boots_trl.agents.config import BranchedRolloutConfig
from boots_trl.agents.mbsac import SAC_KEYS


def rollout_length(schedule: tuple[int, ...], epoch: float) -> int:
    """MBPO's linear rollout-length schedule: ``min_length`` until ``min_epoch``, rising to
    ``max_length`` at ``max_epoch``, then constant."""
    low_epoch, high_epoch, low, high = schedule
    fraction = min(max((epoch - low_epoch) / (high_epoch - low_epoch), 0.0), 1.0)
    return int(low + fraction * (high - low))


def model_buffer_capacity(cfg: BranchedRolloutConfig, length: int) -> int:
    """Model transitions kept: ``retain_epochs x length x rollout_batch_size x rounds per
    epoch`` (MBPO's ``model_retain_epochs * model_steps_per_epoch``)."""
    rounds_per_epoch = cfg.epoch_length / cfg.model_train_interval
    per_epoch = cfg.rollout_batch_size * length * rounds_per_epoch
    return int(math.ceil(cfg.model_retain_epochs * per_epoch))


def resize_model_buffer(buffer: ReplayBuffer | None, capacity: int) -> ReplayBuffer:
    """A model buffer of ``capacity`` holding the newest transitions of ``buffer``."""
    if buffer is not None and buffer.storage.max_size == capacity:
        return buffer
    resized = ReplayBuffer(storage=LazyTensorStorage(capacity))
    if buffer is not None and len(buffer):
        kept = buffer.storage[: len(buffer)]
        resized.extend(kept[-capacity:])
    return resized


def mixed_batch(
    real: ReplayBuffer, model: ReplayBuffer | None, batch_size: int, real_ratio: float
) -> TensorDictBase:
    """``round(real_ratio * batch)`` real and the rest model transitions (real only while the
    model buffer is empty)."""
    num_real = batch_size if model is None or not len(model) else round(real_ratio * batch_size)
    parts = [real.sample(num_real).select(*SAC_KEYS)] if num_real else []
    if num_real < batch_size:
        parts.append(model.sample(batch_size - num_real).select(*SAC_KEYS))
    return torch.cat(parts, 0)
