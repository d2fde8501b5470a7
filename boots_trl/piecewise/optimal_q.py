"""The exact finite-horizon ``Q*_t`` of a solved MDP as a batched torch module.

Used as the leaf value of BOOTS (``Q*`` at the leaves isolates the model's error from the
Q-network's, docs/toy.md) and as the reference in tests.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModule

from boots_trl import keys
from boots_trl.piecewise.solver import ExactSolution


class OptimalQValue(torch.nn.Module):
    """``Q*_t(s, a)`` (`sec:preliminary`, finite horizon) for states at step count ``t``.

    ``forward(observation [*B, d], step_count [*B, 1]) -> [*B, A]``: the exact pieces of
    ``Q*_t(., a)`` from :func:`~boots_trl.piecewise.solve` evaluated at the state (the first
    observation entry); ``0`` where ``t >= H`` (no steps left). All ``H x A`` functions are
    laid side by side on one sorted axis (the pieces of function ``j`` shifted by ``2 j``),
    so one ``searchsorted`` evaluates every state at its own ``(t, a)``; states outside
    ``[0, 1)`` extend the first / last piece, as :class:`PiecewiseLinear` does.
    """

    def __init__(self, solution: ExactSolution) -> None:
        super().__init__()
        functions = [q for stage in solution.stages for q in stage.q]
        self.horizon = solution.horizon
        self.num_actions = len(solution.stages[0].q)
        offsets = np.cumsum([0] + [f.num_raw_pieces for f in functions])
        starts = np.concatenate([f.breaks[:-1] + 2.0 * j for j, f in enumerate(functions)])
        self.register_buffer("starts", torch.tensor(starts, dtype=torch.float64))
        self.register_buffer(
            "values", torch.tensor(np.concatenate([f.left_values for f in functions]))
        )
        self.register_buffer("slopes", torch.tensor(np.concatenate([f.slopes for f in functions])))
        self.register_buffer("first", torch.tensor(offsets[:-1], dtype=torch.long))
        self.register_buffer("last", torch.tensor(offsets[1:] - 1, dtype=torch.long))

    def forward(self, observation: torch.Tensor, step_count: torch.Tensor) -> torch.Tensor:
        """``[*B, A]`` exact action values at ``(step_count, observation[..., 0])``."""
        state = observation[..., :1].to(torch.float64)  # [*B, 1]
        steps = step_count.to(torch.long).reshape(state.shape)  # [*B, 1]
        actions = torch.arange(self.num_actions, device=state.device)
        function = steps.clamp(0, self.horizon - 1) * self.num_actions + actions  # [*B, A]
        shifted = (state + 2.0 * function).contiguous()
        piece = torch.searchsorted(self.starts, shifted, right=True) - 1
        piece = torch.minimum(torch.maximum(piece, self.first[function]), self.last[function])
        value = self.values[piece] + self.slopes[piece] * (shifted - self.starts[piece])
        value = torch.where((steps >= 0) & (steps < self.horizon), value, 0.0)
        return value.to(observation.dtype)


def optimal_q_module(
    solution: ExactSolution,
    observation_key: str = keys.OBSERVATION,
    step_count_key: str = keys.STEP_COUNT,
    out_key: str = keys.ACTION_VALUE,
) -> TensorDictModule:
    """:class:`OptimalQValue` as a TensorDict module (reads the step count, as BOOTS feeds it)."""
    return TensorDictModule(
        OptimalQValue(solution), in_keys=[observation_key, step_count_key], out_keys=[out_key]
    )
