"""The authors' MBSAC dynamics network: Fixup residual blocks (`alg:mbsac`; Zhang et al. 2019).

``[norm(s), clip(a, -1, 1)] -> Linear -> ReLU -> n x FixupBlock -> Linear`` predicting the
normalized state delta (wrapped by :class:`~boots_trl.models.base.NormalizedDeltaDynamics`).
A Fixup block is ``relu(x + scale * W2(relu(W1(x + b1a) + b1b) + b2a) + b2b)`` with scalar
biases and multiplier, bias-free ``W1`` (He init scaled by ``n^(-1/2)``, Fixup's rule for two
layers per branch) and zero-initialised ``W2``, so every block starts as the identity. The
output layer starts near zero (std 1e-5), so the model first predicts the mean delta.
"""

from __future__ import annotations

import math

import torch

from boots_trl.models.base import NormalizedDeltaDynamics


class FixupBlock(torch.nn.Module):
    """One Fixup residual block of width ``units`` (``num_blocks`` sets the init scale)."""

    def __init__(self, units: int, num_blocks: int) -> None:
        super().__init__()
        self.linear1 = torch.nn.Linear(units, units, bias=False)
        self.linear2 = torch.nn.Linear(units, units, bias=False)
        self.bias1a, self.bias1b, self.bias2a, self.bias2b = (
            torch.nn.Parameter(torch.zeros(())) for _ in range(4)
        )
        self.scale = torch.nn.Parameter(torch.ones(()))
        std = math.sqrt(2.0 / units) * num_blocks**-0.5
        torch.nn.init.normal_(self.linear1.weight, std=std)
        torch.nn.init.zeros_(self.linear2.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        branch = torch.relu(self.linear1(x + self.bias1a) + self.bias1b)
        branch = self.linear2(branch + self.bias2a) * self.scale + self.bias2b
        return torch.relu(x + branch)


class FixupNet(torch.nn.Module):
    """``in -> Linear(units) -> ReLU -> num_blocks x FixupBlock -> Linear(out)``."""

    def __init__(self, in_features: int, out_features: int, units: int, num_blocks: int) -> None:
        super().__init__()
        self.input = torch.nn.Linear(in_features, units)
        self.blocks = torch.nn.Sequential(
            *(FixupBlock(units, max(num_blocks, 1)) for _ in range(num_blocks))
        )
        self.output = torch.nn.Linear(units, out_features)
        torch.nn.init.normal_(self.output.weight, std=1e-5)
        torch.nn.init.zeros_(self.output.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.output(self.blocks(torch.relu(self.input(x))))


class FixupDynamics(NormalizedDeltaDynamics):
    """The delta model with the Fixup network (authors: 200 x 2 HalfCheetah, 500 x 1 Humanoid)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        units: int = 200,
        num_blocks: int = 2,
        normalize_action: bool = False,
    ) -> None:
        if units < 1 or num_blocks < 0:
            raise ValueError(f"units must be >= 1 and num_blocks >= 0, got {units}, {num_blocks}")
        net = FixupNet(obs_dim + action_dim, obs_dim, units, num_blocks)
        super().__init__(obs_dim, action_dim, net, normalize_action)
