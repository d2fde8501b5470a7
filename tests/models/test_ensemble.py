"""MBPO's probabilistic ensemble (`GaussianEnsembleDynamics`,
`boots_trl/models/ensemble.py`): batched members, its loss, learned heteroscedastic
noise, elites, and the shared world-model interface."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer

from boots_trl.models import DynamicsConfig, make_dynamics_model
from boots_trl.models.ensemble import fit_gaussian_ensemble, soft_bound_logvar
from tests.models.helpers import _model


def test_batched_members_equal_a_loop_over_members():
    model = _model()
    x = torch.randn(model.num_members, 5, 5)
    mean, logvar = model.member_distributions(x)
    for member in range(model.num_members):
        h = x[member]
        for layer in model.net[:-1]:
            h = torch.nn.functional.silu(h @ layer.weight[member] + layer.bias[member])
        out = h @ model.net[-1].weight[member] + model.net[-1].bias[member]
        mu, raw = out[:, :3], out[:, 3:]
        torch.testing.assert_close(mean[member], mu)
        max_lv, min_lv = model.max_logvar, model.min_logvar
        bounded = max_lv - torch.log1p(torch.exp(max_lv - raw))
        bounded = min_lv + torch.log1p(torch.exp(bounded - min_lv))
        torch.testing.assert_close(logvar[member], bounded)
    assert logvar.max() < 0.5 + 3e-5 and logvar.min() > -10  # inside the learned bounds


def test_loss_matches_a_hand_computation():
    model = _model()
    obs, action, next_obs = torch.randn(4, 6, 3), torch.randn(4, 6, 2), torch.randn(4, 6, 3)
    total, nll = model.training_loss(obs, action, next_obs)
    with torch.no_grad():
        mean, logvar = model.member_distributions(model.network_input(obs, action))
    target = model.delta_norm.normalize(next_obs - obs)
    mean, logvar, target = mean.tolist(), logvar.tolist(), target.tolist()
    expected_nll = torch.tensor(
        [
            sum(
                (mean[e][n][i] - target[e][n][i]) ** 2 * math.exp(-logvar[e][n][i])
                + logvar[e][n][i]
                for n in range(6)
                for i in range(3)
            )
            / 18
            for e in range(4)
        ]
    )
    torch.testing.assert_close(nll, expected_nll, rtol=1e-5, atol=1e-6)
    decay = sum(
        wd * float((layer.weight.detach() ** 2).sum()) / 2
        for wd, layer in zip((1e-4, 2e-4, 3e-4), model.net, strict=True)
    )
    bound = 0.01 * (3 * 0.5 - 3 * -10.0)
    assert float(total.detach()) == pytest.approx(
        float(expected_nll.sum()) + decay + bound, rel=1e-5
    )


def test_soft_bounds_keep_the_log_variance_inside():
    raw = torch.linspace(-50, 50, 101)
    bounded = soft_bound_logvar(raw, torch.tensor(0.5), torch.tensor(-10.0))
    # within the bounds up to softplus(-10.5) = 2.8e-5 (the min bound applies after the max)
    assert bounded.max() <= 0.5 + 3e-5 and bounded.min() >= -10
    assert torch.all(bounded[1:] >= bounded[:-1])  # monotone


def _heteroscedastic_buffer(size: int = 4000) -> ReplayBuffer:
    """``s' = s + 0.5 a + noise``, noise std ``0.02 + 0.3 * |s_0|`` (known per state)."""
    generator = torch.Generator().manual_seed(1)
    obs = torch.rand(size, 3, generator=generator) * 2 - 1
    action = torch.rand(size, 2, generator=generator) * 2 - 1
    std = 0.02 + 0.3 * obs[:, :1].abs()
    noise = torch.randn(size, 3, generator=generator) * std
    delta = 0.5 * torch.cat([action, action[:, :1]], -1) + noise
    buffer = ReplayBuffer(storage=LazyTensorStorage(size))
    data = TensorDict({"observation": obs, "action": action}, [size])
    data["next", "observation"] = obs + delta
    buffer.extend(data)
    return buffer


def test_the_variance_head_learns_a_known_heteroscedastic_noise():
    model = _model(hidden=64, layers=3, weight_decays=(2.5e-5, 5e-5, 7.5e-5, 1e-4))
    fit = fit_gaussian_ensemble(
        model, _heteroscedastic_buffer(), max_steps=3000, batch_size=128, patience=20
    )
    assert fit["steps"] > 0 and len(fit["elites"]) == 2
    learned = []
    for s0 in (0.0, 0.5, 0.9):
        obs = torch.tensor([[s0, 0.1, -0.2]])
        with torch.no_grad():
            _, logvar = model.predict_members(obs, torch.zeros(1, 2))
        # predicted std in real units (the delta is normalized per dimension), every dimension
        std = torch.exp(0.5 * logvar[model.elites]).mean(0)[0] * model.delta_norm.std.float()
        learned.append(std)
        if s0 > 0:
            torch.testing.assert_close(std, torch.full((3,), 0.02 + 0.3 * s0), rtol=0.2, atol=0)
    # the noise grows with |s_0|; at s_0 = 0 (true 0.02) the learned std stays small
    assert torch.all(learned[0] < learned[1]) and torch.all(learned[1] < learned[2])
    assert float(learned[0].max()) < 0.08


def test_elites_are_the_members_with_the_lowest_held_out_error():
    model = _model()
    buffer = _heteroscedastic_buffer(1000)
    fit_gaussian_ensemble(model, buffer, max_steps=200, batch_size=64)
    with torch.no_grad():  # ruin member 1: it must not be an elite after a refit
        for layer in model.net:
            layer.weight[1].normal_(0, 5.0)
    fit = fit_gaussian_ensemble(model, buffer, max_steps=1, batch_size=64)
    errors = torch.tensor(fit["member_val_mse"])
    assert fit["elites"] == sorted(errors.argsort()[:2].tolist())
    assert 1 not in fit["elites"]


def test_ensemble_is_a_world_model_and_plans_through_boots():
    from boots_trl.planners import BootsPlanner, CallableTransition

    model = make_dynamics_model(
        DynamicsConfig(kind="ensemble", ensemble_members=3, ensemble_elites=2, ensemble_hidden=8),
        3,
        2,
    )
    obs, action = torch.randn(5, 3), torch.rand(5, 2) * 2 - 1
    td = model(TensorDict({"observation": obs, "action": action}, [5]))
    torch.testing.assert_close(td["next", "observation"], model(obs, action))
    model.set_prediction("sample")
    assert not torch.equal(model(obs, action), model(obs, action))  # a draw per call
    model.set_prediction("mean")
    planner = BootsPlanner(
        CallableTransition(model, lambda s, a, s2: -s2.pow(2).sum(-1, keepdim=True)),
        lambda s, a: torch.zeros(*s.shape[:-1], 1),
        action_spec=Bounded(-1.0, 1.0, (2,)),
        horizon=2,
        method="cem_action",
        seed=0,
        compile=False,
    )
    out = planner(TensorDict({"observation": obs}, [5]))
    assert out["action"].shape == (5, 2) and out["action"].abs().max() <= 1
    with pytest.raises(ValueError, match="ensemble_elites must be in"):
        DynamicsConfig(kind="ensemble", ensemble_members=3, ensemble_elites=4).validate()


def test_picked_members_equal_computing_every_member_and_gathering():
    """``"sample"`` runs each row through its own elite only; the same as every member on
    every row, then the pick (and the ``"mean"`` prediction is the elites' mean)."""
    model = _model(num_members=5, num_elites=3)
    model.elites.copy_(torch.tensor([0, 2, 4]))
    obs, action = torch.randn(4, 7, 3), torch.randn(4, 7, 2)
    pick = torch.randint(3, (4, 7), generator=torch.Generator().manual_seed(0))
    mu, logvar = model.predict_picked(obs, action, pick)
    every_mu, every_logvar = model.predict_members(obs, action)
    chosen = model.elites[pick]  # [4, 7]
    for i in range(4):
        for j in range(7):
            torch.testing.assert_close(mu[i, j], every_mu[chosen[i, j], i, j])
            torch.testing.assert_close(logvar[i, j], every_logvar[chosen[i, j], i, j])
    torch.testing.assert_close(
        model.predict_normalized_delta(obs, action), every_mu[model.elites].mean(0)
    )


def test_trajectory_prediction_takes_row_r_through_elite_r_mod_e():
    model = _model(num_members=5, num_elites=3)
    model.elites.copy_(torch.tensor([4, 0, 2]))
    obs, action = torch.randn(2, 6, 3), torch.randn(2, 6, 2)
    every_mu, _ = model.predict_members(obs, action)
    model.set_prediction("trajectory")
    got = model.predict_normalized_delta(obs, action)
    for flat in range(12):
        i, j = divmod(flat, 6)
        torch.testing.assert_close(got[i, j], every_mu[model.elites[flat % 3], i, j])
    # the view plans with "trajectory" and leaves the model's own setting alone
    from boots_trl.models import EnsemblePredictionView

    model.set_prediction("mean")
    view = EnsemblePredictionView(model, "trajectory")
    planned = view(obs, action)
    assert model.prediction == "mean"  # restored after the call
    assert not torch.allclose(planned, model(obs, action))  # the elites' mean differs
    model.set_prediction("trajectory")
    torch.testing.assert_close(view(obs, action), model(obs, action))
    with pytest.raises(ValueError, match="prediction must be one of"):
        EnsemblePredictionView(model, "median")


def test_early_stopping_on_the_held_out_likelihood_trains_the_variance_head():
    """With MBPO's held-out MSE (patience 5) the fit stops before the variance head has learned
    the noise (the same std at |s_0| = 0 and 0.9, true 0.02 and 0.29); stopping on the held-out
    NLL trains on and learns it (std 0.29 at 0.9, the ratio well above 1)."""
    buffer = _heteroscedastic_buffer()

    def learned_stds(stop_on: str) -> tuple[dict, list[float]]:
        torch.manual_seed(0)
        model = _model(hidden=64, layers=3, weight_decays=(2.5e-5, 5e-5, 7.5e-5, 1e-4))
        fit = fit_gaussian_ensemble(model, buffer, 3000, 128, stop_on=stop_on)
        stds = []
        for s0 in (0.0, 0.9):
            with torch.no_grad():
                _, logvar = model.predict_members(
                    torch.tensor([[s0, 0.1, -0.2]]), torch.zeros(1, 2)
                )
            std = torch.exp(0.5 * logvar[model.elites]).mean(0)[0] * model.delta_norm.std.float()
            stds.append(float(std.mean()))
        return fit, stds

    mse_fit, (mse_low, mse_high) = learned_stds("mse")
    nll_fit, (nll_low, nll_high) = learned_stds("nll")
    assert mse_high / mse_low < 1.5  # nothing learned when the MSE stopped the fit
    assert nll_fit["steps"] > 2 * mse_fit["steps"]
    assert nll_high / nll_low > 4 and abs(nll_high - 0.29) < 0.06
    assert nll_fit["elites"] == sorted(
        torch.tensor(nll_fit["member_val_nll"]).argsort()[:2].tolist()
    )
    with pytest.raises(ValueError, match="stop_on must be one of"):
        fit_gaussian_ensemble(_model(), buffer, 1, stop_on="likelihood")
    with pytest.raises(ValueError, match="model.ensemble_stop_on must be one of"):
        DynamicsConfig(kind="ensemble", ensemble_stop_on="likelihood").validate()
