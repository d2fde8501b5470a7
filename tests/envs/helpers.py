"""A Hopper model env around a hand-made model (it moves forward; optionally the torso
drops to the floor), for the model-env and MBSAC tests."""

from __future__ import annotations

from boots_trl.envs import LearnedModelEnv, make_mujoco_env, reward_fn, termination_fn


def _hopper_model_env(fall: bool):
    env = make_mujoco_env("Hopper", sim_state=False)
    obs_dim = env.observation_spec["observation"].shape[-1]

    def model(obs, action):  # moves forward; optionally drops the torso to the floor
        nxt = obs.clone()
        nxt[..., 0] += 0.01 * action.sum(-1)
        if fall:
            nxt[..., 1] = 0.1  # z below the healthy range
        return nxt

    model_env = LearnedModelEnv(
        model,
        reward_fn("Hopper"),
        termination_fn("Hopper"),
        env.full_action_spec["action"],
        obs_dim,
    )
    starts = env.rollout(5, break_when_any_done=False)["observation"]
    return env, model_env, model, starts
