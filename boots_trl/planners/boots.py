"""`BootsPlanner`: the BOOTS policy of `alg:boots` as a TensorDict module.

It reads the observation (any batch shape), plans with `equ:boots-q` and writes the action.
Discrete actions: `functional.exhaustive_search` / `beam_search`; continuous: `CEMSearch`
(cem.py), which knows nothing of the model. Both roll candidates out through one
`RolloutModel` (rollout.py: the transition, the reduced Q, the policy); the maths lives in
`functional`. This module moves keys, checks inputs and seeds.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from functools import partial

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded, Categorical, OneHot, TensorSpec
from torchrl.envs import EnvBase
from torchrl.envs.model_based import ModelBasedEnvBase

from boots_trl import keys
from boots_trl.keys import require_key
from boots_trl.planners.cem import CEMSearch
from boots_trl.planners.config import IS_INIT, PLANNER, PlannerConfig
from boots_trl.planners.functional import (
    beam_search,
    exhaustive_bytes,
    exhaustive_search,
    objective_weights,
    reduce_member_returns,
    shooting_returns,
)
from boots_trl.planners.rollout import RolloutModel
from boots_trl.planners.transition import CallableTransition, ModelEnvTransition

# what the constructor took before it took one transition (from_env builds it from them)
MOVED_ARGUMENTS = frozenset({"dynamics", "reward", "done"})


def _check_transition(transition: object) -> None:
    """A transition is a callable ``(obs, action) -> (next_obs, reward, done)``, not an env."""
    if isinstance(transition, EnvBase):
        raise TypeError(
            f"transition is a TorchRL env ({type(transition).__name__}); to plan through a "
            "model env use BootsPlanner.from_model_env(model_env, qvalue, ...)"
        )
    if not callable(transition):
        raise TypeError(
            "transition must be a callable (obs, action) -> (next_obs, reward, done), got "
            f"{type(transition).__name__}; BootsPlanner.from_env(env, dynamics, reward, qvalue) "
            "builds one"
        )


class BootsPlanner(TensorDictModuleBase):
    """BOOTS (`alg:boots`): act by maximising `equ:boots-q` with a model and a Q function.

    ``pi(s) = argmax_{a_0} max_{a_1..a_k} sum_{h<k} gamma^h r(s_h, a_h) + gamma^k Q(s_k, a_k)``
    (done-masked; ``objective="authors"`` gives the authors' coded variant). ``horizon=0``
    is the greedy policy of ``Q``.

    The planner plans through one transition ``(obs, action) -> (next_obs, reward, done)``
    (`transition.py`). Two ways to build one for an env: :meth:`from_env` (a dynamics model,
    a reward and an optional done function, with the env's action spec) and
    :meth:`from_model_env` (plan through any TorchRL ``ModelBasedEnvBase``, whose world model
    gives next state, reward and done, as TorchRL's ``CEMPlanner(env)`` does); or
    ``BootsPlanner(transition, qvalue, action_spec=...)`` with any transition, e.g.
    :class:`~boots_trl.planners.CallableTransition`.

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
        transition: ``(obs [*S, D], action [*S, *A]) -> (next_obs, reward [*S, 1],
            done [*S, 1] or None)`` over any batch ``S`` of imagined states (a
            :class:`~boots_trl.planners.CallableTransition` or
            :class:`~boots_trl.planners.ModelEnvTransition`).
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
        policy: optional `ProbabilisticActor` (continuous): the sampling prior of
            ``"cem_noise"`` (and of ``cem.action_init="policy"``).
        seed: seed of the planner's own generator (see `set_seed`).
        **settings: fields of ``PlannerConfig`` overriding ``config``'s (``horizon=2``,
            ``cem=CEMConfig(...)`` or a dict of CEM fields); an unknown name raises
            ``TypeError`` listing the valid ones.

    The resolved settings (every ``"auto"`` made concrete) are in ``planner.config``, the
    one place the planner reads them from.
    """

    def __init__(
        self,
        transition: Callable,
        qvalue: Callable | Sequence[Callable],
        *,
        action_spec: TensorSpec,
        gamma: float = 0.99,
        config: PlannerConfig | None = None,
        policy: TensorDictModuleBase | None = None,
        seed: int | None = None,
        observation_key: str = keys.OBSERVATION,
        action_key: str = keys.ACTION,
        step_count_key: str = keys.STEP_COUNT,
        is_init_key: str = IS_INIT,
        planner_key: str = PLANNER,
        **settings: object,
    ) -> None:
        super().__init__()
        moved = sorted(MOVED_ARGUMENTS & set(settings))
        if moved:
            raise TypeError(
                f"BootsPlanner takes one transition, not {moved}: build it with "
                "BootsPlanner.from_env(env, dynamics, reward, qvalue, done=...) or "
                "BootsPlanner.from_model_env(model_env, qvalue), or pass "
                "transition=CallableTransition(dynamics, reward, done)"
            )
        _check_transition(transition)
        if not isinstance(action_spec, TensorSpec):
            raise TypeError(f"action_spec must be a TensorSpec, got {type(action_spec).__name__}")
        if config is not None and not isinstance(config, PlannerConfig):
            raise TypeError(f"config must be a PlannerConfig, got {type(config).__name__}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.gamma = float(gamma)
        discrete = isinstance(action_spec, (Categorical, OneHot))
        config = (config or PlannerConfig()).with_overrides(**settings)
        self.config = config.resolve(discrete=discrete, has_policy=policy is not None)
        self.discrete = discrete
        self.reward_weights, self.terminal_weight = objective_weights(
            self.config.horizon, self.gamma, self.config.objective
        )
        self.action_spec = action_spec
        if not discrete and action_spec.ndim != 1:
            raise ValueError(
                f"continuous action_spec must be 1-D [d] (no batch dims), got shape "
                f"{tuple(action_spec.shape)}; see BootsPlanner.from_env"
            )
        self.observation_key, self.action_key = observation_key, action_key
        self.step_count_key = step_count_key
        self.is_init_key, self.planner_key = is_init_key, planner_key
        self.in_keys = [observation_key]
        self.out_keys = [action_key, (planner_key, "value")]
        self.model = RolloutModel(
            transition, qvalue, policy, action_spec=action_spec, discrete=discrete,
            config=self.config, observation_key=observation_key, action_key=action_key,
            step_count_key=step_count_key,
        )  # fmt: skip
        self.transition, self.policy, self.qvalue = transition, policy, self.model.qvalue
        self.num_actions, self.action_dim = self.model.num_actions, self.model.action_dim
        self.search = None if discrete else self._cem_search()
        self._seed = seed
        self._generators: dict[torch.device, torch.Generator] = {}
        # record_plan=True keeps the executed candidate of each continuous call in last_plan
        # ([M, K, d], in the search space: the policy's noise for cem_noise), for diagnostics
        self.record_plan = False
        self.last_plan: torch.Tensor | None = None

    def _cem_search(self) -> CEMSearch:
        config = self.config
        width = config.horizon + (1 if config.terminal_action == "optimise" else 0)
        box = None
        if config.method == "cem_action" and isinstance(self.action_spec, Bounded):
            box = (self.action_spec.space.low, self.action_spec.space.high)
        return CEMSearch(self.config, width=width, action_dim=self.action_dim, box=box)

    @classmethod
    def from_env(
        cls,
        env: EnvBase,
        dynamics: Callable,
        reward: Callable,
        qvalue: Callable | Sequence[Callable],
        *,
        done: Callable | None = None,
        next_observation_key: NestedKey = (keys.NEXT, keys.OBSERVATION),
        **planner_kwargs,
    ) -> BootsPlanner:
        """Plan through ``dynamics``, ``reward`` and ``done`` (a
        :class:`~boots_trl.planners.CallableTransition`) with the env's action spec without
        batch dims (``full_action_spec_unbatched``).

        ``dynamics``: ``(obs, action) -> next_obs`` batched callable, a
        :class:`~boots_trl.models.WorldModel` (called through ``next_observation``), or a
        TensorDict module reading ``observation_key``/``action_key`` and writing
        ``next_observation_key``; ``reward``: ``(obs, action, next_obs) -> [..., 1]``;
        ``done``: optional ``(obs, action, next_obs) -> bool [..., 1]``. ``planner_kwargs``
        are the constructor's (``config``, ``gamma``, ``policy``, ``seed``, keys, or
        ``PlannerConfig`` fields such as ``horizon``)."""
        observation_key = planner_kwargs.get("observation_key", keys.OBSERVATION)
        action_key = planner_kwargs.get("action_key", keys.ACTION)
        transition = CallableTransition(
            dynamics, reward, done, observation_key=observation_key, action_key=action_key,
            next_observation_key=next_observation_key,
        )  # fmt: skip
        spec = env.full_action_spec_unbatched[action_key]
        return cls(transition, qvalue, action_spec=spec, **planner_kwargs)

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
        return cls(transition, qvalue, action_spec=spec, policy=policy, **planner_kwargs)

    # ---------------------------------------------------------------- seeding and episodes
    def set_seed(self, seed: int) -> int:
        """Seed the planner's own generators (one per device); returns ``seed``."""
        self._seed = int(seed)
        self._generators.clear()
        return self._seed

    def reset(self) -> None:
        """Forget the CEM warm start of every batch element (automatic at episode starts)."""
        if self.search is not None:
            self.search.reset()

    def _generator(self, device: torch.device) -> torch.Generator:
        if device not in self._generators:
            generator = torch.Generator(device=device)
            if self._seed is None:
                generator.seed()
            else:
                generator.manual_seed(self._seed)
            self._generators[device] = generator
        return self._generators[device]

    def _episode_starts(self, td: TensorDictBase, num_roots: int) -> torch.Tensor | None:
        """Bool ``[M]``: roots that begin an episode (``is_init``, else ``step_count == 0``).

        ``None`` when the input has neither key (episode starts are then invisible).
        """
        if self.is_init_key in td.keys():
            return td.get(self.is_init_key).reshape(num_roots).bool()
        if self.step_count_key in td.keys():
            return td.get(self.step_count_key).reshape(num_roots) == 0
        return None

    # ---------------------------------------------------------------- planning
    def _plan_discrete(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``obs [M, D]`` -> ``(action index [M], value [M])``."""
        config = self.config
        num_roots, obs_dim = obs.shape
        k, weights = config.horizon, (self.reward_weights, self.terminal_weight)
        if config.max_episode_steps is not None and config.objective == "paper":
            # Steps past the time limit count zero, so the tree need not go deeper than the
            # most remaining steps: same values, A^(k - k') times less work (one host sync).
            remaining = config.max_episode_steps - int(self.model.root_steps.min())
            k = max(0, min(k, remaining))
            weights = objective_weights(k, self.gamma, config.objective)
        args = (self.model.step, lambda s, h: self.model.q(s, None, h), self.num_actions, k)
        if config.method == "exhaustive":
            need = exhaustive_bytes(num_roots, self.num_actions, k, obs_dim, obs.element_size())
            if need > config.max_memory_bytes:
                raise ValueError(
                    f"exhaustive search over {self.num_actions}^{k} = "
                    f"{self.num_actions**k} sequences for {num_roots} states needs "
                    f"~{need / 2**30:.2f} GiB > max_memory_bytes={config.max_memory_bytes}; "
                    "use method='beam' with a beam_width, a smaller horizon, fewer states per "
                    "call, or raise max_memory_bytes"
                )
            values = exhaustive_search(obs, *args, *weights, config.terminal_action)
        else:
            values = beam_search(obs, *args, *weights, config.beam_width, config.terminal_action)
        value, index = _mask(values).max(-1)
        return index, value

    def _act_fn(self) -> Callable:
        """A candidate's action at each depth: the policy's for its noise, or the clipped sample."""
        if self.config.method == "cem_noise":
            return self.model.policy_action
        return self.model.clipped_action

    def _plan_continuous(self, td: TensorDictBase, obs: torch.Tensor):
        """``obs [M, D]`` -> ``(action [M, d], value [M])`` by CEM."""
        start, config = None, self.config
        if config.cem.action_init == "policy":  # a fresh start every call: no warm start
            start = self.model.policy_plan(
                obs, self.search.width, config.horizon, config.cem.init_std
            )
        action, value, executed = self.search.search(
            obs, partial(self._score_candidates, self._act_fn()), self._generator(obs.device),
            self._episode_starts(td, obs.shape[0]), start, record=self.record_plan,
        )  # fmt: skip
        if self.record_plan:
            self.last_plan = executed
        return action, value

    def _score_candidates(self, act_fn: Callable, roots: torch.Tensor, samples: torch.Tensor):
        """`equ:boots-q` of each candidate: ``(scores [M, N], first_action [M, N, d])``, each
        scored over its ``model_members`` rollouts, non-finite totals masked to ``-inf``."""
        config = self.config
        members = config.model_members
        returns, first = shooting_returns(
            roots,
            samples.repeat_interleave(members, 1) if members > 1 else samples,
            act_fn,
            self.model.step,
            self.model.q,
            config.horizon,
            self.reward_weights,
            self.terminal_weight,
            config.terminal_action,
        )
        if members > 1:  # candidate n's member rollouts are rows n E .. n E + E - 1
            returns = reduce_member_returns(returns, members, config.member_reduction)
            first = first[:, ::members]
        return _mask(returns.squeeze(-1)), first

    @torch.no_grad()
    def score_candidates(self, observation: torch.Tensor, samples: torch.Tensor) -> torch.Tensor:
        """`equ:boots-q` of given candidates, as the planner scores its own: ``observation
        [M, D]`` (episode step 0), ``samples [M, N, K, d]`` in the search space (the policy's
        noise for ``cem_noise``: zeros are the policy's own actions; actions for
        ``cem_action``) -> ``[M, N]`` (continuous planners)."""
        if self.discrete:
            raise ValueError("score_candidates scores continuous candidates (CEM planners)")
        members = self.config.model_members
        roots = observation.unsqueeze(1).expand(-1, samples.shape[1] * members, -1)
        steps = observation.new_zeros(observation.shape[0], 1, 1).long()
        with self.model.planning(observation, steps):
            scores, _ = self._score_candidates(self._act_fn(), roots, samples)
        return scores

    def _root_steps(self, tensordict: TensorDictBase, num_roots: int) -> torch.Tensor | None:
        """The roots' ``step_count`` as ``[M, 1, 1]`` (``None`` without the key)."""
        if self.step_count_key in tensordict.keys():
            steps = tensordict.get(self.step_count_key).reshape(num_roots, 1, 1)
            return steps.to(torch.long)
        if self.config.max_episode_steps is not None:
            raise KeyError(
                f"max_episode_steps needs {self.step_count_key!r} in the input (add a "
                "StepCounter transform)"
            )
        return None

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Read ``observation [*B, D]``, write ``action [*B, *A]`` and ``(boots, value)``."""
        obs = require_key(tensordict, self.observation_key, "BootsPlanner's input")
        batch = obs.shape[:-1]
        obs = obs.reshape(-1, obs.shape[-1])
        autocast = self.config.autocast  # None leaves the caller's autocast state as it is
        precision = (
            torch.autocast(obs.device.type, dtype=getattr(torch, autocast))
            if autocast
            else contextlib.nullcontext()
        )
        with self.model.planning(obs, self._root_steps(tensordict, obs.shape[0])):
            with precision:
                if self.discrete:
                    index, value = self._plan_discrete(obs)
                    action = self.model.format_action(index.reshape(batch))
                else:
                    if self._seed is not None:
                        starts = self._episode_starts(tensordict, obs.shape[0])
                        if starts is not None and bool(starts.all()):
                            self._generators.clear()  # a new episode everywhere: re-seed
                    action, value = self._plan_continuous(tensordict, obs)
                    action = action.reshape(*batch, self.action_dim).to(self.action_spec.dtype)
            value = value.to(obs.dtype)  # bf16 leaves back to the observation's precision
            self.model.raise_nonfinite(value)
        tensordict.set(self.action_key, action)
        tensordict.set((self.planner_key, "value"), value.reshape(*batch, 1))
        return tensordict


def _mask(values: torch.Tensor) -> torch.Tensor:
    """Non-finite candidate totals become ``-inf`` so they never win."""
    return torch.where(torch.isfinite(values), values, values.new_tensor(float("-inf")))
