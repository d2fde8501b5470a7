"""MBSAC's Fixup model (`boots_trl/models/fixup.py`, `alg:mbsac`): identity blocks at
the start, clipped raw actions, a linear system learned with the RMS loss."""

from __future__ import annotations

import pytest
import torch

from boots_trl.models import (
    DynamicsConfig,
    FixupBlock,
    FixupDynamics,
    fit_dynamics_model,
    make_dynamics_model,
)
from tests.models.helpers import _linear_buffer


def test_fixup_starts_as_identity_blocks_and_mean_delta():
    torch.manual_seed(0)
    block = FixupBlock(16, 2)
    x = torch.rand(5, 16)  # post-ReLU inputs are >= 0
    torch.testing.assert_close(block(x), x)  # zero second layer, zero biases: identity
    model = FixupDynamics(3, 2, units=16, num_blocks=2)
    model.update_normalizers(torch.randn(100, 3), torch.rand(100, 2), torch.randn(100, 3) + 4.0)
    obs, action = torch.randn(7, 3), torch.rand(7, 2)
    with torch.no_grad():
        predicted = model(obs, action)
    mean_delta = model.delta_norm.mean.float()
    torch.testing.assert_close(predicted, obs + mean_delta, atol=1e-3, rtol=0)


def test_fixup_uses_clipped_unnormalized_actions_when_asked():
    model = FixupDynamics(2, 1, units=8, num_blocks=1, normalize_action=False)
    torch.nn.init.normal_(model.net.output.weight)  # make the output depend on the input
    obs = torch.zeros(2, 2)
    with torch.no_grad():
        inside = model.predict_normalized_delta(obs, torch.full((2, 1), 1.0))
        outside = model.predict_normalized_delta(obs, torch.full((2, 1), 7.0))
    torch.testing.assert_close(inside, outside)  # clip(a, -1, 1) as the authors' model


def test_fixup_model_learns_a_linear_system_with_the_rms_loss():
    torch.manual_seed(0)
    buffer, _, _ = _linear_buffer(2000)
    model = make_dynamics_model(
        DynamicsConfig(kind="fixup", fixup_units=64, fixup_blocks=2, loss="rms"), 4, 2
    )
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3, weight_decay=1e-5)
    before = fit_dynamics_model(model, buffer, 0, optimizer=optimizer, loss="rms")
    after = fit_dynamics_model(model, buffer, 1500, 64, optimizer=optimizer, loss="rms")
    assert after["val_mse"] < 0.02 * before["val_mse"] and after["val_rms"] < before["val_rms"]
    with pytest.raises(ValueError, match="model.kind must be one of"):
        make_dynamics_model(DynamicsConfig(kind="gru"), 4, 2)
