"""`LearnedModelEnv` (`envs/model_env.py`): a step is the model's next state with the
known reward and termination; it needs given start states."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from boots_trl.envs import reward_fn, termination_fn
from tests.envs.helpers import _hopper_model_env


def test_learned_model_env_step_matches_model_and_known_functions():
    env, model_env, model, starts = _hopper_model_env(fall=False)
    td = model_env.reset(TensorDict({"observation": starts}, [5]))
    td["action"] = torch.rand(5, 3) * 2 - 1
    out = model_env.step(td)["next"]
    expected = model(starts, td["action"])
    torch.testing.assert_close(out["observation"], expected)
    torch.testing.assert_close(out["reward"], reward_fn("Hopper")(starts, td["action"], expected))
    assert torch.equal(out["terminated"], termination_fn("Hopper")(expected))
    assert not model_env.batch_locked
    with pytest.raises(ValueError, match="no start-state distribution"):
        model_env.reset()
