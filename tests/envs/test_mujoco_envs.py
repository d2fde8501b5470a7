"""MuJoCo v5 envs for planning: specs, reward/termination functions vs the simulator, oracle."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from boots_trl.envs.mujoco_envs import (
    LAYOUTS,
    MUJOCO_ENV_NAMES,
    SIM_STATE,
    OracleDynamics,
    episode_breakdown,
    make_mujoco_env,
    make_planning_gym_env,
    reward_fn,
    reward_terms,
    termination_fn,
)
from boots_trl.keys import OBSERVATION

# float32 observations: (x' - x) / dt loses ~ulp(x) / dt (dt = 0.008 for Hopper/Walker2d).
FLOAT32_REWARD_ATOL = 1e-4
FLOAT64_ATOL = 1e-5


def _float64_transitions(name: str, num: int = 2000, seed: int = 0) -> dict[str, np.ndarray]:
    """Half uniform-random actions, half a noisy random-walk policy with state perturbations."""
    env = make_planning_gym_env(name)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    action = np.zeros_like(low)
    rows = {k: [] for k in ("obs", "action", "next_obs", "reward", "terminated", "qvel_abs")}
    for t in range(num):
        perturbed = t >= num // 2
        if perturbed:
            action = np.clip(action + 0.3 * (high - low) * rng.normal(size=low.shape), low, high)
            if t % 20 == 0:  # jump to a nearby off-trajectory state
                u.set_state(
                    u.data.qpos + 0.05 * rng.normal(size=u.model.nq),
                    u.data.qvel + 0.5 * rng.normal(size=u.model.nv),
                )
                obs = env.current()
        else:
            action = rng.uniform(low, high)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        for k, v in zip(
            rows,
            (obs[OBSERVATION], action, next_obs[OBSERVATION], reward, terminated),
            strict=False,
        ):
            rows[k].append(np.asarray(v, dtype=np.float64))
        rows["qvel_abs"].append(np.abs(u.data.qvel).max())
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    return {k: torch.as_tensor(np.stack(v)) for k, v in rows.items()}


@pytest.mark.parametrize("name", MUJOCO_ENV_NAMES)
def test_check_env_specs(name):
    env = make_mujoco_env(name)
    check_env_specs(env, seed=0)
    td = env.reset()
    assert td[OBSERVATION].shape == (LAYOUTS[name].obs_dim,)
    assert td[OBSERVATION].dtype == torch.float32
    assert td[SIM_STATE].dtype == torch.float64
    assert SIM_STATE not in make_mujoco_env(name, sim_state=False).reset().keys()


@pytest.mark.parametrize("name", MUJOCO_ENV_NAMES)
def test_reward_and_termination_float64(name):
    data = _float64_transitions(name)
    reward = reward_fn(name)(data["obs"], data["action"], data["next_obs"])
    torch.testing.assert_close(reward, data["reward"][:, None], atol=FLOAT64_ATOL, rtol=0)
    terminated = termination_fn(name)(data["next_obs"])[:, 0]
    expected = data["terminated"].bool()
    if name == "Hopper":
        # The observation clips qvel to [-10, 10]: |qvel| >= 100 (unhealthy) is invisible.
        wrong = terminated != expected
        assert (data["qvel_abs"][wrong] >= 100).all()
    else:
        assert torch.equal(terminated, expected)
    if name != "HalfCheetah":
        assert expected.any(), "the test data should contain terminations"


@pytest.mark.parametrize("name", MUJOCO_ENV_NAMES)
def test_reward_and_termination_float32_torchrl(name):
    env = make_mujoco_env(name)
    env.set_seed(1)
    td = env.rollout(2000, break_when_any_done=False)
    reward = reward_fn(name)(td[OBSERVATION], td["action"], td["next", OBSERVATION])
    torch.testing.assert_close(reward, td["next", "reward"], atol=FLOAT32_REWARD_ATOL, rtol=1e-5)
    assert torch.equal(termination_fn(name)(td["next", OBSERVATION]), td["next", "terminated"])
    # batched over any leading shape: [2, 1000] gives the same as [2000]
    fn = reward_fn(name)
    folded = fn(
        *(x.reshape(2, 1000, -1) for x in (td[OBSERVATION], td["action"], td["next", OBSERVATION]))
    )
    torch.testing.assert_close(folded.reshape(-1, 1), reward, atol=0, rtol=0)


@pytest.mark.parametrize("name", MUJOCO_ENV_NAMES)
def test_oracle_matches_env(name):
    env = make_mujoco_env(name)
    env.set_seed(2)
    td = env.rollout(200, break_when_any_done=False)
    keep = ~td["next", "done"][:, 0]  # after a done the env resets: not a transition
    oracle = OracleDynamics(name)
    next_obs, next_sim = oracle(td[OBSERVATION], td["action"], td[SIM_STATE])
    torch.testing.assert_close(next_obs[keep], td["next", OBSERVATION][keep], atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(next_sim[keep], td["next", SIM_STATE][keep], atol=1e-9, rtol=0)
    # any leading shape, and the tensordict interface
    folded = TensorDict(
        {k: td[k].reshape(4, 50, -1) for k in (OBSERVATION, "action", SIM_STATE)}, [4, 50]
    )
    out = oracle(folded)
    torch.testing.assert_close(out["next", OBSERVATION].reshape(200, -1), next_obs, atol=0, rtol=0)
    torch.testing.assert_close(out["next", SIM_STATE].reshape(200, -1), next_sim, atol=0, rtol=0)


@pytest.mark.parametrize("name", ["HalfCheetah", "Ant"])
def test_oracle_from_observation_only(name):
    """HalfCheetah and Ant observations determine the simulator state (x included)."""
    data = _float64_transitions(name, num=200)
    next_obs, _ = OracleDynamics(name, sim_state_key=None)(data["obs"], data["action"])
    torch.testing.assert_close(next_obs, data["next_obs"], atol=1e-6, rtol=1e-6)


def test_unknown_name_and_bad_arguments():
    with pytest.raises(ValueError, match="valid"):
        make_mujoco_env("Swimmer")
    with pytest.raises(ValueError, match="allowed"):
        make_mujoco_env("Hopper", exclude_current_positions_from_observation=True)
    with pytest.raises(ValueError, match="must end in 18"):
        reward_fn("HalfCheetah")(torch.zeros(17), torch.zeros(6), torch.zeros(17))
    oracle = OracleDynamics("Hopper-v5")
    with pytest.raises(ValueError, match="action must have shape"):
        oracle(torch.zeros(5, 12), torch.zeros(5, 2))
    with pytest.raises(KeyError, match="action"):
        oracle(TensorDict({OBSERVATION: torch.zeros(3, 12)}, [3]))


def test_oracle_world_model_interface_and_call_styles():
    """The oracle as a WorldModel: the tensordict call, the tuple call and next_observation."""
    env = make_mujoco_env("HalfCheetah")
    env.set_seed(3)
    td = env.rollout(20, break_when_any_done=False)
    obs, action = td[OBSERVATION], td["action"]
    oracle = OracleDynamics("HalfCheetah", sim_state_key=None, num_threads=1)
    assert oracle.in_keys == [OBSERVATION, "action"]
    assert oracle.out_keys == [("next", OBSERVATION)]
    from_tuple = oracle(obs, action)[0]
    from_method = oracle.next_observation(obs, action)
    data = TensorDict({OBSERVATION: obs, "action": action}, [20])
    out = oracle(data)
    assert out is data
    torch.testing.assert_close(out["next", OBSERVATION], from_tuple, atol=0, rtol=0)
    torch.testing.assert_close(from_method, from_tuple, atol=0, rtol=0)
    with_sim = OracleDynamics("HalfCheetah", num_threads=1)
    assert with_sim.in_keys == [OBSERVATION, "action", SIM_STATE]
    assert with_sim.out_keys == [("next", OBSERVATION), ("next", SIM_STATE)]
    exact = with_sim.next_observation(obs, action, td[SIM_STATE])
    torch.testing.assert_close(exact, with_sim(obs, action, td[SIM_STATE])[0], atol=0, rtol=0)


@pytest.mark.parametrize("name", ["Hopper", "Humanoid"])  # rollout-based and looped steps
def test_oracle_steps_an_empty_batch_to_an_empty_batch(name):
    oracle = OracleDynamics(name, sim_state_key=None, num_threads=1)
    layout = oracle.layout
    obs = torch.zeros(0, layout.obs_dim)
    next_obs, next_sim = oracle(obs, torch.zeros(0, layout.nu))
    assert next_obs.shape == (0, layout.obs_dim) and next_sim.shape == (0, layout.sim_state_dim)


def test_oracle_rejects_nonfinite_states_and_actions():
    """MuJoCo resets a NaN state and returns finite, wrong states; the oracle raises instead."""
    oracle = OracleDynamics("Hopper", num_threads=1)
    env = make_mujoco_env("Hopper")
    env.set_seed(0)
    td = env.rollout(4, break_when_any_done=False)
    obs, action, sim = td[OBSERVATION], td["action"], td[SIM_STATE]
    nan_obs, nan_action, nan_sim = obs.clone(), action.clone(), sim.clone()
    nan_obs[1, 3] = float("nan")
    nan_action[2, 0] = float("inf")
    nan_sim[0, 0] = float("nan")
    with pytest.raises(ValueError, match="observation holds NaN/inf in 1 of 4"):
        oracle(nan_obs, action)
    with pytest.raises(ValueError, match="action holds NaN/inf in 1 of 4"):
        oracle.next_observation(obs, nan_action)
    with pytest.raises(ValueError, match="sim_state holds NaN/inf in 1 of 4"):
        oracle(TensorDict({OBSERVATION: obs, "action": action, SIM_STATE: nan_sim}, [4]))
    oracle(nan_obs, action, sim)  # the state comes from sim_state: the observation is unused
    ant = OracleDynamics("Ant", num_threads=1)  # the per-state loop path checks too
    with pytest.raises(ValueError, match="observation holds NaN/inf"):
        ant(torch.full((2, 108), float("nan")), torch.zeros(2, 8))


def test_hopper_termination_misses_only_unobservable_velocity():
    """v5 Hopper is unhealthy at |qvel| >= 100, which the clipped observation cannot show."""
    env = make_planning_gym_env("Hopper")
    env.reset(seed=0)
    u = env.unwrapped
    qvel = u.data.qvel.copy()
    qvel[5] = 500.0  # foot joint spinning fast: still > 100 after one step
    u.set_state(u.data.qpos.copy(), qvel)
    next_obs, _, terminated, _, _ = env.step(np.zeros(3))
    assert terminated and np.abs(u.data.qvel).max() >= 100
    obs = torch.as_tensor(next_obs[OBSERVATION])
    assert not termination_fn("Hopper")(obs).item()  # the documented omission
    assert obs[6:].abs().max() <= 10


def _reward_parts_from_gymnasium(name: str, steps: int = 300, seed: int = 3):
    """Random-action transitions (float64) with gymnasium's own ``info["reward_<part>"]``."""
    env = make_planning_gym_env(name)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows: dict[str, list] = {"obs": [], "action": [], "next_obs": []}
    parts: dict[str, list] = {}
    for _ in range(steps):
        action = rng.uniform(env.action_space.low, env.action_space.high)
        next_obs, _, terminated, truncated, info = env.step(action)
        for key, value in (("obs", obs), ("action", action), ("next_obs", next_obs)):
            rows[key].append(np.asarray(value[OBSERVATION] if key != "action" else value))
        for key, value in info.items():
            if key.startswith("reward_"):
                parts.setdefault(key.removeprefix("reward_"), []).append(float(value))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    data = {k: torch.as_tensor(np.stack(v), dtype=torch.float64) for k, v in rows.items()}
    return data, {k: torch.tensor(v, dtype=torch.float64)[:, None] for k, v in parts.items()}


@pytest.mark.parametrize("name", MUJOCO_ENV_NAMES)
def test_reward_terms_are_gymnasiums_reward_parts(name):
    """Each part equals gymnasium's ``info["reward_<part>"]`` (costs negative), the same parts
    in the order they add up to ``reward_fn``, which is their sum exactly."""
    data, expected = _reward_parts_from_gymnasium(name)
    parts = reward_terms(name)(data["obs"], data["action"], data["next_obs"])
    assert set(parts) == set(expected), (sorted(parts), sorted(expected))
    for key, value in parts.items():
        torch.testing.assert_close(value, expected[key], atol=FLOAT64_ATOL, rtol=0, msg=key)
    total = reward_fn(name)(data["obs"], data["action"], data["next_obs"])
    assert torch.equal(total, sum(parts.values()))


@pytest.mark.parametrize("name", ["Hopper", "Humanoid"])
def test_episode_breakdown_adds_up_to_the_return(name):
    """The parts of an episode sum to its return; the forward part is the forward weight
    times the distance over dt (the sum telescopes)."""
    env = make_mujoco_env(name, sim_state=False)
    env.set_seed(4)
    rollout = env.rollout(150, break_when_any_done=True)
    record = episode_breakdown(name)(rollout)
    total = float(rollout["next", "reward"].sum())
    assert sum(record["reward_parts"].values()) == pytest.approx(total, rel=1e-4, abs=1e-3)
    weight = 1.25 if name == "Humanoid" else 1.0
    forward = weight * record["x_distance"] / LAYOUTS[name].dt
    assert record["reward_parts"]["forward"] == pytest.approx(forward, rel=1e-3, abs=1e-3)
    x = LAYOUTS[name].forward_x
    assert record["x_distance"] == float(
        rollout["next", OBSERVATION][-1, x] - rollout[OBSERVATION][0, x]
    )
