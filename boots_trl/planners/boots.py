"""`BootsPlanner`: the BOOTS policy of `alg:boots` as a TensorDict module.

It reads the observation (any batch shape), plans with `equ:boots-q` through the functions in
`boots_trl.planners.functional`, and writes the action. Everything here is key moving,
input checking and the warm-start state of CEM; the maths lives in `functional`.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Sequence
from dataclasses import fields
from functools import partial

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded, Categorical, OneHot, TensorSpec
from torchrl.envs.model_based import ModelBasedEnvBase

from boots_trl import keys
from boots_trl.compile import CompiledOrEager, inference_options
from boots_trl.planners.config import (
    CONTINUOUS_METHODS,
    DISCRETE_METHODS,
    IS_INIT,
    METHODS,
    NONFINITE,
    PLANNER,
    TERMINAL_ACTIONS,
    CEMConfig,
    PlannerConfig,
)
from boots_trl.planners.functional import (
    beam_search,
    cem_iteration,
    exhaustive_bytes,
    exhaustive_search,
    objective_weights,
    reduce_ensemble,
    reduce_member_returns,
    reparametrise,
    shift_warm_start,
    shooting_returns,
)
from boots_trl.planners.transition import (
    CallableTransition,
    ModelEnvTransition,
    call_module,
    check_next_observation,
)

__all__ = [  # the option names stay importable from here, where they used to live
    "CONTINUOUS_METHODS",
    "DISCRETE_METHODS",
    "IS_INIT",
    "METHODS",
    "NONFINITE",
    "PLANNER",
    "TERMINAL_ACTIONS",
    "BootsPlanner",
    "CEMConfig",
    "PlannerConfig",
    "reparametrise",
]


def _has_out_key(module: object, key: object) -> bool | None:
    """Whether a TensorDict module declares ``key`` as an output (None when unknown)."""
    out_keys = getattr(module, "out_keys", None)
    if out_keys is None:
        return None
    return key in list(out_keys)


# what nonfinite="raise" checks, by name, in this order: the input first, then the outputs
CHECKED_OUTPUTS = ("observation", "dynamics", "reward", "qvalue")
# compiled graphs of `cem_iteration` a process keeps (dynamo's default is 8 per function): one
# per input shape, horizon, method and first / later iteration (with kept elites), so an
# ablation over five horizons makes 10 and the planner bench 16; past the limit dynamo would
# plan eagerly
ITERATION_GRAPHS = 64


class BootsPlanner(TensorDictModuleBase):
    """BOOTS (`alg:boots`): act by maximising `equ:boots-q` with a model and a Q function.

    ``pi(s) = argmax_{a_0} max_{a_1..a_k} sum_{h<k} gamma^h r(s_h, a_h) + gamma^k Q(s_k, a_k)``
    (done-masked; ``objective="authors"`` gives the authors' coded variant). ``horizon=0``
    is the greedy policy of ``Q``.

    Three ways to build one: ``BootsPlanner(dynamics, reward, qvalue, action_spec=...)``;
    :meth:`from_env` (the action spec of a real env); :meth:`from_model_env` (plan through any
    TorchRL ``ModelBasedEnvBase``, whose world model gives next state, reward and done, as
    TorchRL's ``CEMPlanner(env)`` does).

    Episodes and the CEM warm start: continuous planners keep the shifted CEM distribution
    of each batch element between calls (`TD-MPC2`'s warm start) and reset it, per element,
    where the input marks an episode start: ``is_init`` True (TorchRL's ``InitTracker``), or
    else ``step_count == 0`` (``StepCounter``; both MuJoCo makers and the toy env have it). When
    every element starts an episode (the first step of ``env.rollout``), a seeded planner also
    re-seeds its generator, so an episode's actions depend only on its start state and
    ``seed``, not on the episodes planned before. So ``env.rollout(n, planner)`` and
    collectors need no manual :meth:`reset`. An input with neither key hides episode starts:
    the warm start then carries over between calls (warned once); add ``InitTracker()`` to the
    env or call :meth:`reset` between episodes. The state is kept in the planner rather than
    in the tensordict (TorchRL's ``TensorDictPrimer`` route) so that no env transform or spec
    is needed and the planner works on any env that counts steps.

    Args:
        dynamics: ``(obs, action) -> next_obs`` batched callable, a
            :class:`~boots_trl.models.WorldModel` (called through ``next_observation``), or a
            TensorDict module reading ``observation_key``/``action_key`` and writing
            ``next_observation_key``. ``None`` with ``transition``.
        reward: ``(obs, action, next_obs) -> [..., 1]``; ``None`` with ``transition``.
        qvalue: a Q module or a list/tuple of them (ensemble, reduced by
            ``ensemble_reduction``). Discrete actions: a TensorDict module writing
            ``"action_value"`` (e.g. `QValueActor`) or ``obs -> [..., A]``. Continuous: a
            TensorDict module writing ``"state_action_value"`` or ``(obs, action) -> [..., 1]``.
            A leading extra output dim is treated as an ensemble dim. TensorDict Q modules
            also receive ``step_count`` (root step count + depth) when the input has it,
            which is how a time-dependent (finite-horizon) Q is used.
        action_spec: the spec of one action, without batch dims (see `from_env`).
        gamma: discount of the objective (the Q function's).
        config: the planner's settings (:class:`~boots_trl.planners.PlannerConfig`: horizon,
            method, objective, CEM, ...); its defaults when ``None``.
        done: optional ``(obs, action, next_obs) -> bool [..., 1]`` termination.
        policy: optional `ProbabilisticActor` (continuous): the sampling prior of
            ``"cem_noise"`` (and of ``cem.action_init="policy"``).
        transition: ``(obs, action) -> (next_obs, reward [..., 1], done [..., 1])`` in one
            call (e.g. a :class:`~boots_trl.planners.ModelEnvTransition`), replacing
            ``dynamics``, ``reward`` and ``done`` (pass ``None`` for them).
        seed: seed of the planner's own generator (see `set_seed`).
        **settings: fields of ``PlannerConfig`` overriding ``config``'s (``horizon=2``,
            ``cem=CEMConfig(...)`` or a dict of CEM fields); an unknown name raises
            ``TypeError`` listing the valid ones.

    The resolved settings (every ``"auto"`` made concrete) are in ``planner.config``; the
    planner's attributes of the same names (``horizon``, ``method``, ...) are copies of them.
    """

    def __init__(
        self,
        dynamics: Callable | None,
        reward: Callable | None,
        qvalue: Callable | Sequence[Callable],
        *,
        action_spec: TensorSpec,
        gamma: float = 0.99,
        config: PlannerConfig | None = None,
        done: Callable | None = None,
        policy: TensorDictModuleBase | None = None,
        transition: Callable | None = None,
        seed: int | None = None,
        observation_key: str = keys.OBSERVATION,
        action_key: str = keys.ACTION,
        next_observation_key: object = (keys.NEXT, keys.OBSERVATION),
        step_count_key: str = keys.STEP_COUNT,
        is_init_key: str = IS_INIT,
        planner_key: str = PLANNER,
        **settings: object,
    ) -> None:
        super().__init__()
        if not isinstance(action_spec, TensorSpec):
            raise TypeError(f"action_spec must be a TensorSpec, got {type(action_spec).__name__}")
        if config is not None and not isinstance(config, PlannerConfig):
            raise TypeError(f"config must be a PlannerConfig, got {type(config).__name__}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.gamma = float(gamma)
        settings = (config or PlannerConfig()).with_overrides(**settings)
        discrete = isinstance(action_spec, (Categorical, OneHot))
        self._apply_settings(settings.resolve(discrete=discrete, has_policy=policy is not None))
        self._set_action_spec(action_spec)
        self.observation_key, self.action_key = observation_key, action_key
        self.next_observation_key, self.step_count_key = next_observation_key, step_count_key
        self._set_models(dynamics, reward, done, transition, qvalue, policy)
        self.is_init_key, self.planner_key = is_init_key, planner_key
        self.in_keys = [observation_key]
        self.out_keys = [action_key, (planner_key, "value")]
        self._seed = seed
        self._generators: dict[torch.device, torch.Generator] = {}
        self._mean: torch.Tensor | None = None
        self._std: torch.Tensor | None = None
        self._warned_no_episode_keys = False
        self._root_steps: torch.Tensor | None = None  # [M, 1, 1] during a call
        # record_plan=True keeps the executed candidate of each continuous call in last_plan
        # ([M, K, d], in the search space: the policy's noise for cem_noise), for diagnostics
        self.record_plan = False
        self.last_plan: torch.Tensor | None = None
        # name -> "every output so far was finite" during a call: a dict of fixed keys, so a
        # compiled rollout sees the same structure on every call (no recompiles)
        self._finite: dict[str, torch.Tensor] = {}

    # ---------------------------------------------------------------- construction helpers
    def _apply_settings(self, config: PlannerConfig) -> None:
        """Keep the resolved settings and copy them to attributes (read while planning)."""
        self.config = config
        for f in fields(config):
            setattr(self, f.name, getattr(config, f.name))
        self.discrete = config.method in DISCRETE_METHODS
        self.reward_weights, self.terminal_weight = objective_weights(
            config.horizon, self.gamma, config.objective
        )
        # device type -> the compiled `cem_iteration` (compile=True; built at first use)
        self._compiled_iteration: dict[str, CompiledOrEager] = {}

    def _set_action_spec(self, action_spec: TensorSpec) -> None:
        self.action_spec = action_spec
        if self.discrete:
            self.num_actions = int(action_spec.space.n)
        elif action_spec.ndim != 1:
            raise ValueError(
                f"continuous action_spec must be 1-D [d] (no batch dims), got shape "
                f"{tuple(action_spec.shape)}; see BootsPlanner.from_env"
            )
        else:
            self.action_dim = int(action_spec.shape[-1])

    def _set_models(self, dynamics, reward, done, transition, qvalue, policy) -> None:
        if transition is None:
            transition = CallableTransition(
                dynamics, reward, done, observation_key=self.observation_key,
                action_key=self.action_key, next_observation_key=self.next_observation_key,
            )  # fmt: skip
        elif not (dynamics is None and reward is None and done is None):
            raise TypeError("transition replaces dynamics, reward and done: pass None for them")
        if policy is not None and not hasattr(policy, "get_dist"):
            raise TypeError(
                f"policy must be a ProbabilisticActor (with get_dist), got {type(policy).__name__}"
            )
        self.transition, self.policy = transition, policy
        members = list(qvalue) if isinstance(qvalue, (list, tuple)) else [qvalue]
        if not members:
            raise ValueError("qvalue must be a Q module or a non-empty list of them")
        self.q_key = keys.ACTION_VALUE if self.discrete else keys.STATE_ACTION_VALUE
        for member in members:
            if _has_out_key(member, self.q_key) is False:
                raise KeyError(
                    f"qvalue module writes {list(member.out_keys)}, but the planner needs "
                    f"{self.q_key!r} for {'discrete' if self.discrete else 'continuous'} actions"
                )
        self.qvalue = members

    @classmethod
    def from_env(cls, env, dynamics: Callable, reward: Callable, qvalue, **kwargs) -> BootsPlanner:
        """Build with the env's action spec without batch dims (``full_action_spec_unbatched``)."""
        spec = env.full_action_spec_unbatched[kwargs.get("action_key", keys.ACTION)]
        return cls(dynamics, reward, qvalue, action_spec=spec, **kwargs)

    @classmethod
    def from_model_env(
        cls,
        model_env: ModelBasedEnvBase,
        qvalue: Callable | Sequence[Callable],
        policy: TensorDictModuleBase | None = None,
        *,
        reward_key: NestedKey | None = None,
        done_key: NestedKey | None = None,
        **planner_kwargs,
    ) -> BootsPlanner:
        """Plan through a TorchRL model env: its world model gives next obs, reward and done.

        One imagined step is one ``model_env._step`` on a ``[M, N]`` tensordict (see
        :class:`~boots_trl.planners.ModelEnvTransition` for the keys read); the action spec is
        ``model_env.full_action_spec_unbatched``. ``planner_kwargs`` are the constructor's
        (``config``, ``gamma``, ``seed``, or ``PlannerConfig`` fields such as ``horizon``).
        The planner is a policy for the real env: ``real_env.rollout(n, planner)``.
        """
        if not isinstance(model_env, ModelBasedEnvBase):
            raise TypeError(
                f"model_env must be a torchrl.envs.ModelBasedEnvBase (e.g. "
                f"boots_trl.envs.LearnedModelEnv), got {type(model_env).__name__}; for a real "
                "env with a separate model use BootsPlanner.from_env(env, dynamics, reward, ...)"
            )
        owned = {"dynamics", "reward", "done", "transition", "action_spec"}
        taken = sorted(owned & set(planner_kwargs))
        if taken:
            raise TypeError(
                f"from_model_env takes dynamics, reward, done and the action spec from the "
                f"model env; do not pass {taken}"
            )
        action_key = planner_kwargs.get("action_key", keys.ACTION)
        transition = ModelEnvTransition(
            model_env,
            observation_key=planner_kwargs.get("observation_key", keys.OBSERVATION),
            action_key=action_key,
            reward_key=reward_key,
            done_key=done_key,
        )
        spec = model_env.full_action_spec_unbatched[action_key]
        return cls(
            None,
            None,
            qvalue,
            action_spec=spec,
            policy=policy,
            transition=transition,
            **planner_kwargs,
        )

    # ---------------------------------------------------------------- state and seeding
    def set_seed(self, seed: int) -> int:
        """Seed the planner's own generators (one per device); returns ``seed``."""
        self._seed = int(seed)
        self._generators.clear()
        return self._seed

    def reset(self) -> None:
        """Forget the CEM warm start of every batch element (automatic at episode starts)."""
        self._mean = self._std = None

    def _generator(self, device: torch.device) -> torch.Generator:
        if device not in self._generators:
            generator = torch.Generator(device=device)
            if self._seed is None:
                generator.seed()
            else:
                generator.manual_seed(self._seed)
            self._generators[device] = generator
        return self._generators[device]

    # ---------------------------------------------------------------- model wrappers
    def _format_action(self, action: torch.Tensor) -> torch.Tensor:
        """Discrete index ``[*S]`` -> the spec's layout (scalar, ``[..., 1]`` or one-hot)."""
        if not self.discrete:
            return action
        if isinstance(self.action_spec, OneHot):
            one_hot = torch.nn.functional.one_hot(action, self.num_actions)
            return one_hot.to(self.action_spec.dtype)
        return action.unsqueeze(-1) if self.action_spec.ndim == 1 else action

    def _check(self, name: str, value: torch.Tensor) -> None:
        if self.nonfinite == "raise":
            self._finite[name] = self._finite.get(name, True) & torch.isfinite(value).all()

    def _as_column(self, value: torch.Tensor, shape: torch.Size, name: str) -> torch.Tensor:
        if value.shape == shape:
            return value.unsqueeze(-1)
        if value.shape != (*shape, 1):
            raise ValueError(f"{name} must have shape {(*shape, 1)}, got {tuple(value.shape)}")
        return value

    def _step(self, obs: torch.Tensor, action: torch.Tensor, depth: int):
        """One imagined transition for ``obs [M, F, D]``; see `functional` (step_fn)."""
        next_obs, reward, done = self.transition(obs, self._format_action(action))
        check_next_observation(next_obs, obs)  # any transition (a shape compare, static)
        reward = self._as_column(reward, obs.shape[:-1], "reward")
        if done is None:
            done = torch.zeros_like(reward, dtype=torch.bool)
        else:
            done = self._as_column(done, obs.shape[:-1], "done").bool()
        if self.max_episode_steps is not None:
            done = done | (self._root_steps + depth + 1 >= self.max_episode_steps)
        self._check("dynamics", next_obs)
        self._check("reward", reward)
        return next_obs, reward.to(obs.dtype), done

    def _q(self, obs: torch.Tensor, action: torch.Tensor | None, depth: int) -> torch.Tensor:
        """Ensemble-reduced Q: ``[M, F, A]`` (discrete) or ``[M, F, 1]`` (continuous)."""
        inputs = {self.observation_key: obs}
        if action is not None:
            inputs[self.action_key] = action
        values = []
        for member in self.qvalue:
            if isinstance(member, TensorDictModuleBase):
                if self._root_steps is not None:
                    steps = (self._root_steps + depth).expand(*obs.shape[:-1], 1)
                    inputs[self.step_count_key] = steps
                value = call_module(member, inputs, self.q_key, "qvalue")
            else:
                value = member(*inputs.values())
            if value.ndim == obs.ndim + 1:  # leading ensemble dim
                value = reduce_ensemble(value, 0, self.ensemble_reduction)
            values.append(value)
        value = values[0]
        if len(values) > 1:
            value = reduce_ensemble(torch.stack(values), 0, self.ensemble_reduction)
        width = self.num_actions if self.discrete else 1
        if not self.discrete and value.shape == obs.shape[:-1]:
            value = value.unsqueeze(-1)
        if value.shape != (*obs.shape[:-1], width):
            raise ValueError(
                f"qvalue returned shape {tuple(value.shape)}, expected {(*obs.shape[:-1], width)}"
            )
        self._check("qvalue", value)
        return value.to(obs.dtype)

    def _policy_action(self, obs: torch.Tensor, noise: torch.Tensor, depth: int) -> torch.Tensor:
        if obs.ndim >= 3 and obs.stride(-2) == 0:
            # the root state expanded over candidates: evaluate the policy once per root and
            # broadcast loc/scale over the candidates' noise (same result, 1/N of the work)
            obs = obs[..., :1, :]
        td = TensorDict({self.observation_key: obs}, batch_size=obs.shape[:-1])
        action = reparametrise(self.policy.get_dist(td), noise)
        if action.shape[-1] != self.action_dim:
            raise ValueError(
                f"policy produced actions of size {action.shape[-1]}, action_spec has "
                f"{self.action_dim}"
            )
        return self._project(action)

    def _policy_plan(self, obs: torch.Tensor, width: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, std) [M, width, d]`` for ``cem_action`` with ``action_init="policy"``: the
        policy's noise-free actions along its own imagined rollout from ``obs [M, D]``, and
        ``init_std`` times the policy's action spread there (``|d a / d xi|`` of its
        reparametrisation at ``xi = 0``): cem_noise's first search distribution, open loop."""
        eps = 1e-3
        # xi = 0, +eps, -eps in one policy call per depth (loc/scale broadcast over the rows)
        noise = (
            obs.new_tensor([0.0, eps, -eps]).view(1, 3, 1).expand(obs.shape[0], 3, self.action_dim)
        )
        state = obs.unsqueeze(1)
        means, stds = [], []
        for depth in range(width):
            action = self._policy_action(state.expand(-1, 3, -1), noise, depth)
            means.append(action[:, :1])
            stds.append(self.cem.init_std * (action[:, 1:2] - action[:, 2:]).abs() / (2 * eps))
            if depth < self.horizon:
                state = self._step(state, means[-1], depth)[0]
        return torch.cat(means, 1), torch.cat(stds, 1)

    def _project_sample(self, obs: torch.Tensor, sample: torch.Tensor, depth: int) -> torch.Tensor:
        return self._project(sample)

    def _project(self, action: torch.Tensor) -> torch.Tensor:
        if isinstance(self.action_spec, Bounded):
            low = self.action_spec.space.low.to(action)
            high = self.action_spec.space.high.to(action)
            action = torch.maximum(torch.minimum(action, high), low)
        return action

    # ---------------------------------------------------------------- planning
    def _episode_starts(self, td: TensorDictBase, num_roots: int) -> torch.Tensor | None:
        """Bool ``[M]``: roots that begin an episode (``is_init``, else ``step_count == 0``).

        ``None`` when the input has neither key (episode starts are then invisible).
        """
        if self.is_init_key in td.keys():
            return td.get(self.is_init_key).reshape(num_roots).bool()
        if self.step_count_key in td.keys():
            return td.get(self.step_count_key).reshape(num_roots) == 0
        return None

    def _warm_start(self, td: TensorDictBase, num_roots: int, width: int, like: torch.Tensor):
        """CEM ``(mean, std) [M, K, d]``: the shifted warm start, reset where episodes begin."""
        shape = (num_roots, width, self.action_dim)
        init_mean, init_std = self._init_distribution(like)
        fresh = self._mean is None or self._mean.shape != shape or self._mean.device != like.device
        fresh = fresh or not self.cem.warm_start
        if fresh:
            return init_mean.expand(shape).clone(), init_std.expand(shape).clone()
        reset = self._episode_starts(td, num_roots)
        mean, std = self._mean.to(like.dtype), self._std.to(like.dtype)
        if reset is None:
            if not self._warned_no_episode_keys:
                self._warned_no_episode_keys = True
                warnings.warn(
                    f"BootsPlanner: the input has neither {self.is_init_key!r} nor "
                    f"{self.step_count_key!r}, so episode starts are invisible and the CEM warm "
                    "start carries over from the previous call; add torchrl.envs.InitTracker() "
                    "(or StepCounter()) to the env, or call planner.reset() between episodes",
                    UserWarning,
                    stacklevel=4,
                )
            return mean, std
        reset = reset[:, None, None]
        mean = torch.where(reset, init_mean.expand(shape), mean)
        std = torch.where(reset, init_std.expand(shape), std)
        return mean, std

    def _init_distribution(self, like: torch.Tensor):
        """``(mean, std) [d]``: N(0, init_std) in noise space, the box's centre in action space."""
        zeros = like.new_zeros(self.action_dim)
        if self.method != "cem_action" or not isinstance(self.action_spec, Bounded):
            return zeros, zeros + self.cem.init_std
        low = self.action_spec.space.low.to(like)
        high = self.action_spec.space.high.to(like)
        return (low + high) / 2, self.cem.init_std * (high - low) / 2

    def _noise(self, like: torch.Tensor, num: int) -> torch.Tensor:
        """One CEM iteration's standard normal noise ``[M, num, K, d]``."""
        shape = (like.shape[0], num, *like.shape[1:])
        generator = self._generator(like.device)
        return torch.randn(shape, generator=generator, device=like.device, dtype=like.dtype)

    def _plan_discrete(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``obs [M, D]`` -> ``(action index [M], value [M])``."""
        num_roots, obs_dim = obs.shape
        k, weights = self.horizon, (self.reward_weights, self.terminal_weight)
        if self.max_episode_steps is not None and self.objective == "paper":
            # Steps past the time limit count zero, so the tree need not go deeper than the
            # most remaining steps: same values, A^(k - k') times less work (one host sync).
            remaining = self.max_episode_steps - int(self._root_steps.min())
            k = max(0, min(k, remaining))
            weights = objective_weights(k, self.gamma, self.objective)
        args = (self._step, lambda s, h: self._q(s, None, h), self.num_actions, k)
        if self.method == "exhaustive":
            need = exhaustive_bytes(num_roots, self.num_actions, k, obs_dim, obs.element_size())
            if need > self.max_memory_bytes:
                raise ValueError(
                    f"exhaustive search over {self.num_actions}^{k} = "
                    f"{self.num_actions**k} sequences for {num_roots} states needs "
                    f"~{need / 2**30:.2f} GiB > max_memory_bytes={self.max_memory_bytes}; use "
                    "method='beam' with a beam_width, a smaller horizon, fewer states per "
                    "call, or raise max_memory_bytes"
                )
            values = exhaustive_search(obs, *args, *weights, self.terminal_action)
        else:
            values = beam_search(obs, *args, *weights, self.beam_width, self.terminal_action)
        values = self._mask(values)
        value, index = values.max(-1)
        return index, value

    def _plan_continuous(self, td: TensorDictBase, obs: torch.Tensor):
        """``obs [M, D]`` -> ``(action [M, d], value [M])`` by CEM / random shooting."""
        cem = self.cem
        num_roots = obs.shape[0]
        act_fn = self._policy_action if self.method == "cem_noise" else self._project_sample
        width = self.horizon + (1 if self.terminal_action == "optimise" else 0)
        if cem.action_init == "policy":  # a fresh start every call: no warm start to keep
            mean, std = self._policy_plan(obs, width)
        else:
            mean, std = self._warm_start(td, num_roots, width, obs)
        iterate = self._iteration_fn(obs.device)
        score_fn = partial(self._score_candidates, act_fn)
        kept = None
        for _ in range(cem.num_iterations):
            num_new = cem.num_candidates - (0 if kept is None else cem.keep_elites)
            roots = obs.unsqueeze(1).expand(num_roots, num_new * self.model_members, -1)
            last = (mean, std, self._noise(mean, num_new), kept)
            scores, first, mean, std, kept = iterate(
                roots, last[2], mean, std, score_fn,
                cem.num_elites, cem.smoothing, kept, cem.keep_elites,
            )  # fmt: skip
        value, best = scores.max(-1)
        action = first[torch.arange(num_roots, device=obs.device), best]
        if self.record_plan:  # the executed candidate, as cem_iteration built the population
            samples = last[0].unsqueeze(1) + last[1].unsqueeze(1) * last[2]
            if last[3] is not None:
                samples = torch.cat([last[3][0], samples], 1)
            self.last_plan = samples[torch.arange(num_roots, device=obs.device), best]
        if cem.warm_start and cem.action_init != "policy":
            self._mean, self._std = shift_warm_start(
                mean, std, *self._init_distribution(obs), reset_std=cem.warm_start_std == "reset"
            )
        return action, value

    def _iteration_fn(self, device: torch.device) -> Callable:
        """`functional.cem_iteration`, compiled for ``device`` when ``config.compile``."""
        if not self.config.compile:
            return cem_iteration
        if device.type not in self._compiled_iteration:
            self._compiled_iteration[device.type] = CompiledOrEager(
                cem_iteration,
                "BootsPlanner(compile=True)",
                "compile=False",
                recompile_limit=ITERATION_GRAPHS,
                dynamic=False,
                options=inference_options(device),
            )
        return self._compiled_iteration[device.type]

    def _score_candidates(self, act_fn: Callable, roots: torch.Tensor, samples: torch.Tensor):
        """`equ:boots-q` of each candidate: ``(scores [M, N], first_action [M, N, d])``, each
        scored over its ``model_members`` rollouts, non-finite totals masked to ``-inf``."""
        members = self.model_members
        returns, first = shooting_returns(
            roots,
            samples.repeat_interleave(members, 1) if members > 1 else samples,
            act_fn,
            self._step,
            self._q,
            self.horizon,
            self.reward_weights,
            self.terminal_weight,
            self.terminal_action,
        )
        if members > 1:  # candidate n's member rollouts are rows n E .. n E + E - 1
            returns = reduce_member_returns(returns, members, self.member_reduction)
            first = first[:, ::members]
        return self._mask(returns.squeeze(-1)), first

    @torch.no_grad()
    def score_candidates(self, observation: torch.Tensor, samples: torch.Tensor) -> torch.Tensor:
        """`equ:boots-q` of given candidates, as the planner scores its own: ``observation
        [M, D]`` (episode step 0), ``samples [M, N, K, d]`` in the search space (the policy's
        noise for ``cem_noise``: zeros are the policy's own actions; actions for
        ``cem_action``) -> ``[M, N]`` (continuous planners)."""
        if self.discrete:
            raise ValueError("score_candidates scores continuous candidates (CEM planners)")
        act_fn = self._policy_action if self.method == "cem_noise" else self._project_sample
        roots = observation.unsqueeze(1).expand(-1, samples.shape[1] * self.model_members, -1)
        self._root_steps = observation.new_zeros(observation.shape[0], 1, 1, dtype=torch.long)
        try:
            scores, _ = self._score_candidates(act_fn, roots, samples)
        finally:
            self._root_steps = None
        return scores

    def _mask(self, values: torch.Tensor) -> torch.Tensor:
        """Non-finite candidate totals become ``-inf`` so they never win."""
        return torch.where(torch.isfinite(values), values, values.new_tensor(float("-inf")))

    def _raise_nonfinite(self, value: torch.Tensor) -> None:
        """The one host sync of a call: report non-finite outputs or all-masked roots."""
        flags = [flag.to(value.device) for flag in self._finite.values()]
        checks = torch.stack([*flags, torch.isfinite(value).all()]).tolist()
        for name, ok in zip(self._finite, checks, strict=False):
            if not ok and name == "observation":
                raise ValueError(
                    "the observation to plan from holds NaN/inf: check the env or the states "
                    "given (nothing was planned)"
                )
            if not ok:
                raise ValueError(
                    f"{name} produced non-finite values while planning; fix the model or "
                    "pass nonfinite='mask' to drop such candidates"
                )
        if not checks[-1]:
            raise ValueError(
                "every candidate of some root state has a non-finite return (dynamics, "
                "reward or qvalue produced NaN/inf everywhere)"
            )

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Read ``observation [*B, D]``, write ``action [*B, *A]`` and ``(boots, value)``."""
        if self.observation_key not in tensordict.keys(include_nested=True):
            present = sorted(map(str, tensordict.keys(include_nested=True, leaves_only=True)))
            raise KeyError(f"BootsPlanner needs {self.observation_key!r}; keys present: {present}")
        obs = tensordict.get(self.observation_key)
        batch = obs.shape[:-1]
        obs = obs.reshape(-1, obs.shape[-1])
        num_roots = obs.shape[0]
        self._root_steps = None
        if self.step_count_key in tensordict.keys():
            steps = tensordict.get(self.step_count_key).reshape(num_roots, 1, 1)
            self._root_steps = steps.to(torch.long)
        elif self.max_episode_steps is not None:
            raise KeyError(
                f"max_episode_steps needs {self.step_count_key!r} in the input (add a "
                "StepCounter transform)"
            )
        self._finite = {  # separate tensors, not one aliased (a compiled rollout guards on it)
            name: torch.ones((), dtype=torch.bool, device=obs.device) for name in CHECKED_OUTPUTS
        }
        self._check("observation", obs)
        autocast = self.config.autocast
        # autocast=None leaves the caller's autocast state as it is (on or off)
        precision = (
            torch.autocast(obs.device.type, dtype=getattr(torch, autocast))
            if autocast
            else contextlib.nullcontext()
        )
        with precision:
            if self.discrete:
                index, value = self._plan_discrete(obs)
                action = self._format_action(index.reshape(batch))
            else:
                if self._seed is not None:
                    starts = self._episode_starts(tensordict, num_roots)
                    if starts is not None and bool(starts.all()):
                        self._generators.clear()  # a new episode everywhere: re-seed (class doc)
                action, value = self._plan_continuous(tensordict, obs)
                action = action.reshape(*batch, self.action_dim).to(self.action_spec.dtype)
        value = value.to(obs.dtype)  # bf16 leaves back to the observation's precision
        self._raise_nonfinite(value)
        self._root_steps, self._finite = None, {}
        tensordict.set(self.action_key, action)
        tensordict.set((self.planner_key, "value"), value.reshape(*batch, 1))
        return tensordict
