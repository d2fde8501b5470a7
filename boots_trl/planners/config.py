"""Settings of the BOOTS planner (`alg:boots`): the option names, CEM and the planner's own.

Both dataclasses are frozen and validated when built, so a planner never meets a setting it
has not checked. This module imports no planner code, so `boots.py` and the package
``__init__`` both import from it without a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

OBJECTIVES = ("paper", "authors")
REDUCTIONS = ("min", "mean", "max")


def objective_weights(k: int, gamma: float, objective: str = "paper") -> tuple[list[float], float]:
    """Weights of `equ:boots-q`: reward ``h`` gets ``w[h]``, the terminal ``Q`` gets ``w_k``.

    ``paper``: ``sum_{h<k} gamma^h r(s_h, a_h) + gamma^k Q(s_k, a_k)`` (the discounted form of
    `equ:boots-q` used in the proof in `app:bootstrap`), so ``w[h] = gamma^h``,
    ``w_k = gamma^k``. ``authors``: the objective as coded in the authors' planner,
    ``r_0 + ... + r_{k-2} + Q(s_k, a_{k-1})`` undiscounted (last reward dropped), so
    ``w[h] = 1`` for ``h < k - 1``, ``w[k-1] = 0`` and ``w_k = 1``; it needs ``k >= 1``.

    Returns:
        ``(reward_weights, terminal_weight)``: a list of ``k`` floats and a float.
    """
    if k < 0:
        raise ValueError(f"horizon k must be >= 0, got {k}")
    if objective == "paper":
        return [gamma**h for h in range(k)], gamma**k
    if objective == "authors":
        if k < 1:
            raise ValueError("objective='authors' takes Q(s_k, a_{k-1}) and needs horizon k >= 1")
        return [1.0] * (k - 1) + [0.0], 1.0
    raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")


DISCRETE_METHODS = ("exhaustive", "beam")
CONTINUOUS_METHODS = ("cem_noise", "cem_action", "random_shooting")
METHODS = ("auto", *DISCRETE_METHODS, *CONTINUOUS_METHODS)
TERMINAL_ACTIONS = ("optimise", "policy_mode", "previous")
DISCRETE_TERMINAL_ACTIONS = ("max", "previous")
NONFINITE = ("raise", "mask")
WARM_START_STD = ("reset", "carry")
EXECUTE = ("best", "mean")
ACTION_INIT = ("centre", "policy")
MEMBER_REDUCTIONS = ("mean", "min", "lcb")
AUTOCAST = (None, "bfloat16", "float16")
IS_INIT = "is_init"
PLANNER = "boots"


@dataclass
class CEMConfig:
    """Continuous optimiser settings: the authors' 500 / 5 / 50 / 0.5, and a warm start that
    shifts the mean but restarts the std (``warm_start_std="carry"``: the authors')."""

    num_candidates: int = 500
    num_iterations: int = 5
    num_elites: int = 50
    smoothing: float = 0.5
    init_std: float = 1.0
    warm_start: bool = True
    # across real steps: "reset" restarts the std at init_std (the shifted mean is kept);
    # "carry" keeps the collapsed std of the last call, as the authors' planner does, which
    # stalls a pendulum swing-up (docs/planner.md)
    warm_start_std: str = "reset"
    execute: str = "best"  # "best": step-0 action of the best last candidate; "mean": of mu
    # method="cem_action"'s initial mean: "centre" of the action box (then the warm start), or
    # "policy": every call, the policy's noise-free actions along its own imagined rollout,
    # the std init_std times its action spread there (cem_noise's first distribution, open loop)
    action_init: str = "centre"
    # iterations after the first carry the previous population's best keep_elites candidates,
    # with their scores, and roll out only num_candidates - keep_elites new ones (iCEM's
    # elite memory): the same population, fewer rollouts, and the executed candidate is the
    # best seen in any iteration; 0: the authors' CEM (every iteration fully resampled)
    keep_elites: int = 0

    def validate(self) -> None:
        """Raise ValueError on impossible settings."""
        if self.num_candidates < 1 or self.num_iterations < 1:
            raise ValueError(
                "num_candidates and num_iterations must be >= 1, got "
                f"{self.num_candidates} and {self.num_iterations}"
            )
        if not 1 <= self.num_elites <= self.num_candidates:
            raise ValueError(
                f"num_elites must be in [1, num_candidates={self.num_candidates}], "
                f"got {self.num_elites}"
            )
        if not 0 <= self.keep_elites <= min(self.num_elites, self.num_candidates - 1):
            raise ValueError(
                f"keep_elites must be in [0, min(num_elites, num_candidates - 1)] = "
                f"[0, {min(self.num_elites, self.num_candidates - 1)}], got {self.keep_elites}"
            )
        if not 0.0 <= self.smoothing < 1.0:
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing}")
        if self.execute not in EXECUTE:
            raise ValueError(f"execute must be one of {EXECUTE}, got {self.execute!r}")
        if self.action_init not in ACTION_INIT:
            raise ValueError(f"action_init must be one of {ACTION_INIT}, got {self.action_init!r}")
        if self.warm_start_std not in WARM_START_STD:
            raise ValueError(
                f"warm_start_std must be one of {WARM_START_STD}, got {self.warm_start_std!r}"
            )
        if self.init_std <= 0:
            raise ValueError(f"init_std must be > 0, got {self.init_std}")


def _check_choice(name: str, value: object, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


@dataclass(frozen=True)
class PlannerSettings:
    """What a :class:`~boots_trl.planners.BootsPlanner` plans with, checked once when built.

    Build it with :meth:`resolve`, which fills ``method="auto"`` and ``terminal_action=None``
    from the action space and the objective; see `BootsPlanner` for each field's meaning.
    ``discrete`` and ``has_policy`` describe the action spec and the policy prior.
    """

    discrete: bool
    has_policy: bool
    horizon: int
    gamma: float
    method: str
    objective: str
    terminal_action: str
    beam_width: int | None = None
    q_heuristic: bool = True
    max_memory_bytes: int = 2 * 1024**3
    ensemble_reduction: str = "min"
    nonfinite: str = "raise"
    max_episode_steps: int | None = None
    cem: CEMConfig = field(default_factory=CEMConfig)
    model_members: int = 1  # > 1: every candidate through this many model members (CEM)
    member_reduction: str = "mean"  # over members: "mean", "min", "lcb" (mean - c * std)
    member_lcb_coef: float = 1.0  # c of "lcb"
    # plan under torch.autocast in this dtype (matmuls of model, policy and Q; sums stay
    # float32): "bfloat16" runs on a CPU's AMX / a GPU's tensor cores; None = the caller's
    # autocast state (float32 unless the caller turned autocast on)
    autocast: str | None = None
    # torch.compile each CEM iteration (`functional.cem_iteration`: sampling, the rollouts of
    # model, reward, policy and Q over every candidate and step, the elite refit) into one
    # graph; compiled once per input shape (seconds), shared by planners (docs/planner.md)
    compile: bool = False

    @classmethod
    def resolve(
        cls,
        *,
        discrete: bool,
        has_policy: bool,
        horizon: int,
        gamma: float,
        method: str = "auto",
        objective: str = "paper",
        terminal_action: str | None = None,
        cem: CEMConfig | None = None,
        **rest: object,
    ) -> PlannerSettings:
        """Settings with ``"auto"`` / ``None`` choices made (``rest``: the other fields)."""
        _check_choice("method", method, METHODS)
        if method == "auto":
            if discrete:
                method = "beam" if rest.get("beam_width") is not None else "exhaustive"
            else:
                method = "cem_noise" if has_policy else "cem_action"
        if terminal_action is None:
            default = "max" if discrete else "optimise"
            terminal_action = "previous" if objective == "authors" else default
        return cls(
            discrete=discrete,
            has_policy=has_policy,
            horizon=horizon,
            gamma=gamma,
            method=method,
            objective=objective,
            terminal_action=terminal_action,
            cem=cem if cem is not None else CEMConfig(),
            **rest,
        )

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 0:
            raise ValueError(f"horizon k must be an int >= 0, got {self.horizon!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        _check_choice("method", self.method, METHODS)
        _check_choice("objective", self.objective, OBJECTIVES)
        _check_choice("ensemble_reduction", self.ensemble_reduction, REDUCTIONS)
        _check_choice("nonfinite", self.nonfinite, NONFINITE)
        kind = "discrete" if self.discrete else "continuous"
        allowed = DISCRETE_METHODS if self.discrete else CONTINUOUS_METHODS
        if self.method not in allowed:
            raise ValueError(
                f"method {self.method!r} does not fit a {kind} action spec; valid: {allowed}"
            )
        if self.method == "beam" and (self.beam_width is None or self.beam_width < 1):
            raise ValueError(f"method='beam' needs beam_width >= 1, got {self.beam_width}")
        if self.method == "cem_noise" and not self.has_policy:
            raise ValueError("method='cem_noise' needs a policy (a ProbabilisticActor)")
        if self.cem.action_init == "policy" and not (
            self.method == "cem_action" and self.has_policy
        ):
            raise ValueError(
                "cem.action_init='policy' needs method='cem_action' and a policy, got "
                f"method={self.method!r}{'' if self.has_policy else ' and no policy'}"
            )
        valid_terminal = DISCRETE_TERMINAL_ACTIONS if self.discrete else TERMINAL_ACTIONS
        if self.terminal_action not in valid_terminal:
            raise ValueError(
                f"terminal_action must be one of {valid_terminal}, got {self.terminal_action!r}"
            )
        if self.terminal_action == "policy_mode" and not self.has_policy:
            raise ValueError("terminal_action='policy_mode' needs a policy")
        if self.terminal_action == "previous" and self.horizon < 1:
            raise ValueError("terminal_action='previous' (Q(s_k, a_{k-1})) needs horizon >= 1")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(
                f"max_episode_steps must be >= 1 or None, got {self.max_episode_steps}"
            )
        _check_choice("member_reduction", self.member_reduction, MEMBER_REDUCTIONS)
        _check_choice("autocast", self.autocast, AUTOCAST)
        if not isinstance(self.compile, bool):
            raise ValueError(f"compile must be a bool, got {self.compile!r}")
        if self.model_members < 1:
            raise ValueError(f"model_members must be >= 1, got {self.model_members}")
        if self.model_members > 1 and self.discrete:
            raise ValueError("model_members > 1 (member-wise returns) needs a continuous planner")
        if self.member_lcb_coef < 0:
            raise ValueError(f"member_lcb_coef must be >= 0, got {self.member_lcb_coef}")
        objective_weights(self.horizon, self.gamma, self.objective)  # raises on a bad pair
        self.cem.validate()

    @property
    def objective_weights(self) -> tuple[list[float], float]:
        """``(reward_weights, terminal_weight)`` of `equ:boots-q` for these settings."""
        return objective_weights(self.horizon, self.gamma, self.objective)
