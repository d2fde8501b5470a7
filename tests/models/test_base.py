"""The world-model interface and normaliser (`boots_trl/models/base.py`): every model
through both call styles, renamed keys, running statistics against numpy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from boots_trl.models import (
    DeltaMLPDynamics,
    DynamicsConfig,
    FixupDynamics,
    RunningNormalizer,
    ToyDynamicsModel,
    WorldModel,
    make_dynamics_model,
)


def test_running_normalizer_matches_numpy_over_uneven_batches():
    generator = np.random.default_rng(0)
    data = generator.normal(3.0, [0.5, 2.0, 10.0], size=(1001, 3))
    norm = RunningNormalizer(3)
    for chunk in np.array_split(data, [1, 7, 300, 301, 900]):
        norm.update(torch.as_tensor(chunk, dtype=torch.float32))
    assert int(norm.count) == 1001
    torch.testing.assert_close(norm.mean, torch.as_tensor(data.mean(0)), atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(norm.std, torch.as_tensor(data.std(0)), atol=1e-6, rtol=1e-6)
    x = torch.as_tensor(data[:5], dtype=torch.float32)
    torch.testing.assert_close(norm.denormalize(norm.normalize(x)), x, atol=1e-5, rtol=1e-5)


def test_running_normalizer_errors_and_state_dict():
    with pytest.raises(ValueError, match="dim must be >= 1"):
        RunningNormalizer(0)
    norm = RunningNormalizer(2)
    torch.testing.assert_close(norm.std, torch.ones(2, dtype=torch.float64))
    with pytest.raises(ValueError, match="last dim 3"):
        norm.update(torch.zeros(4, 3))
    norm.update(torch.randn(10, 2))
    copy = RunningNormalizer(2)
    copy.load_state_dict(norm.state_dict())
    torch.testing.assert_close(copy.std, norm.std)


def _world_models():
    torch.manual_seed(0)
    mlp = DeltaMLPDynamics(4, 2, cells=(16,))
    fixup = FixupDynamics(4, 2, units=16, num_blocks=2)
    torch.nn.init.normal_(fixup.net.output.weight)  # so the network output matters
    for model in (mlp, fixup):
        model.update_normalizers(torch.randn(50, 4) + 2, torch.rand(50, 2), torch.randn(50, 4))
    obs, action = torch.randn(3, 5, 4), torch.rand(3, 5, 2) * 2 - 1
    toy_obs = torch.rand(3, 5, 1)
    toy_action = torch.randint(0, 3, (3, 5))
    return [
        ("mlp", mlp, obs, action),
        (
            "fixup",
            make_dynamics_model(DynamicsConfig(kind="fixup", fixup_units=8), 4, 2),
            obs,
            action,
        ),
        ("fixup_random", fixup, obs, action),
        ("toy", ToyDynamicsModel(3), toy_obs, toy_action),
    ]


@pytest.mark.parametrize("case", range(4), ids=["mlp", "fixup_config", "fixup_random", "toy"])
def test_world_models_give_the_same_next_obs_through_both_call_styles(case):
    name, model, obs, action = _world_models()[case]
    assert isinstance(model, WorldModel)
    assert model.in_keys == ["observation", "action"]
    assert model.out_keys == [("next", "observation")]
    with torch.no_grad():
        from_tensors = model(obs, action)
        td = TensorDict({"observation": obs, "action": action}, obs.shape[:-1])
        out = model(td)
        assert out is td  # written in place, as TorchRL modules do
        torch.testing.assert_close(out["next", "observation"], from_tensors, rtol=0, atol=0)
        torch.testing.assert_close(
            model.next_observation(obs, action), from_tensors, rtol=0, atol=0
        )
        # batched over the leading dims == a plain loop over them
        loop = torch.stack([model(obs[i], action[i]) for i in range(obs.shape[0])])
        torch.testing.assert_close(loop, from_tensors, rtol=1e-6, atol=1e-6)
    with pytest.raises(KeyError, match="keys present"):
        model(TensorDict({"observation": obs}, obs.shape[:-1]))
    with pytest.raises(TypeError, match="no action"):
        model(obs)


def test_world_model_in_a_tensordict_sequential_and_renamed_keys():
    from tensordict.nn import TensorDictModule, TensorDictSequential

    model = DeltaMLPDynamics(4, 2, cells=(8,)).set_keys(observation="s", next_observation="s2")
    assert model.in_keys == ["s", "action"] and model.out_keys == ["s2"]
    policy = TensorDictModule(torch.nn.Linear(4, 2), in_keys=["s"], out_keys=["action"])
    td = TensorDictSequential(policy, model)(TensorDict({"s": torch.randn(6, 4)}, [6]))
    with torch.no_grad():
        torch.testing.assert_close(td["s2"], model(td["s"], td["action"]))


def test_model_modules_import_without_a_cycle():
    """base.py holds the shared classes: dynamics and fixup import it, never each other's."""
    import boots_trl.models.base as base
    import boots_trl.models.dynamics as dynamics
    import boots_trl.models.fixup as fixup

    assert dynamics.NormalizedDeltaDynamics is base.NormalizedDeltaDynamics
    assert fixup.FixupDynamics.__mro__[1] is base.NormalizedDeltaDynamics
    assert issubclass(dynamics.DeltaMLPDynamics, base.WorldModel)
