"""The planner's view of a model (`boots_trl/planners/transition.py`):
`ModelEnvTransition` (`BootsPlanner.from_model_env`) plans as the callables of
`from_env` do and as brute force, in a real env's rollouts; `CallableTransition` takes a
world model's tensor path; bad models are refused by name."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, InitTracker, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from boots_trl import keys
from boots_trl.envs import LearnedModelEnv
from boots_trl.models import DeltaMLPDynamics
from boots_trl.planners import BootsPlanner, CallableTransition
from tests.planners.helpers import (
    FAST_CEM,
    LQR,
    LQR_STATES,
    RandomProblem,
    brute_force,
    lqr_done,
    lqr_model_env,
    tanh_actor,
)


class LQREnv(EnvBase):
    """The LQR as a real TorchRL env; it counts no steps itself (add StepCounter/InitTracker)."""

    def __init__(self, lqr: LQR, seed: int = 0) -> None:
        super().__init__(batch_size=torch.Size([]))
        self.lqr = lqr
        self.observation_spec = Composite(observation=Unbounded((2,), dtype=torch.float64))
        self.action_spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
        self.reward_spec = Unbounded((1,), dtype=torch.float64)
        flag = Categorical(2, (1,), dtype=torch.bool)
        self.full_done_spec = Composite(done=flag.clone(), terminated=flag.clone())
        self._set_seed(seed)

    def _flags(self) -> dict:
        return {
            "done": torch.zeros(1, dtype=torch.bool),
            "terminated": torch.zeros(1, dtype=torch.bool),
        }

    def _reset(self, tensordict=None, **kwargs):
        obs = torch.rand(2, generator=self._generator, dtype=torch.float64) * 2 - 1
        return TensorDict({keys.OBSERVATION: obs, **self._flags()}, [])

    def _step(self, tensordict):
        obs, action = tensordict[keys.OBSERVATION], tensordict[keys.ACTION]
        next_obs = self.lqr.dynamics(obs, action)
        reward = self.lqr.reward(obs, action, next_obs)
        return TensorDict({keys.OBSERVATION: next_obs, keys.REWARD: reward, **self._flags()}, [])

    def _set_seed(self, seed):
        self._generator = torch.Generator().manual_seed(int(seed))


@pytest.mark.parametrize("method", ["cem_action", "cem_noise"])
def test_from_model_env_equals_from_env(method):
    """Planning through the model env gives exactly the actions and values of the callables."""
    lqr = LQR()
    model_env = lqr_model_env(lqr)
    common = dict(
        horizon=2,
        gamma=lqr.gamma,
        method=method,
        cem=FAST_CEM,
        seed=0,
        policy=tanh_actor(-3.0, 3.0) if method == "cem_noise" else None,
        compile=False,
    )
    through_env = BootsPlanner.from_model_env(model_env, lqr.q, **common)
    direct = BootsPlanner.from_env(
        model_env,
        lqr.dynamics,
        lqr.reward,
        lqr.q,
        done=lambda obs, action, next_obs: lqr_done(next_obs),
        **common,
    )
    assert through_env.action_spec == direct.action_spec
    for step in range(3):  # the warm start carries over identically
        td = TensorDict(
            {
                keys.OBSERVATION: LQR_STATES + 0.1 * step,
                keys.STEP_COUNT: torch.full((4, 1), step, dtype=torch.long),
            },
            [4],
        )
        a, b = through_env(td.clone()), direct(td.clone())
        torch.testing.assert_close(a[keys.ACTION], b[keys.ACTION], rtol=0, atol=0)
        torch.testing.assert_close(a["boots", "value"], b["boots", "value"], rtol=0, atol=0)


def test_from_model_env_exhaustive_matches_brute_force():
    """A discrete model env: exhaustive planning through it equals enumeration (plain loops)."""
    problem = RandomProblem(3, seed=5)
    obs = torch.rand(4, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    model_env = LearnedModelEnv(
        problem.dynamics,
        problem.reward,
        lambda next_obs: next_obs[..., :1] > 0.6,  # problem.done reads next_obs only
        Categorical(3),
        2,
        dtype=torch.float64,
    )
    planner = BootsPlanner.from_model_env(model_env, problem.q, horizon=3, gamma=0.8, compile=False)
    out = planner(TensorDict({keys.OBSERVATION: obs}, [4]))
    expected = brute_force(problem, obs, 3, 3, 0.8)
    torch.testing.assert_close(out["boots", "value"][:, 0], expected.amax(-1))
    torch.testing.assert_close(out[keys.ACTION], expected.argmax(-1))


def test_from_model_env_plans_real_env_rollouts_without_reset():
    """`real_env.rollout(n, planner)` twice: episode 2 starts as a fresh planner would."""
    lqr = LQR()
    model_env = lqr_model_env(lqr, termination=None)

    def make_planner():
        return BootsPlanner.from_model_env(
            model_env,
            lqr.q,
            horizon=2,
            gamma=lqr.gamma,
            method="cem_action",
            cem=FAST_CEM,
            seed=0,
            compile=False,
        )

    for tracker in (StepCounter, InitTracker):
        env = TransformedEnv(LQREnv(lqr, seed=1), tracker())
        check_env_specs(env)
        planner = make_planner()
        first = env.rollout(6, planner)
        second = env.rollout(6, planner)
        assert first.batch_size == second.batch_size == (6,)
        assert not torch.equal(first[keys.OBSERVATION][0], second[keys.OBSERVATION][0])
        fresh = make_planner()(second[0].exclude(keys.ACTION, "boots", keys.NEXT))
        torch.testing.assert_close(second[keys.ACTION][0], fresh[keys.ACTION], rtol=0, atol=0)
        # and the rest of the episode as well: the fresh planner replays episode 2 exactly
        replay = make_planner()
        for t in range(6):
            action = replay(second[t].exclude(keys.ACTION, "boots", keys.NEXT))[keys.ACTION]
            torch.testing.assert_close(second[keys.ACTION][t], action, rtol=0, atol=0)
        # near the LQR optimum from every state on the way
        expected = lqr.optimal_action(second[keys.OBSERVATION])
        torch.testing.assert_close(second[keys.ACTION], expected, atol=0.05, rtol=0)


def test_from_model_env_errors():
    lqr = LQR()
    real_env = LQREnv(lqr)
    with pytest.raises(TypeError, match="ModelBasedEnvBase.*LQREnv.*from_env"):
        BootsPlanner.from_model_env(real_env, lqr.q, compile=False)
    with pytest.raises(TypeError, match="from_model_env"):
        BootsPlanner(lqr_model_env(lqr), lqr.q, action_spec=real_env.action_spec, compile=False)
    with pytest.raises(TypeError, match="from_model_env"):
        CallableTransition(lqr_model_env(lqr), lqr.reward)
    with pytest.raises(TypeError, match=r"do not pass \['done'\]"):
        BootsPlanner.from_model_env(lqr_model_env(lqr), lqr.q, done=lqr_done, compile=False)
    with pytest.raises(KeyError, match="no observation 'obs'"):
        BootsPlanner.from_model_env(lqr_model_env(lqr), lqr.q, observation_key="obs", compile=False)
    with pytest.raises(TypeError, match="needs dynamics and reward"):
        CallableTransition(None, None)
    with pytest.raises(TypeError, match="transition must be a callable"):
        BootsPlanner(None, lqr.q, action_spec=real_env.action_spec, compile=False)


def test_world_model_dynamics_use_the_tensor_path():
    """A WorldModel as dynamics: same plan as its plain callable, no tensordict per step."""
    model = DeltaMLPDynamics(2, 1, cells=(16,)).double()
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    common = dict(action_spec=spec, horizon=2, method="cem_action", cem=FAST_CEM, seed=0)
    common["compile"] = False
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    as_module = BootsPlanner(CallableTransition(model, lqr.reward), lqr.q, **common)(td.clone())
    as_lambda = BootsPlanner(
        CallableTransition(lambda s, a: model(s, a), lqr.reward), lqr.q, **common
    )(td.clone())
    torch.testing.assert_close(as_module[keys.ACTION], as_lambda[keys.ACTION], rtol=0, atol=0)
