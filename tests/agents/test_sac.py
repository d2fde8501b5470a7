"""SAC's loss, networks and update (`boots_trl/agents/sac.py`): TorchRL's losses, the
looped critics, compiled updates, learning rates and the delayed actor."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from tensordict import TensorDict

from boots_trl.agents.sac import SACConfig, make_sac
from boots_trl.envs import make_mujoco_env, position_indices


def _q_batch(agent, env, terminated: bool = False):
    with torch.no_grad():
        data = env.rollout(16, agent.actor)
    if terminated:
        data["next", "terminated"] = torch.ones_like(data["next", "terminated"])
    return data


@pytest.mark.parametrize("compile", [False, True])  # QStatsSACLoss, LoopedCriticsSACLoss
def test_sac_loss_reports_q_values_and_td_targets(compile):
    """``q_value``: the mean over both critics and the batch of Q(s, a) before the update;
    ``q_target``: the mean of the target the critics' loss regressed on (a terminated batch:
    the reward)."""
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    torch.manual_seed(0)
    agent = make_sac(env, SACConfig(actor_cells=(16,), qvalue_cells=(16,), compile=compile))
    agent = dataclasses.replace(agent, compiled_loss=None)  # eager: the compiled one is slow
    data = _q_batch(agent, env)
    with torch.no_grad():
        q = torch.stack([critic(data.clone())["state_action_value"] for critic in agent.qvalues])
    batch = data.clone()
    losses = agent.update(batch)
    torch.testing.assert_close(losses["q_value"], q.mean())
    torch.testing.assert_close(batch["state_action_value"], q.mean(0))
    target = batch["value_target"]
    torch.testing.assert_close(losses["q_target"], target.mean())
    # the target is the one loss_qvalue = sum_i mean (Q_i - y)^2 was computed with
    torch.testing.assert_close(losses["loss_qvalue"], (q - target).pow(2).mean((1, 2)).sum())
    ended = _q_batch(agent, env, terminated=True)
    losses = agent.update(ended)
    torch.testing.assert_close(losses["q_target"], ended["next", "reward"].mean())


def test_q_statistics_leave_torchrl_sac_losses_unchanged(monkeypatch):
    """``QStatsSACLoss`` (TorchRL's ``qvalue_v2_loss`` rewritten to keep Q and the target)
    gives TorchRL ``SACLoss``'s losses and parameters, update after update."""
    from torchrl.objectives import SACLoss

    import boots_trl.agents.sac as sac

    env = make_mujoco_env("HalfCheetah", sim_state=False)
    small = SACConfig(actor_cells=(16,), qvalue_cells=(16,), batch_size=8)
    torch.manual_seed(0)
    ours = make_sac(env, small)
    monkeypatch.setattr(sac, "QStatsSACLoss", SACLoss)
    torch.manual_seed(0)
    theirs = make_sac(env, small)
    assert type(theirs.loss) is SACLoss and isinstance(ours.loss, sac.QStatsSACLoss)
    with torch.no_grad():
        data = env.rollout(16, ours.actor)
    with_q = _three_updates(ours, data)
    assert [{k: row[k] for k in LOSS_KEYS} for row in with_q] == _three_updates(theirs, data)
    for a, b in zip(ours.loss.parameters(), theirs.loss.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_make_sac_updates_the_collection_actor():
    torch.manual_seed(0)
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    agent = make_sac(env, SACConfig(actor_cells=(16,), qvalue_cells=(16,), batch_size=8))
    with torch.no_grad():
        data = env.rollout(16, agent.actor)
    before = [p.detach().clone() for p in agent.actor.parameters()]
    losses = agent.update(data)
    assert all(math.isfinite(float(losses[k])) for k in ("loss_qvalue", "loss_actor"))
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.actor.parameters(), strict=True))
    assert len(agent.qvalues) == 2 and set(agent.optimizers) == {"actor", "qvalue", "alpha"}


def test_sac_networks_are_blind_to_absolute_position():
    """With the position entries ignored, moving the robot along x changes no action or Q."""
    env = make_mujoco_env("Ant", sim_state=False)
    ignored = position_indices("Ant")
    assert ignored == (0, 1, 107)
    agent = make_sac(
        env, SACConfig(actor_cells=(16,), qvalue_cells=(16,), ignored_observation_indices=ignored)
    )
    obs = torch.randn(5, 108)
    moved = obs.clone()
    moved[:, list(ignored)] += torch.randn(5, 3) * 100
    action = torch.rand(5, 8) * 2 - 1
    td = TensorDict({"observation": obs, "action": action}, [5])
    td_moved = TensorDict({"observation": moved, "action": action}, [5])
    loc = agent.actor.get_dist(td.clone()).loc
    loc_moved = agent.actor.get_dist(td_moved.clone()).loc
    torch.testing.assert_close(loc, loc_moved)
    for critic in agent.qvalues:
        torch.testing.assert_close(
            critic(td.clone())["state_action_value"], critic(td_moved.clone())["state_action_value"]
        )
    # the other entries still matter
    changed = obs.clone()
    changed[:, 5] += 1.0
    td_changed = TensorDict({"observation": changed, "action": action}, [5])
    assert not torch.allclose(loc, agent.actor.get_dist(td_changed).loc)
    with pytest.raises(ValueError, match="out of range"):
        make_sac(env, SACConfig(ignored_observation_indices=(500,)))


def test_sac_speed_options_give_the_same_kind_of_update():
    """``deactivate_vmap`` + ``fused_adam`` (the defaults since issue 15): finite losses, the
    fused kernels in use, and the same losses as vmap + unfused Adam on the first update."""
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    small = {"actor_cells": (16,), "qvalue_cells": (16,), "batch_size": 8}
    torch.manual_seed(0)
    default = make_sac(env, SACConfig(**small, deactivate_vmap=False, fused_adam=False))
    torch.manual_seed(0)
    fast = make_sac(env, SACConfig(**small))
    assert fast.loss.deactivate_vmap and not default.loss.deactivate_vmap
    assert all(o.param_groups[0]["fused"] for o in fast.optimizers.values())
    assert not any(o.param_groups[0].get("fused") for o in default.optimizers.values())
    with torch.no_grad():
        data = env.rollout(16, default.actor)
    torch.manual_seed(1)
    first = default.update(data.clone())
    torch.manual_seed(1)
    second = fast.update(data.clone())
    for key in ("loss_qvalue", "loss_actor"):
        assert math.isfinite(float(second[key]))
        torch.testing.assert_close(first[key], second[key], rtol=1e-4, atol=1e-5)


def _twin_agents(**second):
    """Two small SAC agents from the same seed: ``deactivate_vmap=True`` and ``second``; data."""
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    small = {"actor_cells": (16,), "qvalue_cells": (16,), "batch_size": 8}
    torch.manual_seed(0)
    first = make_sac(env, SACConfig(**small, deactivate_vmap=True))
    torch.manual_seed(0)
    other = make_sac(env, SACConfig(**small, **second))
    with torch.no_grad():
        data = env.rollout(16, first.actor)
    return first, other, data


LOSS_KEYS = ("loss_qvalue", "loss_actor", "loss_alpha")


def _three_updates(agent, data) -> list[dict[str, float]]:
    torch.manual_seed(1)
    rows = []
    for _ in range(3):
        losses = agent.update(data.clone())
        names = (*LOSS_KEYS, "q_value", "q_target")
        rows.append({k: float(losses[k]) for k in names if k in losses.keys()})
    return rows


def test_looped_critics_loss_equals_torchrl_pseudo_vmap():
    """``LoopedCriticsSACLoss`` (the critics loop ``sac.compile`` traces) gives the values of
    TorchRL's ``SACLoss(deactivate_vmap=True)`` over several updates, parameters included."""
    from boots_trl.agents.sac import LoopedCriticsSACLoss

    reference, looped, data = _twin_agents(compile=True)
    assert isinstance(looped.loss, LoopedCriticsSACLoss) and looped.compiled_loss is not None
    assert _three_updates(reference, data) == _three_updates(
        dataclasses.replace(looped, compiled_loss=None), data
    )
    for a, b in zip(reference.loss.parameters(), looped.loss.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


@pytest.mark.slow
def test_compiled_update_matches_eager(monkeypatch):
    """``sac.compile=true``: the compiled update follows the eager one (float reordering only;
    inductor draws its own random numbers unless ``fallback_random``)."""
    import torch._inductor.config

    monkeypatch.setattr(torch._inductor.config, "fallback_random", True)
    eager, compiled, data = _twin_agents(compile=True)
    for a, b in zip(_three_updates(eager, data), _three_updates(compiled, data), strict=True):
        for key in a:
            assert a[key] == pytest.approx(b[key], rel=1e-4, abs=1e-5)


def test_relu_from_output_matches_relu_compiled_or_not():
    """``ReLUFromOutput`` (the compiled SAC nets' ReLU): ``nn.ReLU``'s values and gradients,
    exact zeros included, eager and through ``torch.compile`` of a forward + backward."""
    from boots_trl.agents.sac import ReLUFromOutput

    x = torch.tensor([[-2.0, -0.0, 0.0, 1e-30, 3.0], [0.5, -1e-30, 0.0, -4.0, 7.0]])
    weights = torch.randn(2, 5)

    def value_and_grad(activation, inputs):
        inputs = inputs.clone().requires_grad_(True)
        out = activation(inputs)
        (out * weights).sum().backward()
        return out.detach(), inputs.grad

    want = value_and_grad(torch.nn.ReLU(), x)
    compiled = torch.compile(ReLUFromOutput(), fullgraph=True)  # its backward through AOT
    for got in (value_and_grad(ReLUFromOutput(), x), value_and_grad(compiled, x)):
        torch.testing.assert_close(got, want, rtol=0, atol=0)
    assert not want[1][0, :3].any() and want[1][0, 4] == weights[0, 4]


def test_compiled_sac_falls_back_to_eager_where_compiling_fails():
    """``sac.compile=true`` on a machine that cannot compile (no C++ compiler): one warning,
    then the eager update, with the same losses as an eager agent."""

    def broken(*args):
        raise RuntimeError("no C++ compiler")

    reference, fallback, data = _twin_agents(compile=True)
    fallback.compiled_loss.compiled = broken
    torch.manual_seed(1)
    with pytest.warns(RuntimeWarning, match="(?s)sac.compile=true.*no C.. compiler.*eagerly"):
        got = fallback.update(data.clone())
    torch.manual_seed(1)
    want = reference.update(data.clone())
    for key in ("loss_qvalue", "loss_actor", "loss_alpha"):
        assert float(got[key]) == float(want[key])
    assert fallback.compiled_loss.compiled is None  # no second try


def test_compile_mode_is_checked():
    """A misspelt ``sac.compile_mode`` is refused by name before anything compiles."""
    with pytest.raises(ValueError, match="compile_mode"):
        SACConfig(compile=True, compile_mode="fast").validate()


def test_sac_optimisers_take_their_own_learning_rates():
    """``sac.qvalue_lr`` / ``sac.alpha_lr`` set the critics' and the temperature's Adam rates
    (CleanRL's q_lr); None gives ``sac.lr``, as does everything else."""
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    small = {"actor_cells": (16,), "qvalue_cells": (16,), "batch_size": 8, "lr": 3e-4}

    def rates(agent) -> dict[str, float]:
        return {name: o.param_groups[0]["lr"] for name, o in agent.optimizers.items()}

    assert rates(make_sac(env, SACConfig(**small))) == dict.fromkeys(
        ("actor", "qvalue", "alpha"), 3e-4
    )
    both = make_sac(env, SACConfig(**small, qvalue_lr=1e-3, alpha_lr=2e-3))
    assert rates(both) == {"actor": 3e-4, "qvalue": 1e-3, "alpha": 2e-3}
    critics = make_sac(env, SACConfig(**small, qvalue_lr=1e-3))
    assert rates(critics) == {"actor": 3e-4, "qvalue": 1e-3, "alpha": 3e-4}
    fixed = make_sac(env, SACConfig(**small, alpha_lr=2e-3, fixed_alpha=True))
    assert rates(fixed) == {"actor": 3e-4, "qvalue": 3e-4}


def test_delayed_actor_updates_step_the_actor_n_times_every_nth_update():
    """``actor_steps=0`` moves the critics only; ``actor_steps=2`` takes two actor and alpha
    Adam steps beside one critic step (CleanRL's policy_frequency=2: the same step counts)."""
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    torch.manual_seed(0)
    agent = make_sac(env, SACConfig(actor_cells=(16,), qvalue_cells=(16,), batch_size=8))
    with torch.no_grad():
        data = env.rollout(16, agent.actor)

    def params(name):
        return [p.detach().clone() for p in getattr(agent.loss, name).values(True, True)]

    actor, critics = params("actor_network_params"), params("qvalue_network_params")
    alpha = agent.loss.log_alpha.detach().clone()
    agent.update(data.clone(), actor_steps=0)
    assert all(
        torch.equal(a, b) for a, b in zip(actor, params("actor_network_params"), strict=True)
    )
    assert torch.equal(alpha, agent.loss.log_alpha.detach())
    assert not all(
        torch.equal(a, b) for a, b in zip(critics, params("qvalue_network_params"), strict=True)
    )
    losses = agent.update(data.clone(), actor_steps=2)
    assert math.isfinite(float(losses["loss_actor"]))
    steps = {n: int(o.state_dict()["state"][0]["step"]) for n, o in agent.optimizers.items()}
    assert steps == {"actor": 2, "qvalue": 2, "alpha": 2}
    assert not torch.equal(alpha, agent.loss.log_alpha.detach())


def test_the_torchrl_internals_module_was_checked_against_the_installed_torchrl():
    """``boots_trl/agents/sac_loss.py`` copies TorchRL's ``SACLoss.qvalue_v2_loss`` and
    replaces its ``_make_vmap``: private code that may change in any TorchRL release. On
    another version this fails (it does not skip): check that module against the new
    ``SACLoss``, then move ``TORCHRL_CHECKED`` and the pin in pyproject.toml together."""
    import torchrl
    from torchrl.objectives import SACLoss

    from boots_trl.agents.sac_loss import TORCHRL_CHECKED

    installed = ".".join(torchrl.__version__.split(".")[:2])
    assert installed == TORCHRL_CHECKED, (
        f"TorchRL {torchrl.__version__} is installed; boots_trl/agents/sac_loss.py was checked "
        f"against {TORCHRL_CHECKED}"
    )
    for name in ("qvalue_v2_loss", "_make_vmap", "_compute_target_v2", "_reduce_loss"):
        assert callable(getattr(SACLoss, name, None)), name  # what the subclasses rely on
