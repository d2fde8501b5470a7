"""SAC (the base agent of BOOTS-SAC, `sec:benchmark`) from TorchRL parts.

``make_sac`` returns a ``ProbabilisticActor`` (``TanhNormal`` over a ReLU MLP), twin Q
``ValueOperator`` critics inside ``SACLoss`` (v2: no state-value net), a ``SoftUpdate`` of
the target critics and Adam optimisers for actor, critics and temperature.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torchrl.data import Bounded
from torchrl.envs import EnvBase, ExplorationType
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from boots_trl import keys
from boots_trl.agents.config import SACConfig
from boots_trl.agents.sac_loss import LoopedCriticsSACLoss, QStatsSACLoss
from boots_trl.compile import CompiledOrEager


@dataclass
class SACAgent:
    """What :func:`make_sac` returns."""

    actor: ProbabilisticActor  # writes "loc", "scale", "action"; TanhNormal on the spec's box
    qvalues: list[ValueOperator]  # the twin online critics, views of ``loss``'s parameters
    loss: SACLoss
    target_updater: SoftUpdate
    optimizers: dict[str, torch.optim.Optimizer]  # "actor", "qvalue", "alpha" (absent if fixed)
    compiled_loss: Callable | None = None  # loss compiled with fullgraph=True: sac.compile

    def update(self, batch: TensorDictBase, actor_steps: int = 1) -> TensorDictBase:
        """One SAC update (critics, actor, alpha, then the soft target update).

        ``actor_steps``: the actor and alpha steps taken with this critic step: 1, 0 (the
        critics only), or n > 1 (CleanRL's / TD3's delayed policy update): the first from the
        same loss as the critics', the other n - 1 on the same batch after the critics' step
        (CleanRL takes all n after it).
        """
        loss = self.loss if self.compiled_loss is None else self.compiled_loss
        losses = loss(batch)
        policy = [name for name in self.optimizers if name != "qvalue"]  # actor, alpha
        self._descend(losses, ["qvalue", *policy] if actor_steps else ["qvalue"])
        for _ in range(actor_steps - 1):  # the actor's loss reads detached critics
            self._descend(loss(batch), policy)
        self.target_updater.step()
        return losses.detach()

    def _descend(self, losses: TensorDictBase, names: list[str]) -> None:
        """One Adam step of each optimizer in ``names`` on the sum of their losses
        (optimizer ``"actor"`` minimises ``losses["loss_actor"]``, ...)."""
        total = sum(losses[f"loss_{name}"] for name in names)
        for name in names:
            self.optimizers[name].zero_grad(set_to_none=True)
        total.backward()
        for name in names:
            self.optimizers[name].step()


def make_sac(
    env: EnvBase,
    cfg: SACConfig | None = None,
    *,
    observation_key: str = keys.OBSERVATION,
    action_key: str = keys.ACTION,
) -> SACAgent:
    """Build SAC for ``env`` (a continuous ``Bounded`` action spec; observation ``[*B, d]``).

    The networks live on ``env.device`` (CPU when the env has none). The pieces, as in
    TorchRL's ``sota-implementations/sac/utils.py``: :func:`make_sac_actor`,
    :func:`make_sac_critic`, :func:`make_sac_loss`, :func:`make_sac_optimizers`.
    """
    cfg = cfg or SACConfig()
    cfg.validate()
    action_spec = env.full_action_spec_unbatched[action_key]
    observation_spec = env.observation_spec
    if observation_key not in observation_spec.keys(True, True):
        raise KeyError(
            f"observation_key {observation_key!r} not in the env's observation spec; "
            f"keys: {list(observation_spec.keys(True, True))}"
        )
    obs_dim = int(observation_spec[observation_key].shape[-1])
    kept = kept_features(obs_dim, cfg.ignored_observation_indices)
    device = env.device if env.device is not None else torch.device("cpu")
    actor = make_sac_actor(cfg, action_spec, kept, obs_dim, observation_key, action_key)
    qvalue = make_sac_critic(cfg, action_spec, kept, obs_dim, observation_key, action_key)
    actor.to(device)
    qvalue.to(device)
    loss = make_sac_loss(cfg, actor, qvalue, action_spec)
    agent = SACAgent(
        actor,
        twin_critics(loss, qvalue),
        loss,
        SoftUpdate(loss, tau=cfg.tau),
        make_sac_optimizers(cfg, loss),
    )
    if cfg.compile:
        agent.compiled_loss = CompiledOrEager(
            loss, "sac.compile=true", "sac.compile=false", fullgraph=True, mode=cfg.compile_mode
        )
    return agent


def kept_features(obs_dim: int, ignored_indices: tuple[int, ...]) -> list[int]:
    """The observation entries the networks see (all but ``ignored_indices``)."""
    ignored = set(ignored_indices)
    if ignored and max(ignored) >= obs_dim:
        raise ValueError(
            f"ignored_observation_indices {sorted(ignored)} out of range for observations of "
            f"size {obs_dim}"
        )
    return [i for i in range(obs_dim) if i not in ignored]


def make_sac_actor(
    cfg: SACConfig,
    action_spec: Bounded,
    kept: list[int],
    obs_dim: int,
    observation_key: str = keys.OBSERVATION,
    action_key: str = keys.ACTION,
) -> ProbabilisticActor:
    """``TanhNormal`` actor over a ReLU MLP of the kept observation entries."""
    act_dim = int(action_spec.shape[-1])
    actor_net = torch.nn.Sequential(
        SelectFeatures(kept, obs_dim),
        MLP(
            in_features=len(kept),
            out_features=2 * act_dim,
            num_cells=list(cfg.actor_cells),
            activation_class=sac_activation(cfg),
        ),
        NormalParamExtractor(),  # scale = biased softplus (TorchRL default; authors clip log-std)
    )
    return ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[observation_key], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        out_keys=[action_key],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={
            "low": action_spec.space.low,
            "high": action_spec.space.high,
            "tanh_loc": False,
        },
        default_interaction_type=ExplorationType.RANDOM,
        return_log_prob=False,
    )


def make_sac_critic(
    cfg: SACConfig,
    action_spec: Bounded,
    kept: list[int],
    obs_dim: int,
    observation_key: str = keys.OBSERVATION,
    action_key: str = keys.ACTION,
) -> ValueOperator:
    """``Q(s, a)``: a ReLU MLP of the kept observation entries and the action."""
    return ValueOperator(
        CriticNet(
            SelectFeatures(kept, obs_dim),
            MLP(
                in_features=len(kept) + int(action_spec.shape[-1]),
                out_features=1,
                num_cells=list(cfg.qvalue_cells),
                activation_class=sac_activation(cfg),
            ),
        ),
        in_keys=[observation_key, action_key],
        out_keys=[keys.STATE_ACTION_VALUE],
    )


def make_sac_loss(
    cfg: SACConfig, actor: ProbabilisticActor, qvalue: ValueOperator, action_spec: Bounded
) -> SACLoss:
    """TorchRL ``SACLoss`` (v2, twin Q, delayed target critics) with ``cfg``'s alpha and gamma."""
    target_entropy = (
        cfg.target_entropy if cfg.target_entropy == "auto" else float(cfg.target_entropy)
    )
    loss_class = LoopedCriticsSACLoss if cfg.compile else QStatsSACLoss
    loss = loss_class(
        actor,
        qvalue,
        num_qvalue_nets=2,
        loss_function=cfg.loss_function,
        alpha_init=cfg.alpha_init,
        fixed_alpha=cfg.fixed_alpha,
        target_entropy=target_entropy,
        action_spec=action_spec,
        delay_qvalue=True,
        deactivate_vmap=cfg.deactivate_vmap or cfg.compile,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss


def make_sac_optimizers(cfg: SACConfig, loss: SACLoss) -> dict[str, torch.optim.Optimizer]:
    """Adam for the actor (``lr``), the critics (``qvalue_lr``) and, unless fixed, the
    temperature (``alpha_lr``); an unset rate is ``lr`` (CleanRL's q_lr = 1e-3 for the last two)."""
    fused = {"fused": True} if cfg.fused_adam else {}
    qvalue_lr = cfg.lr if cfg.qvalue_lr is None else cfg.qvalue_lr
    alpha_lr = cfg.lr if cfg.alpha_lr is None else cfg.alpha_lr
    optimizers = {
        "actor": torch.optim.Adam(loss.actor_network_params.values(True, True), lr=cfg.lr, **fused),
        "qvalue": torch.optim.Adam(
            loss.qvalue_network_params.values(True, True), lr=qvalue_lr, **fused
        ),
    }
    if not cfg.fixed_alpha:
        optimizers["alpha"] = torch.optim.Adam([loss.log_alpha], lr=alpha_lr, **fused)
    return optimizers


def sac_activation(cfg: SACConfig) -> type[torch.nn.Module]:
    """The hidden layers' ReLU: :class:`ReLUFromOutput` when the loss is compiled."""
    return ReLUFromOutput if cfg.compile else torch.nn.ReLU


class _ReLUFromOutputFunction(torch.autograd.Function):
    """``relu(x)`` whose backward is ``grad * sign(relu(x))``, from the saved output."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        out = x.clamp_min(0)
        ctx.save_for_backward(out)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (out,) = ctx.saved_tensors
        return grad * torch.sign(out)


class ReLUFromOutput(torch.nn.ReLU):
    """``nn.ReLU`` (same values and gradients) that gives inductor no boolean mask to save.

    Compiled, ``nn.ReLU``'s backward makes inductor store ``x <= 0`` as a bool tensor in the
    forward and read it back; on CPU (torch 2.13) its generated bool stores run many times
    slower than eager's (measured: ``python bench/sac_throughput.py``, docs/sac.md). Here the
    backward reads the float output, fused into one multiply.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _ReLUFromOutputFunction.apply(x)


class SelectFeatures(torch.nn.Module):
    """Keep the observation entries ``kept`` (identity when nothing is dropped)."""

    def __init__(self, kept: list[int], obs_dim: int) -> None:
        super().__init__()
        self.kept = None if len(kept) == obs_dim else list(kept)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation if self.kept is None else observation[..., self.kept]


class CriticNet(torch.nn.Module):
    """``Q(s, a) = mlp([select(s), a])``."""

    def __init__(self, select: SelectFeatures, mlp: MLP) -> None:
        super().__init__()
        self.select = select
        self.mlp = mlp

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.select(observation), action)


def twin_critics(loss: SACLoss, qvalue: ValueOperator) -> list[TensorDictModule]:
    """The loss's online critics as two modules (for the planner's ``min(Q1, Q2)``)."""
    critics = []
    for index in range(loss.num_qvalue_nets):
        params = loss.qvalue_network_params[index]
        critics.append(_BoundCritic(qvalue, params))
    return critics


class _BoundCritic(TensorDictModule):
    """``qvalue`` called with the ``index``-th parameter set of the loss (shares storage)."""

    def __init__(self, qvalue: ValueOperator, params: TensorDictBase) -> None:
        super().__init__(qvalue.module, in_keys=qvalue.in_keys, out_keys=qvalue.out_keys)
        self._qvalue = [qvalue]  # not a submodule: parameters live in the loss
        self._params = [params]

    def forward(self, tensordict: TensorDictBase, *args, **kwargs) -> TensorDictBase:
        with self._params[0].to_module(self._qvalue[0]):
            return self._qvalue[0](tensordict)
