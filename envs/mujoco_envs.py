"""MuJoCo benchmarks for model-based planning (`sec:benchmark`, `alg:boots`), gymnasium ``-v5``.

BOOTS plans with a dynamics model and scores imagined transitions with *known* reward and
termination functions of ``(s, a, s')``, as the authors do. So the observations built here carry
everything those functions need:

* the x position of the root is kept (``exclude_current_positions_from_observation=False``);
* Ant appends the torso body's ``xpos`` x and Humanoid the mass-centre x, the exact quantities
  gymnasium differentiates for the forward reward. They are *not* ``qpos[0]``: gymnasium reads
  ``data.xpos`` / ``data.xipos`` after ``mj_step``, i.e. from the forward pass of the last
  sub-step, one sub-step behind ``qpos`` (``qpos[0]`` would miss the reward by ~1e-2);
* the contact forces used by the Ant and Humanoid contact costs are already in the v5
  observations (``cfrc_ext[1:]``; ``cfrc_ext[0]``, the world body, is always zero).

Every env also carries ``"sim_state"`` = ``[qpos, qvel]`` (float64, unclipped). The observation
alone determines the simulator state except for Hopper and Walker2d, whose observed velocities
are clipped to [-10, 10]; with ``"sim_state"`` :class:`OracleDynamics` is exact for all five.

Layouts (slices of ``"observation"``) are in :data:`LAYOUTS` and ``docs/mujoco.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import DoubleToFloat, GymWrapper, RewardSum, StepCounter, TransformedEnv

from boots_trl.envs.mujoco_layouts import (
    LAYOUTS,
    MUJOCO_ENV_NAMES,
    MujocoLayout,
    _layout,
    group_indices,
    position_indices,
)
from boots_trl.envs.mujoco_log import quiet_mujoco
from boots_trl.keys import ACTION, NEXT, OBSERVATION, SIM_STATE, require_key
from boots_trl.models.base import WorldModel

quiet_mujoco()  # before any model is compiled: gymnasium's XML warning dropped, no log in cwd

__all__ = [
    "group_indices",
    "position_indices",
    "LAYOUTS",
    "MUJOCO_ENV_NAMES",
    "SIM_STATE",
    "MujocoLayout",
    "OracleDynamics",
    "make_mujoco_env",
    "make_planning_gym_env",
    "episode_breakdown",
    "reward_fn",
    "reward_terms",
    "termination_fn",
]


# gymnasium kwargs that keep the layout and the reward/termination functions valid.
_ALLOWED_GYM_KWARGS = frozenset(
    {"render_mode", "max_episode_steps", "reset_noise_scale", "width", "height", "camera_id"}
)


def _extra_x(layout: MujocoLayout, model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """The x that gymnasium v5 differentiates for Ant (torso xpos) and Humanoid (mass centre)."""
    if layout.extra_x == "torso_xpos_x":
        return float(data.xpos[1, 0])  # ant_v5 main_body=1
    mass = model.body_mass
    return float(mass @ data.xipos[:, 0] / mass.sum())  # humanoid_v5 mass_center


class _PlanningObservation(gym.Wrapper):
    """Dict observation ``{"observation": v5 obs (+ extra x), "sim_state": [qpos, qvel]}``."""

    def __init__(self, env: gym.Env, layout: MujocoLayout):
        super().__init__(env)
        self.layout = layout
        nstate = layout.sim_state_dim
        self.observation_space = gym.spaces.Dict(
            {
                OBSERVATION: gym.spaces.Box(-np.inf, np.inf, (layout.obs_dim,), np.float64),
                SIM_STATE: gym.spaces.Box(-np.inf, np.inf, (nstate,), np.float64),
            }
        )

    def current(self, obs: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The dict observation of the simulator's current data (``obs``: the v5 vector)."""
        u = self.env.unwrapped
        if obs is None:
            obs = u._get_obs()
        if self.layout.extra_x is not None:
            obs = np.append(obs, _extra_x(self.layout, u.model, u.data))
        parts = [u.data.qpos, u.data.qvel]
        if self.layout.full_obs_from_data:
            parts.append(u.data.qacc_warmstart)
        return {OBSERVATION: obs, SIM_STATE: np.concatenate(parts)}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self.current(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.current(obs), reward, terminated, truncated, info


def make_planning_gym_env(name: str, **kw) -> gym.Env:
    """The gymnasium v5 env with x kept, the extra x appended and ``"sim_state"`` (float64).

    ``gym.make``'s ``TimeLimit`` (1000 steps) stays inside, so time limits come out as
    ``truncated``, never ``terminated``.
    """
    layout = _layout(name)
    bad = sorted(set(kw) - _ALLOWED_GYM_KWARGS)
    if bad:
        raise ValueError(
            f"gymnasium kwargs {bad} would change the observation layout or the reward; "
            f"allowed: {sorted(_ALLOWED_GYM_KWARGS)}"
        )
    env = gym.make(f"{layout.name}-v5", exclude_current_positions_from_observation=False, **kw)
    return _PlanningObservation(env, layout)


def make_mujoco_env(
    name: str, *, sim_state: bool = True, device: str | torch.device = "cpu", **kw
) -> TransformedEnv:
    """TorchRL env of ``{name}-v5`` for planning (`sec:benchmark`).

    ``GymWrapper`` + ``DoubleToFloat`` (``"observation"`` only: ``"sim_state"`` stays float64 so
    the oracle stays exact) + ``StepCounter`` + ``RewardSum``. The time limit is gymnasium's
    ``TimeLimit`` (``max_episode_steps``, default 1000), reported as ``truncated``.

    Args:
        name: one of :data:`MUJOCO_ENV_NAMES` (``"-v5"`` suffix optional).
        sim_state: keep the ``"sim_state"`` entry (``[qpos, qvel]``) in the tensordict.
        device: device of the TorchRL env.
        **kw: passed to ``gym.make``; only kwargs that keep the layout are accepted.

    Humanoid's action spec is v5's ``[-0.4, 0.4]``: a tanh policy scales its output by 0.4.
    """
    env = GymWrapper(make_planning_gym_env(name, **kw), device=device)
    transforms = [DoubleToFloat(in_keys=[OBSERVATION]), StepCounter(), RewardSum()]
    env = TransformedEnv(env, transforms[0])
    if not sim_state:
        from torchrl.envs import ExcludeTransform

        env.append_transform(ExcludeTransform(SIM_STATE))
    for t in transforms[1:]:
        env.append_transform(t)
    return env


# ----------------------------------------------------------------------------- reward / done
def _ctrl_cost(action: torch.Tensor, weight: float) -> torch.Tensor:
    return weight * action.square().sum(-1, keepdim=True)


def _forward(obs: torch.Tensor, next_obs: torch.Tensor, layout: MujocoLayout) -> torch.Tensor:
    i = layout.forward_x
    return (next_obs[..., i : i + 1] - obs[..., i : i + 1]) / layout.dt


def _healthy(next_obs: torch.Tensor, layout: MujocoLayout) -> torch.Tensor:
    """Healthy flag ``[*B, 1]`` of gymnasium v5 (``is_healthy``) from the next observation."""
    z, angle = next_obs[..., 1:2], next_obs[..., 2:3]
    if layout.name == "Hopper":
        # state_vector()[2:] = qpos[2:], qvel; observed qvel is clipped to [-10, 10], so a
        # velocity beyond +-100 (unobservable) is the one case this misses.
        state = next_obs[..., 2:12]
        ok = ((state > -100.0) & (state < 100.0)).all(-1, keepdim=True)
        return ok & (z > 0.7) & (angle > -0.2) & (angle < 0.2)
    if layout.name == "Walker2d":
        return (z > 0.8) & (z < 2.0) & (angle > -1.0) & (angle < 1.0)
    if layout.name == "Ant":
        finite = torch.isfinite(next_obs[..., :29]).all(-1, keepdim=True)
        z = next_obs[..., 2:3]
        return finite & (z >= 0.2) & (z <= 1.0)
    if layout.name == "Humanoid":
        z = next_obs[..., 2:3]
        return (z > 1.0) & (z < 2.0)
    return torch.ones_like(z, dtype=torch.bool)


def termination_fn(name: str) -> Callable[[torch.Tensor], torch.Tensor]:
    """``termination_fn(name)(next_obs: [*B, obs_dim]) -> terminated: bool [*B, 1]`` (v5).

    HalfCheetah never terminates; the others terminate when unhealthy (see ``_healthy``).
    """
    layout = _layout(name)

    def fn(next_obs: torch.Tensor) -> torch.Tensor:
        _check_obs(next_obs, layout, "next_obs")
        if layout.name == "HalfCheetah":
            return torch.zeros_like(next_obs[..., :1], dtype=torch.bool)
        return ~_healthy(next_obs, layout)

    return fn


RewardTerms = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], dict[str, torch.Tensor]]


def reward_terms(name: str) -> RewardTerms:
    """``reward_terms(name)(obs, action, next_obs) -> {part: [*B, 1]}``: v5's reward in parts.

    The parts are gymnasium's ``info["reward_<part>"]``, costs negative, in the order they
    add up to :func:`reward_fn`: ``forward`` (forward_w * (x' - x) / dt), ``survive``
    (healthy_bonus * healthy(s'); not HalfCheetah), ``ctrl`` (-ctrl_w * |a|^2), ``contact``
    (Ant: -5e-4 * |clipped cfrc_ext'|^2; Humanoid: -min(5e-7 * |cfrc_ext'|^2, 10)).
    Weights: HalfCheetah (1, -, 0.1), Hopper / Walker2d (1, 1, 1e-3), Ant (1, 1, 0.5),
    Humanoid (1.25 on the mass-centre x, 5, 0.1).
    """
    layout = _layout(name)

    def fn(
        obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        _check_obs(obs, layout, "obs")
        _check_obs(next_obs, layout, "next_obs")
        if action.shape[-1] != layout.nu:
            raise ValueError(
                f"action must end in {layout.nu} for {layout.name}, got {tuple(action.shape)}"
            )
        forward = _forward(obs, next_obs, layout)
        if layout.name == "HalfCheetah":
            return {"forward": forward, "ctrl": -_ctrl_cost(action, 0.1)}
        healthy = _healthy(next_obs, layout).to(obs.dtype)
        if layout.name in ("Hopper", "Walker2d"):
            return {"forward": forward, "survive": healthy, "ctrl": -_ctrl_cost(action, 1e-3)}
        cfrc = next_obs[..., layout.slices["cfrc_ext"]]
        if layout.name == "Ant":
            contact = 5e-4 * cfrc.square().sum(-1, keepdim=True)  # already clipped to [-1, 1]
            return {
                "forward": forward,
                "survive": healthy,
                "ctrl": -_ctrl_cost(action, 0.5),
                "contact": -contact,
            }
        contact = (5e-7 * cfrc.square().sum(-1, keepdim=True)).clamp(max=10.0)
        return {
            "forward": 1.25 * forward,
            "survive": 5.0 * healthy,
            "ctrl": -_ctrl_cost(action, 0.1),
            "contact": -contact,
        }

    return fn


def reward_fn(name: str) -> Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]:
    """``reward_fn(name)(obs, action, next_obs) -> reward [*B, 1]``, gymnasium v5's reward:
    the sum of :func:`reward_terms`' parts."""
    terms = reward_terms(name)

    def fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        parts = iter(terms(obs, action, next_obs).values())
        total = next(parts)
        for part in parts:
            total = total + part
        return total

    return fn


def episode_breakdown(name: str) -> Callable[[TensorDictBase], dict]:
    """``breakdown(rollout) -> {"x_distance", "reward_parts"}`` of one episode's rollout.

    ``x_distance``: the final minus the initial x that the forward reward differentiates
    (Humanoid's mass centre, Ant's torso, the root elsewhere), in metres; ``reward_parts``:
    the episode's sum of each of :func:`reward_terms`' parts (they add up to the return).
    """
    layout = _layout(name)
    terms = reward_terms(name)

    def fn(rollout: TensorDictBase) -> dict:
        obs = rollout.get(OBSERVATION)
        next_obs = rollout.get((NEXT, OBSERVATION))
        i = layout.forward_x
        parts = terms(obs.double(), rollout.get(ACTION).double(), next_obs.double())
        return {
            "x_distance": float(next_obs[-1, i] - obs[0, i]),
            "reward_parts": {k: float(v.sum()) for k, v in parts.items()},
        }

    return fn


def _check_obs(obs: torch.Tensor, layout: MujocoLayout, arg: str) -> None:
    if obs.shape[-1:] != (layout.obs_dim,):
        raise ValueError(
            f"{arg} must end in {layout.obs_dim} for {layout.name}, got {tuple(obs.shape)}"
        )


# ----------------------------------------------------------------------------- oracle
class OracleDynamics(WorldModel):
    """True dynamics ``(s, a) -> s'`` of ``{name}-v5``: set the simulator state, step it.

    Batched over any leading shape. HalfCheetah, Hopper and Walker2d step in one batched
    ``mujoco.rollout`` call (C++, ``num_threads`` threads). Ant and Humanoid observations hold
    quantities of the last sub-step's forward pass (``cfrc_ext``, ``cinert``, ``cvel``,
    ``qfrc_actuator``, the extra x) that ``rollout`` does not return, and Humanoid's PGS solver
    needs its warm start (``qacc_warmstart``, up to 3e-6 in qvel without it), which ``rollout``
    does not return either; they step in a per-state loop (``mj_step`` in C, ``num_threads``
    Python threads) through gymnasium's own ``do_simulation`` / ``_get_obs``.

    The state comes from ``sim_state`` when given (exact for all envs) or else from the
    observation's qpos/qvel (exact except Hopper/Walker2d states with |qvel| > 10, which the
    observation clips, and Humanoid without its warm start). Non-finite states or actions raise
    ``ValueError`` (MuJoCo would silently reset such a state and return a finite, wrong one).

    A :class:`~boots_trl.models.base.WorldModel`, with one difference kept from before: the
    tensor call ``oracle(observation, action, sim_state=None)`` returns the pair
    ``(next_obs, next_sim_state)``; :meth:`next_observation` returns ``next_obs`` alone, the
    ``(obs, action) -> next_obs`` form every world model shares. On a tensordict it reads
    ``in_keys`` (observation, action[, sim_state]) and writes ``out_keys`` (``("next", ...)``);
    with ``sim_state_key=None`` those are exactly ``["observation", "action"]`` and
    ``[("next", "observation")]``.
    """

    def __init__(
        self,
        name: str,
        *,
        num_threads: int = 2,
        observation_key: str = OBSERVATION,
        action_key: str = ACTION,
        sim_state_key: str | None = SIM_STATE,
    ):
        super().__init__()
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        self.layout = _layout(name)
        self._gyms = [
            gym.make(
                f"{self.layout.name}-v5", exclude_current_positions_from_observation=False
            ).unwrapped
            for _ in range(num_threads if self.layout.full_obs_from_data else 1)
        ]
        self.model = self._gyms[0].model
        self.num_threads = num_threads
        self._datas = [mujoco.MjData(self.model) for _ in range(num_threads)]
        self._pool = ThreadPoolExecutor(num_threads) if self.layout.full_obs_from_data else None
        self.set_keys(observation=observation_key, action=action_key)
        self.sim_state_key = sim_state_key

    def set_keys(
        self,
        *,
        observation: Any = None,
        action: Any = None,
        next_observation: Any = None,
    ) -> OracleDynamics:
        """Rename the keys (``next_observation`` is always ``("next", observation)``)."""
        if next_observation is not None:
            raise ValueError(
                "OracleDynamics writes ('next', observation_key); pass observation= instead of "
                f"next_observation={next_observation!r}"
            )
        super().set_keys(observation=observation, action=action)
        self.next_observation_key = (NEXT, self.observation_key)
        self._update_keys()
        return self

    @property
    def sim_state_key(self) -> str | None:
        """The optional ``"sim_state"`` key read and written next to the observation."""
        return self._sim_state_key

    @sim_state_key.setter
    def sim_state_key(self, value: str | None) -> None:
        self._sim_state_key = value
        self._update_keys()

    def _update_keys(self) -> None:
        sim = getattr(self, "_sim_state_key", None)
        self.in_keys = [self.observation_key, self.action_key] + ([sim] if sim else [])
        self.out_keys = [self.next_observation_key] + ([(NEXT, sim)] if sim else [])

    def forward(
        self,
        observation: TensorDictBase | torch.Tensor,
        action: torch.Tensor | None = None,
        sim_state: torch.Tensor | None = None,
    ) -> TensorDictBase | tuple[torch.Tensor, torch.Tensor]:
        """``forward(td) -> td`` (writes the ``("next", ...)`` keys) or ``forward(obs, action,
        sim_state=None) -> (next_obs, next_sim_state)``, see :meth:`step`."""
        if isinstance(observation, TensorDictBase):
            if action is not None or sim_state is not None:
                raise TypeError("OracleDynamics called with a tensordict takes no other arguments")
            return self._forward_tensordict(observation)
        if action is None:
            raise TypeError("OracleDynamics takes a tensordict or (observation, action) tensors")
        return self.step(observation, action, sim_state)

    def next_observation(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        sim_state: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The next observation alone (the shared ``(obs, action) -> next_obs`` form)."""
        return self.step(observation, action, sim_state)[0]

    def _forward_tensordict(self, tensordict: TensorDictBase) -> TensorDictBase:
        where = f"{type(self).__name__}'s input"
        obs = require_key(tensordict, self.observation_key, where)
        action = require_key(tensordict, self.action_key, where)
        sim = tensordict.get(self.sim_state_key, None) if self.sim_state_key else None
        next_obs, next_sim = self.step(obs, action, sim)
        tensordict.set(self.next_observation_key, next_obs)
        if self.sim_state_key:
            tensordict.set((NEXT, self.sim_state_key), next_sim)
        return tensordict

    @torch.no_grad()
    def step(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        sim_state: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Next observations ``[*B, obs_dim]`` (input dtype) and ``sim_state``
        ``[*B, sim_state_dim]`` (float64) for ``observation: [*B, obs_dim]``, ``action: [*B, nu]``
        and optional ``sim_state: [*B, sim_state_dim]`` (see :class:`MujocoLayout`)."""
        L = self.layout
        _check_obs(observation, L, "observation")
        batch = observation.shape[:-1]
        if action.shape != (*batch, L.nu):
            raise ValueError(f"action must have shape {(*batch, L.nu)}, got {tuple(action.shape)}")
        n = math.prod(batch)
        if n == 0:  # an empty batch steps to an empty batch
            empty = observation.new_empty((*batch, L.obs_dim))
            return empty, torch.empty(
                (*batch, L.sim_state_dim), dtype=torch.float64, device=observation.device
            )
        if sim_state is not None:
            if sim_state.shape != (*batch, L.sim_state_dim):
                raise ValueError(
                    f"sim_state must have shape {(*batch, L.sim_state_dim)}, got "
                    f"{tuple(sim_state.shape)}"
                )
            sim = sim_state.reshape(n, -1).cpu().double().numpy()
            source = "sim_state"
        else:
            flat = observation.reshape(n, -1).cpu().double().numpy()
            sim = np.concatenate([flat[:, L.slices["qpos"]], flat[:, L.slices["qvel"]]], axis=1)
            source = "observation"
        ctrl = np.ascontiguousarray(action.reshape(n, L.nu).cpu().double().numpy())
        for arg, values in ((source, sim), ("action", ctrl)):
            if not np.isfinite(values).all():  # one vectorised check; MuJoCo would reset them
                bad = int((~np.isfinite(values)).any(axis=1).sum())
                raise ValueError(
                    f"OracleDynamics: {arg} holds NaN/inf in {bad} of {n} states; MuJoCo would "
                    "reset such a state and return a finite, wrong one"
                )
        if L.full_obs_from_data:
            next_obs, next_sim = self._step_in_loop(sim, ctrl)
        else:
            next_obs, next_sim = self._step_in_rollout(sim, ctrl)
        out_obs = torch.as_tensor(next_obs, dtype=observation.dtype, device=observation.device)
        out_sim = torch.as_tensor(next_sim, dtype=torch.float64, device=observation.device)
        return out_obs.reshape(*batch, L.obs_dim), out_sim.reshape(*batch, L.sim_state_dim)

    def _step_in_rollout(self, sim: np.ndarray, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        L = self.layout
        state0 = np.concatenate([np.zeros((len(sim), 1)), sim], axis=1)  # time = 0
        datas = self._datas if len(sim) > 1 else self._datas[:1]
        states, _ = mujoco.rollout.rollout(
            self.model, datas, state0, ctrl[:, None], nstep=L.frame_skip
        )
        qpos, qvel = states[:, -1, 1 : 1 + L.nq], states[:, -1, 1 + L.nq :]
        obs_qvel = qvel if L.qvel_clip is None else np.clip(qvel, -L.qvel_clip, L.qvel_clip)
        return np.concatenate([qpos, obs_qvel], axis=1), np.concatenate([qpos, qvel], axis=1)

    def _step_in_loop(self, sim: np.ndarray, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # A loop over states: the data-derived observation parts exist only in MjData. Chunks
        # run in threads (mj_step releases the GIL), one gymnasium env (its MjData) per thread.
        n = len(sim)
        obs = np.empty((n, self.layout.obs_dim))
        out = np.empty((n, self.layout.sim_state_dim))
        bounds = np.linspace(0, n, min(self.num_threads, n) + 1).astype(int)
        if len(bounds) == 2:
            self._loop_chunk(0, sim, ctrl, obs, out)
            return obs, out
        futures = [
            self._pool.submit(self._loop_chunk, j, sim[a:b], ctrl[a:b], obs[a:b], out[a:b])
            for j, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))
        ]
        for f in futures:
            f.result()
        return obs, out

    def _loop_chunk(
        self, j: int, sim: np.ndarray, ctrl: np.ndarray, obs: np.ndarray, out: np.ndarray
    ) -> None:
        u, L = self._gyms[j], self.layout
        m, d = u.model, u.data
        nq, nv = L.nq, L.nv
        for i in range(len(sim)):
            mujoco.mj_resetData(m, d)
            d.qpos[:] = sim[i, :nq]
            d.qvel[:] = sim[i, nq : nq + nv]
            if sim.shape[1] > nq + nv:
                d.qacc_warmstart[:] = sim[i, nq + nv :]
            u.do_simulation(ctrl[i], L.frame_skip)  # gymnasium's: mj_step x n, rnePostConstraint
            obs[i, :-1] = u._get_obs()
            obs[i, -1] = _extra_x(L, m, d)
            out[i, :nq], out[i, nq : nq + nv], out[i, nq + nv :] = d.qpos, d.qvel, d.qacc_warmstart
