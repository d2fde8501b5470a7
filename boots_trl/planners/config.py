"""Settings of the BOOTS planner (`alg:boots`): :class:`PlannerConfig` and its CEM section.

The one place a planner setting and its default are written: `BootsPlanner` takes a
``PlannerConfig`` (or overrides of it as keywords), the MuJoCo recipes nest it as
``eval.planner``, and the ablation merges dotlist overrides onto a run's. The defaults are
the best measured (`docs/planner.md`): compiled CEM iterations and kept elites. Torch-free,
so a recipe checks its config before torch loads.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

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
CONTINUOUS_METHODS = ("cem_noise", "cem_action")
METHODS = ("auto", *DISCRETE_METHODS, *CONTINUOUS_METHODS)
TERMINAL_ACTIONS = ("optimise", "previous")
DISCRETE_TERMINAL_ACTIONS = ("max", "previous")
NONFINITE = ("raise", "mask")
WARM_START_STD = ("reset", "carry")
ACTION_INIT = ("centre", "policy")
MEMBER_REDUCTIONS = ("mean", "min", "lcb")
AUTOCAST = (None, "bfloat16", "float16")
AUTO = "auto"
IS_INIT = "is_init"
PLANNER = "boots"


def _check_choice(name: str, value: object, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


# named searches: (num_candidates, num_iterations, num_elites). "paper": the authors' CEM;
# "fast": the cheapest search whose gain the planner frontier finds inside the best search's
# interval on every agent measured (docs/results.md, "How much search the gain needs"), the
# default
SEARCH_PRESETS = {"paper": (500, 5, 50), "fast": (128, 5, 13)}
SEARCH_FIELDS = ("num_candidates", "num_iterations", "num_elites")
DEFAULT_SEARCH = SEARCH_PRESETS["fast"]


@dataclass(frozen=True)
class CEMConfig:
    """The continuous optimiser: 128 candidates x 5 iterations, 13 elites (the ``"fast"``
    search; ``search="paper"``: the authors' 500 x 5, 50 elites), smoothing 0.5, a warm start
    that shifts the mean across real steps; and kept elites.

    ``search="fast"`` / ``"paper"`` sets candidates, iterations and elites by name
    (:data:`SEARCH_PRESETS`); leave those three at their defaults then."""

    num_candidates: int = DEFAULT_SEARCH[0]
    num_iterations: int = DEFAULT_SEARCH[1]
    num_elites: int = DEFAULT_SEARCH[2]
    # a named search (SEARCH_PRESETS) that sets the three above; None: they are as given
    search: str | None = None
    smoothing: float = 0.5
    init_std: float = 1.0
    warm_start: bool = True
    # across real steps: "reset" restarts the std at init_std (the shifted mean is kept);
    # "carry" keeps the collapsed std of the last call, as the authors' planner does, which
    # stalls a pendulum swing-up (docs/planner.md)
    warm_start_std: str = "reset"
    # cem_action's initial mean: "centre" of the action box (then the warm start), or
    # "policy": every call, the policy's noise-free actions along its own imagined rollout,
    # the std init_std times its action spread there (cem_noise's first distribution, open loop)
    action_init: str = "centre"
    # iterations after the first carry the previous population's best keep_elites candidates,
    # with their scores, and roll out num_candidates - keep_elites new ones (iCEM's elite
    # memory): fewer rollouts, and the executed candidate is the best seen in any iteration.
    # None: as many as allowed, min(num_elites, num_candidates - 1) (measured at least as good
    # as 0 in every paired cell, docs/planner.md); 0: the authors' CEM (fully resampled)
    keep_elites: int | None = None

    def __post_init__(self) -> None:
        """Apply a named ``search``, refusing one that contradicts a field set by hand."""
        if self.search is None:
            return
        _check_choice("search", self.search, tuple(SEARCH_PRESETS))
        preset = SEARCH_PRESETS[self.search]
        for name, value, default in zip(SEARCH_FIELDS, preset, DEFAULT_SEARCH, strict=True):
            given = getattr(self, name)
            if given not in (value, default):
                raise ValueError(
                    f"{name}={given} contradicts search={self.search!r} (which sets "
                    f"{name}={value}); give one of them"
                )
            object.__setattr__(self, name, value)

    @property
    def kept_elites(self) -> int:
        """``keep_elites`` with ``None`` resolved: ``min(num_elites, num_candidates - 1)``."""
        if self.keep_elites is None:
            return min(self.num_elites, self.num_candidates - 1)
        return self.keep_elites

    def validate(self) -> None:
        """Raise ValueError, naming the field, on impossible settings."""
        _check_int("num_candidates", self.num_candidates, 1)
        _check_int("num_iterations", self.num_iterations, 1)
        if not 1 <= self.num_elites <= self.num_candidates:
            raise ValueError(
                f"num_elites must be in [1, num_candidates={self.num_candidates}], "
                f"got {self.num_elites}"
            )
        most = min(self.num_elites, self.num_candidates - 1)
        if self.keep_elites is not None and not 0 <= self.keep_elites <= most:
            raise ValueError(
                f"keep_elites must be None or in [0, min(num_elites, num_candidates - 1)] = "
                f"[0, {most}], got {self.keep_elites}"
            )
        if not 0.0 <= self.smoothing < 1.0:
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing}")
        _check_choice("action_init", self.action_init, ACTION_INIT)
        _check_choice("warm_start_std", self.warm_start_std, WARM_START_STD)
        if self.init_std <= 0:
            raise ValueError(f"init_std must be > 0, got {self.init_std}")


@dataclass(frozen=True)
class PlannerConfig:
    """Every setting of a :class:`~boots_trl.planners.BootsPlanner` and its default.

    ``method`` and ``terminal_action`` may be ``"auto"``; :meth:`resolve` makes them concrete
    for an action space and policy (what ``planner.config`` holds). See `docs/planner.md`.
    """

    horizon: int = 4  # k of `equ:boots-q`; 0 is the greedy policy of Q
    # "auto": discrete "exhaustive" ("beam" if beam_width is set); continuous "cem_noise"
    # (CEM over the policy's noise, the authors') with a policy, else "cem_action"
    method: str = AUTO
    objective: str = "paper"  # or "authors" (their coded variant, `objective_weights`)
    # a_k: "auto" is the paper's max ("max" discrete, "optimise" continuous: searched with the
    # other actions), or "previous" (a_{k-1}) with objective="authors"
    terminal_action: str = AUTO
    cem: CEMConfig = field(default_factory=CEMConfig)
    beam_width: int | None = None  # "beam": partial sequences kept per depth
    max_memory_bytes: int = 2 * 1024**3  # exhaustive searches estimated above this raise
    ensemble_reduction: str = "min"  # over Q ensemble members: "min", "mean" or "max"
    # non-finite model / reward / Q outputs: "raise", or "mask" (such candidates never win)
    nonfinite: str = "raise"
    # imagined steps at time >= max_episode_steps count nothing (reads step_count)
    max_episode_steps: int | None = None
    # continuous: every candidate through this many model members (rows n E .. n E + E - 1
    # of each model call), its E returns reduced by member_reduction ("lcb": mean - std)
    model_members: int = 1
    member_reduction: str = "mean"
    # plan under torch.autocast in this dtype ("bfloat16": a CPU's AMX / a GPU's tensor
    # cores); None: the caller's autocast state
    autocast: str | None = None
    # torch.compile each CEM iteration (sampling, the rollouts of model, reward, policy and Q
    # over every candidate and step, the elite refit) into one graph (its speed-up: bench/
    # planner.py --compile, docs/planner.md); the first call per input shape compiles;
    # callables torch cannot trace (the MuJoCo oracle) run eagerly
    compile: bool = True

    def validate(self) -> None:
        """Raise ValueError, naming the field, on settings wrong for any action space."""
        _check_int("horizon", self.horizon, 0)
        _check_choice("method", self.method, METHODS)
        _check_choice("objective", self.objective, OBJECTIVES)
        allowed = (AUTO, *TERMINAL_ACTIONS, *DISCRETE_TERMINAL_ACTIONS)
        _check_choice("terminal_action", self.terminal_action, allowed)
        _check_choice("ensemble_reduction", self.ensemble_reduction, REDUCTIONS)
        _check_choice("nonfinite", self.nonfinite, NONFINITE)
        _check_choice("member_reduction", self.member_reduction, MEMBER_REDUCTIONS)
        _check_choice("autocast", self.autocast, AUTOCAST)
        if self.beam_width is not None:
            _check_int("beam_width", self.beam_width, 1)
        if self.method == "beam" and self.beam_width is None:
            raise ValueError("method='beam' needs beam_width >= 1, got None")
        if self.max_episode_steps is not None:
            _check_int("max_episode_steps", self.max_episode_steps, 1)
        _check_int("model_members", self.model_members, 1)
        if not isinstance(self.compile, bool):
            raise ValueError(f"compile must be a bool, got {self.compile!r}")
        if self.terminal_action == "previous" and self.horizon < 1:
            raise ValueError("terminal_action='previous' (Q(s_k, a_{k-1})) needs horizon >= 1")
        objective_weights(self.horizon, 0.5, self.objective)  # raises on a bad pair
        try:
            self.cem.validate()
        except ValueError as error:
            raise ValueError(f"cem.{error}") from None

    def resolve(self, *, discrete: bool, has_policy: bool) -> PlannerConfig:
        """This config, checked for the action space, with every ``"auto"`` made concrete
        (``keep_elites=None`` too)."""
        self.validate()
        method, terminal = self.method, self.terminal_action
        if method == AUTO:
            if discrete:
                method = "beam" if self.beam_width is not None else "exhaustive"
            else:
                method = "cem_noise" if has_policy else "cem_action"
        if terminal == AUTO:
            terminal = (
                "previous" if self.objective == "authors" else "max" if discrete else "optimise"
            )
        kind = "discrete" if discrete else "continuous"
        methods = DISCRETE_METHODS if discrete else CONTINUOUS_METHODS
        if method not in methods:
            raise ValueError(
                f"method {method!r} does not fit a {kind} action spec; valid: {methods}"
            )
        terminals = DISCRETE_TERMINAL_ACTIONS if discrete else TERMINAL_ACTIONS
        if terminal not in terminals:
            raise ValueError(
                f"terminal_action {terminal!r} does not fit a {kind} action spec; valid: "
                f"{terminals}"
            )
        if method == "cem_noise" and not has_policy:
            raise ValueError("method='cem_noise' needs a policy (a ProbabilisticActor)")
        if self.cem.action_init == "policy" and not (method == "cem_action" and has_policy):
            raise ValueError(
                "cem.action_init='policy' needs method='cem_action' and a policy, got "
                f"method={method!r}{'' if has_policy else ' and no policy'}"
            )
        if self.model_members > 1 and discrete:
            raise ValueError("model_members > 1 (member-wise returns) needs a continuous planner")
        cem = replace(self.cem, keep_elites=self.cem.kept_elites)
        return replace(self, method=method, terminal_action=terminal, cem=cem)

    def with_overrides(self, **overrides: object) -> PlannerConfig:
        """A copy with ``overrides`` (field names; ``cem`` a :class:`CEMConfig` or a dict of
        its fields); an unknown name raises ``TypeError`` listing the valid ones."""
        names = {f.name for f in fields(self)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise TypeError(f"unknown planner setting(s) {unknown}; valid: {sorted(names)}")
        cem = overrides.get("cem")
        if isinstance(cem, dict):
            cem_names = {f.name for f in fields(CEMConfig)}
            bad = sorted(set(cem) - cem_names)
            if bad:
                raise TypeError(f"unknown cem setting(s) {bad}; valid: {sorted(cem_names)}")
            base = self.cem
            if "search" in cem:  # a named search replaces the one before it
                default = dict(zip(SEARCH_FIELDS, DEFAULT_SEARCH, strict=True))
                base = replace(base, search=None, **default)
            overrides = {**overrides, "cem": replace(base, **cem)}
        elif cem is not None and not isinstance(cem, CEMConfig):
            raise TypeError(f"cem must be a CEMConfig or a dict, got {type(cem).__name__}")
        return replace(self, **overrides)
