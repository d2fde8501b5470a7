"""MBSAC (`alg:mbsac`): SAC on real transitions plus short imagined rollouts of a learned model.

Per real env step, ``policy_updates_per_step`` times: ``model_updates_per_policy_update`` Adam
steps of the dynamics model on real data, then one SAC update on ``real_batch_size`` real
transitions + ``virtual_starts`` replay states rolled ``rollout_length`` steps through the model
with the current stochastic policy (regenerated every update, no model buffer). The authors'
numbers (the authors' code, ``github.com/roosephu/boots``): 64 + 64 x 3 = 256, 8 updates per step on
HalfCheetah / Walker2d and 1 on Ant / Humanoid, model pretraining 10k steps on 10k random steps.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import ReplayBuffer

from boots_trl import keys
from boots_trl.agents.config import MBSACConfig
from boots_trl.agents.imagination import model_rollout
from boots_trl.agents.sac import SACAgent
from boots_trl.envs.model_env import LearnedModelEnv
from boots_trl.models.dynamics import DynamicsConfig, NormalizedDeltaDynamics, fit_with_config

# what SACLoss reads from a transition
SAC_KEYS = (
    keys.OBSERVATION,
    keys.ACTION,
    (keys.NEXT, keys.OBSERVATION),
    (keys.NEXT, keys.REWARD),
    (keys.NEXT, keys.DONE),
    (keys.NEXT, keys.TERMINATED),
)


@torch.no_grad()
def imagine(
    model_env: LearnedModelEnv,
    policy: TensorDictModuleBase,
    start_observation: torch.Tensor,
    length: int,
) -> TensorDictBase:
    """``[N * length]`` imagined transitions from ``start_observation [N, d]`` (`alg:mbsac`).

    Actions are sampled from the stochastic ``policy`` at each imagined state, by
    :func:`~boots_trl.agents.imagination.model_rollout` (TorchRL's ``model_env.rollout``
    from the given start states: no initial reset, no early stop; a finished element goes on
    from its last state, see ``LearnedModelEnv.maybe_reset``). Transitions after an imagined
    termination (when the env reports them) are dropped.

    The rollout gives what a hand-written step loop gives, at about its speed
    (``bench/imagination.py`` times the two side by side).
    """
    start = TensorDict({keys.OBSERVATION: start_observation}, [start_observation.shape[0]])
    rollout = model_rollout(model_env, policy, start, length)  # [N, length]
    # TorchRL's rollout is a lazy stack over the steps; masking it would give a lazy stack of
    # one TensorDict per kept transition, which torch.compile'd SAC traces element by element
    # (a Humanoid batch of ~250: ~10 minutes to compile). Made dense here, it stays one batch.
    rollout = rollout.select(*SAC_KEYS).contiguous()
    done = rollout.get((keys.NEXT, keys.DONE)).squeeze(-1)
    alive = torch.ones_like(done)
    alive[:, 1:] = ~done[:, :-1].cumsum(1).bool()
    return rollout[alive]


def mbsac_batch(
    replay_buffer: ReplayBuffer,
    model_env: LearnedModelEnv,
    policy: TensorDictModuleBase,
    cfg: MBSACConfig,
) -> TensorDictBase:
    """One SAC batch: real transitions + imagined rollouts from real start states."""
    parts = []
    if cfg.real_batch_size:
        parts.append(replay_buffer.sample(cfg.real_batch_size).select(*SAC_KEYS))
    if cfg.virtual_starts and cfg.rollout_length:
        starts = replay_buffer.sample(cfg.virtual_starts).get(keys.OBSERVATION)
        parts.append(imagine(model_env, policy, starts, cfg.rollout_length))
    return torch.cat(parts, 0)


def mbsac_update(
    agent: SACAgent,
    model: NormalizedDeltaDynamics,
    model_optimizer: torch.optim.Optimizer,
    model_env: LearnedModelEnv,
    replay_buffer: ReplayBuffer,
    cfg: MBSACConfig,
    model_cfg: DynamicsConfig,
) -> TensorDictBase:
    """``n_model`` model steps, then one SAC update on :func:`mbsac_batch`; SAC's losses, plus
    the model's last batch loss (``loss_model``) and the imagined transitions' mean reward
    (``virtual_reward``: far above what the env pays, the policy exploits the model)."""
    fit = None
    if cfg.model_updates_per_policy_update:
        fit = fit_with_config(
            model,
            replay_buffer,
            cfg.model_updates_per_policy_update,
            model_cfg,
            model_optimizer,
            validate=False,
        )
    batch = mbsac_batch(replay_buffer, model_env, agent.actor, cfg)
    losses = agent.update(batch)
    if fit is not None:
        losses.set("loss_model", torch.tensor(fit["train_loss"]))
    virtual = batch[cfg.real_batch_size :]  # mbsac_batch puts the real transitions first
    if virtual.numel():
        losses.set("virtual_reward", virtual.get((keys.NEXT, keys.REWARD)).mean())
    return losses
