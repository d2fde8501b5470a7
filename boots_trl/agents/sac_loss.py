"""The one module that reaches into TorchRL's ``SACLoss`` internals (TorchRL 0.15).

Two subclasses of :class:`torchrl.objectives.SACLoss` need what TorchRL keeps private:
``QStatsSACLoss`` rewrites ``qvalue_v2_loss`` (its body is TorchRL 0.15's, plus two writes)
to keep ``Q(s, a)`` and the TD target that the loss computes anyway, and
``LoopedCriticsSACLoss`` replaces ``_make_vmap`` so that ``torch.compile`` traces the critics
once. They read ``_maybe_get_priority_weight``, ``_compute_target_v2``, ``_vmap_qnetworkN0``,
``_reduce_loss`` and ``_version``, which TorchRL may change in any release: the project pins
``torchrl<0.16`` and ``tests/agents/test_sac.py`` fails (not skips) on another TorchRL version,
asking for this file to be checked against its ``SACLoss`` before the pin moves. Nothing else
in the package uses a private TorchRL name (``tests/test_repo.py``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives import SACLoss
from torchrl.objectives.utils import distance_loss

from boots_trl import keys

TORCHRL_CHECKED = "0.15"  # the TorchRL release whose SACLoss this module was checked against


class QStatsSACLoss(SACLoss):
    """TorchRL's ``SACLoss`` (v2) whose output also holds the critics' mean ``Q(s, a)`` and
    the mean TD target on the batch (``"q_value"``, ``"q_target"``, CleanRL's ``qf_values``).

    Both come from the forward pass that computes ``loss_qvalue`` (no extra network call):
    ``q_value`` is the mean over the twin online critics and the batch of ``Q_i(s, a)``;
    ``q_target`` the mean of ``r + gamma (1 - terminated) (min_i Q'_i(s', a') - alpha log
    pi(a' | s'))`` with ``a' ~ pi(. | s')``. Detached; the losses are TorchRL's (tested).
    The per-sample values are written to the input batch, next to TorchRL's ``"td_error"``,
    as ``"state_action_value"`` (mean over the critics) and ``"value_target"``.
    """

    def qvalue_v2_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """TorchRL 0.15's ``SACLoss.qvalue_v2_loss``, also writing ``Q(s, a)`` and the target."""
        weights = self._maybe_get_priority_weight(tensordict)
        target_value = self._compute_target_v2(tensordict)
        tensordict_expand = self._vmap_qnetworkN0(
            tensordict.select(*self.qvalue_network.in_keys, strict=False),
            self.qvalue_network_params,
        )
        pred_val = tensordict_expand.get(self.tensor_keys.state_action_value).squeeze(-1)
        td_error = abs(pred_val - target_value)
        loss_qval = distance_loss(
            pred_val, target_value.expand_as(pred_val), loss_function=self.loss_function
        ).sum(0)
        loss_qval = self._reduce_loss(loss_qval, tensordict=tensordict, weights=weights)
        tensordict.set(keys.STATE_ACTION_VALUE, pred_val.detach().mean(0).unsqueeze(-1))
        tensordict.set(keys.VALUE_TARGET, target_value.detach().unsqueeze(-1))
        return loss_qval, {"td_error": td_error.detach().max(0)[0]}

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """TorchRL's losses plus ``"q_value"`` and ``"q_target"`` (batch means)."""
        out = super().forward(tensordict)
        for name, key in (
            (keys.Q_VALUE, keys.STATE_ACTION_VALUE),
            (keys.Q_TARGET, keys.VALUE_TARGET),
        ):
            value = tensordict.get(key).squeeze(-1)
            out.set(name, value if self.reduction == "none" else value.mean())
        return out


class LoopedCriticsSACLoss(QStatsSACLoss):
    """TorchRL's ``SACLoss`` with the critics evaluated in a plain loop over their parameters.

    Same values as ``SACLoss(deactivate_vmap=True)`` (tested); unlike TorchRL's pseudo-vmap it
    does not pop and restore TensorDict's pytree nodes on every call, which makes
    ``torch.compile`` recompile each update.
    """

    def _make_vmap(self) -> None:
        self._vmap_qnetworkN0 = _critic_loop(self.qvalue_network, split_input=False)
        if self._version == 1:
            self._vmap_qnetwork00 = _critic_loop(self.qvalue_network, split_input=True)


def _critic_loop(module: torch.nn.Module, split_input: bool):
    """``(td, params [N]) -> [N, *td]``: ``module`` run once per parameter set, stacked."""

    def call(tensordict: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        outputs = []
        for index in range(params.batch_size[0]):
            inputs = tensordict[index] if split_input else tensordict
            with params[index].to_module(module, preserve_module_state=False):
                outputs.append(module(inputs.copy()))
        return torch.stack(outputs)

    return call
