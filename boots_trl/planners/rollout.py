"""`RolloutModel`: what the planner rolls a candidate out through, every output checked.

One imagined step (the transition, `transition.py`), the Q ensemble reduced to one value and
the policy's reparametrised action, in the shapes `functional`'s searches take (``step_fn``,
``q_fn``, ``act_fn``). Shapes are checked on every call; with ``nonfinite="raise"`` the
finiteness of each output is recorded as a tensor and reported once per planner call
(:meth:`raise_nonfinite`, the call's one host sync).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded, OneHot, TensorSpec

from boots_trl import keys
from boots_trl.planners.config import PlannerConfig
from boots_trl.planners.functional import reduce_ensemble, reparametrise
from boots_trl.planners.transition import call_module, check_next_observation

# what nonfinite="raise" checks, by name, in this order: the input first, then the outputs
CHECKED_OUTPUTS = ("observation", "dynamics", "reward", "qvalue")


def _has_out_key(module: object, key: object) -> bool | None:
    """Whether a TensorDict module declares ``key`` as an output (None when unknown)."""
    out_keys = getattr(module, "out_keys", None)
    if out_keys is None:
        return None
    return key in list(out_keys)


def _as_column(value: torch.Tensor, shape: torch.Size, name: str) -> torch.Tensor:
    """``value`` of shape ``shape`` or ``[*shape, 1]`` as ``[*shape, 1]``."""
    if value.shape == shape:
        return value.unsqueeze(-1)
    if value.shape != (*shape, 1):
        raise ValueError(f"{name} must have shape {(*shape, 1)}, got {tuple(value.shape)}")
    return value


class RolloutModel:
    """The transition, the Q members and the policy of one planner, as its searches call them.

    ``root_steps [M, 1, 1]`` (the roots' ``step_count``, or ``None``) is set for the length of
    a planner call by :meth:`planning`; a Q TensorDict module then also reads ``step_count``
    (root step + depth), and ``max_episode_steps`` ends imagined episodes at the time limit.
    """

    def __init__(
        self,
        transition: Callable,
        qvalue: Callable | Sequence[Callable],
        policy: TensorDictModuleBase | None,
        *,
        action_spec: TensorSpec,
        discrete: bool,
        config: PlannerConfig,
        observation_key: str,
        action_key: str,
        step_count_key: str,
    ) -> None:
        if policy is not None and not hasattr(policy, "get_dist"):
            raise TypeError(
                f"policy must be a ProbabilisticActor (with get_dist), got {type(policy).__name__}"
            )
        members = list(qvalue) if isinstance(qvalue, (list, tuple)) else [qvalue]
        if not members:
            raise ValueError("qvalue must be a Q module or a non-empty list of them")
        self.q_key = keys.ACTION_VALUE if discrete else keys.STATE_ACTION_VALUE
        for member in members:
            if _has_out_key(member, self.q_key) is False:
                raise KeyError(
                    f"qvalue module writes {list(member.out_keys)}, but the planner needs "
                    f"{self.q_key!r} for {'discrete' if discrete else 'continuous'} actions"
                )
        self.transition, self.qvalue, self.policy = transition, members, policy
        self.action_spec, self.discrete = action_spec, discrete
        self.num_actions = int(action_spec.space.n) if discrete else None
        self.action_dim = None if discrete else int(action_spec.shape[-1])
        self.ensemble_reduction = config.ensemble_reduction
        self.max_episode_steps = config.max_episode_steps
        self.check_finite = config.nonfinite == "raise"
        self.observation_key, self.action_key = observation_key, action_key
        self.step_count_key = step_count_key
        self.root_steps: torch.Tensor | None = None
        # name -> "every output so far was finite" during a call: a dict of fixed keys, so a
        # compiled rollout sees the same structure on every call (no recompiles)
        self.finite: dict[str, torch.Tensor] = {}

    @contextlib.contextmanager
    def planning(self, obs: torch.Tensor, root_steps: torch.Tensor | None) -> Iterator[None]:
        """One planner call from roots ``obs [M, D]`` at ``root_steps [M, 1, 1]``: the
        per-call state (the roots' step counts, the finiteness flags) is set on entry and
        cleared on exit, also when planning raises."""
        self.root_steps = root_steps
        self.finite = {  # separate tensors, not one aliased (a compiled rollout guards on it)
            name: torch.ones((), dtype=torch.bool, device=obs.device) for name in CHECKED_OUTPUTS
        }
        try:
            self.check("observation", obs)
            yield
        finally:
            self.root_steps, self.finite = None, {}

    def check(self, name: str, value: torch.Tensor) -> None:
        if self.check_finite:
            self.finite[name] = self.finite.get(name, True) & torch.isfinite(value).all()

    def raise_nonfinite(self, value: torch.Tensor) -> None:
        """The one host sync of a call: report non-finite outputs or all-masked roots."""
        flags = [flag.to(value.device) for flag in self.finite.values()]
        checks = torch.stack([*flags, torch.isfinite(value).all()]).tolist()
        for name, ok in zip(self.finite, checks, strict=False):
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

    def format_action(self, action: torch.Tensor) -> torch.Tensor:
        """Discrete index ``[*S]`` -> the spec's layout (scalar, ``[..., 1]`` or one-hot)."""
        if not self.discrete:
            return action
        if isinstance(self.action_spec, OneHot):
            one_hot = torch.nn.functional.one_hot(action, self.num_actions)
            return one_hot.to(self.action_spec.dtype)
        return action.unsqueeze(-1) if self.action_spec.ndim == 1 else action

    def project(self, action: torch.Tensor) -> torch.Tensor:
        """Clip a continuous action into a ``Bounded`` spec's box."""
        if isinstance(self.action_spec, Bounded):
            low = self.action_spec.space.low.to(action)
            high = self.action_spec.space.high.to(action)
            action = torch.maximum(torch.minimum(action, high), low)
        return action

    def step(self, obs: torch.Tensor, action: torch.Tensor, depth: int):
        """One imagined transition for ``obs [M, F, D]``; see `functional` (step_fn)."""
        next_obs, reward, done = self.transition(obs, self.format_action(action))
        check_next_observation(next_obs, obs)  # any transition (a shape compare, static)
        reward = _as_column(reward, obs.shape[:-1], "reward")
        if done is None:
            done = torch.zeros_like(reward, dtype=torch.bool)
        else:
            done = _as_column(done, obs.shape[:-1], "done").bool()
        if self.max_episode_steps is not None:
            done = done | (self.root_steps + depth + 1 >= self.max_episode_steps)
        self.check("dynamics", next_obs)
        self.check("reward", reward)
        return next_obs, reward.to(obs.dtype), done

    def q(self, obs: torch.Tensor, action: torch.Tensor | None, depth: int) -> torch.Tensor:
        """Ensemble-reduced Q: ``[M, F, A]`` (discrete, ``action=None``) or ``[M, F, 1]``."""
        inputs = {self.observation_key: obs}
        if action is not None:
            inputs[self.action_key] = action
        values = []
        for member in self.qvalue:
            if isinstance(member, TensorDictModuleBase):
                if self.root_steps is not None:
                    steps = (self.root_steps + depth).expand(*obs.shape[:-1], 1)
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
        self.check("qvalue", value)
        return value.to(obs.dtype)

    def policy_action(self, obs: torch.Tensor, noise: torch.Tensor, depth: int) -> torch.Tensor:
        """The policy's action at ``obs`` for standard-normal ``noise`` (`cem_noise`'s act_fn)."""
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
        return self.project(action)

    def clipped_action(self, obs: torch.Tensor, sample: torch.Tensor, depth: int) -> torch.Tensor:
        """A searched action, clipped into the box (`cem_action`'s act_fn)."""
        return self.project(sample)

    def policy_plan(
        self, obs: torch.Tensor, width: int, horizon: int, init_std: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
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
            action = self.policy_action(state.expand(-1, 3, -1), noise, depth)
            means.append(action[:, :1])
            stds.append(init_std * (action[:, 1:2] - action[:, 2:]).abs() / (2 * eps))
            if depth < horizon:
                state = self.step(state, means[-1], depth)[0]
        return torch.cat(means, 1), torch.cat(stds, 1)
