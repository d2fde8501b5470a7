"""Tests of :class:`boots_trl.envs.PiecewiseLinearMDPEnv` (`envs/piecewise_env.py`)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs, step_mdp
from torchrl.modules import MLP, QValueActor

from boots_trl.envs import PiecewiseLinearMDPEnv, expressivity_mdp, paper_semi_rand_mdp, rand_mdp
from boots_trl.keys import (
    ACTION,
    DONE,
    NEXT,
    OBSERVATION,
    REWARD,
    STEP_COUNT,
    TERMINATED,
    TRUNCATED,
)

BATCH_SIZES = [None, [4], (2, 3)]


def _batch(batch_size) -> tuple[int, ...]:
    return () if batch_size is None else tuple(batch_size)


def _threshold_policy(threshold: float = 0.5) -> TensorDictModule:
    """Deterministic ``a = 1[s >= threshold]`` policy (no RNG), as a TensorDict module."""
    return TensorDictModule(
        lambda obs: (obs[..., 0] >= threshold).long(), in_keys=[OBSERVATION], out_keys=[ACTION]
    )


# ----------------------------------------------------------------------------- specs, shapes
@pytest.mark.parametrize("batch_size", BATCH_SIZES)
@pytest.mark.parametrize("time_feature", [False, True])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_check_env_specs(mdp, batch_size, time_feature, dtype):
    env = PiecewiseLinearMDPEnv(mdp, batch_size, time_feature=time_feature, dtype=dtype, seed=0)
    check_env_specs(env, break_when_any_done="both")
    batch = _batch(batch_size)
    assert env.batch_size == batch
    assert env.observation_spec[OBSERVATION].shape == (*batch, 2 if time_feature else 1)
    assert env.observation_spec[OBSERVATION].dtype == dtype
    assert env.observation_spec[STEP_COUNT].dtype == torch.int64
    assert env.action_spec.shape == batch and env.action_spec.space.n == mdp.num_actions
    assert env.reward_spec.shape == (*batch, 1)


@pytest.mark.parametrize("batch_size", BATCH_SIZES)
@pytest.mark.parametrize("time_feature", [False, True])
def test_rollout_shapes_and_done_only_at_horizon(mdp, batch_size, time_feature):
    horizon, batch = mdp.horizon, _batch(batch_size)
    env = PiecewiseLinearMDPEnv(mdp, batch_size, time_feature=time_feature, seed=1)
    steps = 2 * horizon + 3
    td = env.rollout(steps, break_when_any_done=False)
    assert td.batch_size == (*batch, steps)
    assert td[OBSERVATION].shape == (*batch, steps, 2 if time_feature else 1)
    assert td[ACTION].shape == (*batch, steps)
    for key in (REWARD, DONE, TERMINATED, TRUNCATED, STEP_COUNT):
        assert td[NEXT, key].shape == (*batch, steps, 1)
    t = torch.arange(steps)
    expected_step = (t % horizon).expand(*batch, steps)
    assert torch.equal(td[STEP_COUNT][..., 0], expected_step)
    expected_done = ((t + 1) % horizon == 0).expand(*batch, steps)
    assert torch.equal(td[NEXT, DONE][..., 0], expected_done)
    assert torch.equal(td[NEXT, TRUNCATED], td[NEXT, DONE])
    assert not td[NEXT, TERMINATED].any()
    state = td[OBSERVATION][..., 0]
    assert ((state >= 0) & (state < 1)).all()
    if time_feature:
        torch.testing.assert_close(
            td[OBSERVATION][..., 1], expected_step.float() / horizon, rtol=0, atol=0
        )
        torch.testing.assert_close(
            td[NEXT, OBSERVATION][..., 1], (expected_step + 1).float() / horizon, rtol=0, atol=0
        )
    short = env.rollout(steps, break_when_any_done=True)
    assert short.batch_size == (*batch, horizon)
    assert short[NEXT, DONE][..., -1, 0].all() and not short[NEXT, DONE][..., :-1, :].any()


# ------------------------------------------------------------------------- exact transitions
@pytest.mark.parametrize(
    "make_mdp", [paper_semi_rand_mdp, lambda: expressivity_mdp(5), lambda: rand_mdp(3)]
)
def test_transitions_match_mdp_and_numpy(make_mdp):
    mdp = make_mdp()
    env = PiecewiseLinearMDPEnv(mdp, [64], dtype=torch.float64, seed=2)
    torch.manual_seed(0)  # the random policy draws from torch's global RNG
    td = env.rollout(mdp.horizon, break_when_any_done=False)
    state, action = td[OBSERVATION], td[ACTION]
    next_state, reward = td[NEXT, OBSERVATION], td[NEXT, REWARD]
    torch.testing.assert_close(next_state, mdp.dynamics(state, action), rtol=0, atol=0)
    torch.testing.assert_close(reward, mdp.reward(state, action), rtol=0, atol=0)
    s, a = state[..., 0].numpy(), action.numpy()
    f = np.choose(a, [function(s) for function in mdp.dynamics_functions])
    r = np.choose(a, [function(s) for function in mdp.reward_functions])
    np.testing.assert_allclose(next_state[..., 0].numpy(), f, rtol=0, atol=1e-12)
    np.testing.assert_allclose(reward[..., 0].numpy(), r, rtol=0, atol=1e-12)
    # the chain is Markov in the tensordict: the next observation is the next step's input
    torch.testing.assert_close(next_state[:, :-1], state[:, 1:], rtol=0, atol=0)


def test_action_forms_agree(mdp):
    """``[*B]`` indices, ``[*B, 1]`` indices and bool one-hot give the same transition."""
    env = PiecewiseLinearMDPEnv(mdp, [5], dtype=torch.float64, seed=0)
    td = env.reset()
    action = torch.tensor([0, 1, 1, 0, 1])
    outputs = []
    for form in (action, action[:, None], torch.nn.functional.one_hot(action, 2).bool()):
        outputs.append(env.step(td.clone().set(ACTION, form))[NEXT])
    for out in outputs[1:]:
        torch.testing.assert_close(out[OBSERVATION], outputs[0][OBSERVATION], rtol=0, atol=0)
        torch.testing.assert_close(out[REWARD], outputs[0][REWARD], rtol=0, atol=0)


# ------------------------------------------------------------------------------------ seeding
def test_same_seed_same_rollouts(mdp):
    policy = _threshold_policy()
    runs = [
        PiecewiseLinearMDPEnv(mdp, [8], seed=7).rollout(25, policy, break_when_any_done=False)
        for _ in range(2)
    ]
    assert torch.equal(runs[0][OBSERVATION], runs[1][OBSERVATION])
    assert torch.equal(runs[0][NEXT, REWARD], runs[1][NEXT, REWARD])
    other = PiecewiseLinearMDPEnv(mdp, [8], seed=8).rollout(25, policy, break_when_any_done=False)
    assert not torch.equal(runs[0][OBSERVATION], other[OBSERVATION])
    env = PiecewiseLinearMDPEnv(mdp, [8], seed=0)
    env.set_seed(7)
    again = env.rollout(25, policy, break_when_any_done=False)
    assert torch.equal(runs[0][OBSERVATION], again[OBSERVATION])


# ------------------------------------------------------------------------------------- resets
@pytest.mark.parametrize("time_feature", [False, True])
def test_reset_to_given_states(mdp, time_feature):
    env = PiecewiseLinearMDPEnv(mdp, [4], time_feature=time_feature, dtype=torch.float64)
    states = torch.tensor([[0.0], [0.25], [0.5], [0.999]], dtype=torch.float64)
    td = env.reset(TensorDict({OBSERVATION: states}, batch_size=[4]), set_state=True)
    torch.testing.assert_close(td[OBSERVATION][..., :1], states, rtol=0, atol=0)
    assert torch.equal(td[STEP_COUNT], torch.zeros(4, 1, dtype=torch.int64))
    if time_feature:
        assert torch.equal(td[OBSERVATION][..., 1], torch.zeros(4, dtype=torch.float64))
    # an observation of a later step (time feature 0.7) restarts at t = 0 from its state
    later = torch.cat((states, torch.full_like(states, 0.7)), -1) if time_feature else states
    td = env.reset(
        TensorDict({OBSERVATION: later, STEP_COUNT: torch.full((4, 1), 7)}, [4]), set_state=True
    )
    assert torch.equal(td[STEP_COUNT], torch.zeros(4, 1, dtype=torch.int64))
    # rollout(set_state=True) starts from the given states and follows mdp.dynamics
    policy = _threshold_policy()
    rollout = env.rollout(
        3, policy, tensordict=TensorDict({OBSERVATION: states}, [4]), set_state=True
    )
    torch.testing.assert_close(rollout[OBSERVATION][:, 0, :1], states, rtol=0, atol=0)
    first_action = (states[:, 0] >= 0.5).long()
    torch.testing.assert_close(
        rollout[NEXT, OBSERVATION][:, 0, :1], mdp.dynamics(states, first_action), rtol=0, atol=0
    )
    # without set_state the given states are ignored (fresh U(0, 1) draws)
    fresh = env.reset(TensorDict({OBSERVATION: states}, batch_size=[4]))
    assert not torch.equal(fresh[OBSERVATION][..., :1], states)


def test_reset_to_given_state_unbatched(mdp):
    env = PiecewiseLinearMDPEnv(mdp)
    td = env.reset(TensorDict({OBSERVATION: torch.tensor([0.3])}), set_state=True)
    assert td[OBSERVATION].shape == (1,) and float(td[OBSERVATION]) == pytest.approx(0.3)


def test_partial_reset(mdp):
    env = PiecewiseLinearMDPEnv(mdp, [4], time_feature=True, seed=3)
    td = env.reset()
    for _ in range(3):
        td = step_mdp(env.rand_step(td))
    mask = torch.tensor([True, False, True, False])
    before = td.clone()
    td["_reset"] = mask[:, None]
    out = env.reset(td)
    assert torch.equal(out[STEP_COUNT][..., 0], torch.where(mask, 0, 3))
    torch.testing.assert_close(out[OBSERVATION][~mask], before[OBSERVATION][~mask], rtol=0, atol=0)
    assert not torch.equal(out[OBSERVATION][mask, 0], before[OBSERVATION][mask, 0])
    assert torch.equal(out[OBSERVATION][mask, 1], torch.zeros(2))
    assert not out[DONE].any()
    # staggered episodes keep their own clocks through auto-resets
    rollout = env.rollout(
        2 * mdp.horizon, tensordict=out, auto_reset=False, break_when_any_done=False
    )
    done = rollout[NEXT, DONE][..., 0]
    assert torch.equal(done[0].nonzero().flatten(), torch.tensor([9, 19]))
    assert torch.equal(done[1].nonzero().flatten(), torch.tensor([6, 16]))


# --------------------------------------------------------------------------------- collectors
@pytest.mark.parametrize("batch_size", [None, [4]])
def test_collector_random_policy(mdp, batch_size):
    env = PiecewiseLinearMDPEnv(mdp, batch_size, seed=0)
    collector = Collector(env, None, frames_per_batch=16, total_frames=48)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 3
    expected = (16,) if batch_size is None else (4, 4)
    for batch in batches:
        assert batch.batch_size == expected
        assert batch[ACTION].shape == expected
        assert batch[NEXT, REWARD].shape == (*expected, 1)
        step = batch[STEP_COUNT]
        assert ((step >= 0) & (step < mdp.horizon)).all()
        assert torch.equal(batch[NEXT, DONE], batch[NEXT, STEP_COUNT] == mdp.horizon)


@pytest.mark.parametrize("batch_size", [None, [4]])
def test_collector_qvalue_actor(mdp, batch_size):
    env = PiecewiseLinearMDPEnv(mdp, batch_size, time_feature=True, seed=0)
    torch.manual_seed(0)
    net = MLP(
        in_features=2, out_features=mdp.num_actions, num_cells=[16], activation_class=torch.nn.ReLU
    )
    # QValueActor's spec is per sample: a batched env needs the unbatched action spec
    actor = QValueActor(net, in_keys=[OBSERVATION], spec=env.action_spec_unbatched)
    collector = Collector(
        env, actor, frames_per_batch=16, total_frames=32, auto_register_policy_transforms=False
    )
    batches = list(collector)
    collector.shutdown()
    expected = (16,) if batch_size is None else (4, 4)
    for batch in batches:
        assert batch.batch_size == expected
        assert batch[ACTION].shape == expected and batch[ACTION].dtype == torch.int64
        assert batch["action_value"].shape == (*expected, mdp.num_actions)
        greedy = batch["action_value"].argmax(-1)
        assert torch.equal(batch[ACTION], greedy)
        torch.testing.assert_close(
            batch[NEXT, REWARD], mdp.reward(batch[OBSERVATION], batch[ACTION]), rtol=0, atol=0
        )


# ------------------------------------------------------------------------------- bad input
def test_bad_actions_raise(mdp):
    env = PiecewiseLinearMDPEnv(mdp, [4], seed=0)
    td = env.reset()
    with pytest.raises(ValueError, match=r"action must lie in \[0, 1\]"):
        env.step(td.clone().set(ACTION, torch.tensor([0, 1, 2, 0])))
    with pytest.raises(ValueError, match=r"action must lie in \[0, 1\]"):
        env.step(td.clone().set(ACTION, torch.tensor([0, -1, 1, 0])))
    with pytest.raises(ValueError, match="got shape"):
        env.step(td.clone().set(ACTION, torch.zeros(4, 3, dtype=torch.int64)))
    with pytest.raises(ValueError, match="exactly one"):
        env.step(td.clone().set(ACTION, torch.ones(4, 2, dtype=torch.bool)))
    with pytest.raises(TypeError, match="dtype torch.float32"):
        env.step(td.clone().set(ACTION, torch.zeros(4)))
    with pytest.raises(RuntimeError, match="shape==env.batch_size"):
        env.step(TensorDict({ACTION: torch.zeros(3, dtype=torch.int64)}, batch_size=[3]))
    with pytest.raises(KeyError, match="'action'"):
        env.step(td.clone())


def test_bad_state_and_step_raise(mdp):
    env = PiecewiseLinearMDPEnv(mdp, [2], seed=0)
    with pytest.raises(ValueError, match=r"states must lie in \[0, 1\)"):
        env.reset(TensorDict({OBSERVATION: torch.tensor([[0.5], [1.0]])}, [2]), set_state=True)
    with pytest.raises(ValueError, match="observation must be a float tensor of shape"):
        env.reset(TensorDict({OBSERVATION: torch.zeros(2, 0)}, [2]), set_state=True)
    with pytest.raises(KeyError, match="'observation'"):
        env.reset(TensorDict({}, [2]), set_state=True)
    with pytest.raises(ValueError, match=r"states must lie in \[0, 1\)"):
        env.reset(TensorDict({OBSERVATION: torch.tensor([[-0.1], [0.5]])}, [2]), set_state=True)
    for bad in (float("nan"), float("inf")):  # NaN passed the range check before (NaN < 0 False)
        states = torch.tensor([[0.5], [bad]])
        with pytest.raises(ValueError, match="must be finite.*1 NaN/inf of 2"):
            env.reset(TensorDict({OBSERVATION: states}, [2]), set_state=True)
    td = env.reset()
    with pytest.raises(ValueError, match="observation states must be finite"):
        nan_obs = td.clone().set(OBSERVATION, torch.full((2, 1), float("nan")))
        env.step(nan_obs.set(ACTION, torch.zeros(2, dtype=torch.int64)))
    td[STEP_COUNT] = torch.full((2, 1), mdp.horizon)
    with pytest.raises(ValueError, match="reset the env"):
        env.step(td.set(ACTION, torch.zeros(2, dtype=torch.int64)))


def test_bad_constructor_arguments(mdp):
    with pytest.raises(TypeError, match="mdp must be a PiecewiseLinearMDP"):
        PiecewiseLinearMDPEnv("semi_rand")
    with pytest.raises(ValueError, match="batch_size entries"):
        PiecewiseLinearMDPEnv(mdp, [0])
    with pytest.raises(ValueError, match="dtype must be one of"):
        PiecewiseLinearMDPEnv(mdp, dtype=torch.float16)
    with pytest.raises(TypeError, match="time_feature must be a bool"):
        PiecewiseLinearMDPEnv(mdp, time_feature=1)


def test_imports_have_no_cycle():
    """The solver package imports first without TorchRL, then the envs (``boots_trl.envs``
    first is what this module's own imports do)."""
    script = (
        "import sys, boots_trl.piecewise; assert 'torchrl' not in sys.modules, 'torchrl'; "
        "import boots_trl.envs; from boots_trl.envs import PiecewiseLinearMDPEnv"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
