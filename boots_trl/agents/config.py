"""Settings of the MuJoCo agents (SAC, MBSAC, MBPO's branched rollouts), torch-free.

The recipes compose and validate these before importing torch or TorchRL (a bad override
answers in about a second); the agent modules re-export them.
"""

from __future__ import annotations

from dataclasses import dataclass

LOSS_FUNCTIONS = ("l2", "smooth_l1", "l1")
COMPILE_MODES = ("default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")


@dataclass(frozen=True)
class SACConfig:
    """SAC hyper-parameters (issue defaults; the authors' MBSAC uses the same SAC numbers)."""

    actor_cells: tuple[int, ...] = (256, 256)
    qvalue_cells: tuple[int, ...] = (256, 256)
    lr: float = 3e-4  # actor, critics and alpha
    # the critics' and the temperature's own Adam rates (None: lr); CleanRL's
    # sac_continuous_action uses 1e-3 for both with the actor at 3e-4
    qvalue_lr: float | None = None
    alpha_lr: float | None = None
    # CleanRL's policy_frequency (TD3's delayed policy update): the actor and alpha step on
    # every n-th update only, n times then (the same number of actor steps); recipe SAC only
    actor_update_every: int = 1
    gamma: float = 0.99
    tau: float = 5e-3  # soft target update: theta' <- (1 - tau) theta' + tau theta
    batch_size: int = 256
    alpha_init: float = 1.0  # the authors fix alpha per env (HalfCheetah 0.2): fixed_alpha=true
    fixed_alpha: bool = False
    target_entropy: str = "auto"  # "auto" = -dim(A), or a number as text
    loss_function: str = "l2"  # 0.5 * MSE on both critics, as the authors
    # TorchRL's loop over the twin critics instead of vmap, and torch's fused Adam kernels
    # (CPU and CUDA): together 0.89x instead of 0.77x a plain PyTorch update on this CPU
    # (bench/sac_throughput.py, docs/sac.md), the same losses; on by default since issue 15
    # (a run directory keeps the values it was trained with in its config.json)
    deactivate_vmap: bool = True
    fused_adam: bool = True
    # torch.compile the SAC loss (forward and, through AOTAutograd, its backward) as one graph
    # (fullgraph=True); Adam and the target update stay eager (fused). The twin critics then run
    # in a plain loop that dynamo traces without recompiling (TorchRL's pseudo-vmap edits the
    # pytree registry on every call) and the hidden ReLUs are `ReLUFromOutput`. 1.32x a plain
    # eager PyTorch update on this CPU (docs/sac.md); off here as in TorchRL's sota SAC (the
    # first update compiles for ~10 s), on in the recipes' configs
    compile: bool = False
    compile_mode: str = "default"  # torch.compile mode: "reduce-overhead" = CUDA graphs
    # observation entries the actor and critics do not see (e.g. absolute x: see
    # `boots_trl.envs.position_indices`); the planner still passes full observations
    ignored_observation_indices: tuple[int, ...] = ()

    def validate(self) -> None:
        """Raise ``ValueError`` on out-of-range settings."""
        if self.loss_function not in LOSS_FUNCTIONS:
            raise ValueError(
                f"loss_function must be one of {LOSS_FUNCTIONS}, got {self.loss_function!r}"
            )
        if self.compile_mode not in COMPILE_MODES:
            raise ValueError(
                f"compile_mode must be one of {COMPILE_MODES}, got {self.compile_mode!r}"
            )
        if self.actor_update_every < 1:
            raise ValueError(f"sac.actor_update_every must be >= 1, got {self.actor_update_every}")
        for name in ("lr", "batch_size", "alpha_init"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("qvalue_lr", "alpha_lr"):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ValueError(f"sac.{name} must be > 0 or None (= sac.lr), got {value}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if any(i < 0 for i in self.ignored_observation_indices):
            raise ValueError(
                f"ignored_observation_indices must be >= 0, got {self.ignored_observation_indices}"
            )
        for name in ("actor_cells", "qvalue_cells"):
            cells = getattr(self, name)
            if not cells or min(cells) < 1:
                raise ValueError(
                    f"sac.{name} needs at least one hidden layer, each of >= 1 units, got "
                    f"{list(cells)}"
                )
        if self.target_entropy != "auto":
            try:
                float(self.target_entropy)
            except ValueError:
                raise ValueError(
                    f"target_entropy must be 'auto' or a number, got {self.target_entropy!r}"
                ) from None


@dataclass(frozen=True)
class MBSACConfig:
    """MBSAC's schedule (defaults: the authors' HalfCheetah settings)."""

    policy_updates_per_step: float = 8.0  # n_policy (fractions accumulate across steps)
    model_updates_per_policy_update: int = 1  # n_model
    real_batch_size: int = 64
    virtual_starts: int = 64
    rollout_length: int = 3
    pretrain_steps: int = 10_000  # model Adam steps on the random warm-up data
    virtual_terminations: bool = True  # termination_fn in imagination; the authors: never

    def validate(self) -> None:
        """Raise ``ValueError`` on out-of-range settings."""
        if self.policy_updates_per_step <= 0:
            raise ValueError(
                f"mbsac.policy_updates_per_step must be > 0, got {self.policy_updates_per_step}"
            )
        for name in ("model_updates_per_policy_update", "pretrain_steps", "rollout_length"):
            if getattr(self, name) < 0:
                raise ValueError(f"mbsac.{name} must be >= 0, got {getattr(self, name)}")
        if self.real_batch_size < 0 or self.virtual_starts < 0:
            raise ValueError("mbsac.real_batch_size and mbsac.virtual_starts must be >= 0")
        if self.real_batch_size + self.virtual_starts * self.rollout_length == 0:
            raise ValueError("MBSAC batches would be empty: set real_batch_size or virtual_starts")


@dataclass(frozen=True)
class BranchedRolloutConfig:
    """MBPO's schedule (the ``mbpo`` section of ``mbpo_boots``)."""

    model_train_interval: int = 250  # env steps between model trainings + rollouts
    rollout_batch_size: int = 100_000  # real start states per rollout round
    # (min_epoch, max_epoch, min_length, max_length), epochs of epoch_length env steps
    rollout_schedule: tuple[int, ...] = (20, 150, 1, 1)
    epoch_length: int = 1000
    model_retain_epochs: int = 1  # the model buffer holds this many epochs of rollouts
    updates_per_step: float = 40.0  # G (HalfCheetah 40, the other envs 20)
    real_ratio: float = 0.05
    model_train_steps: int = 5000  # at most this many Adam steps per training (early stop)

    def validate(self) -> None:
        """Raise ``ValueError`` on impossible settings."""
        for name in ("model_train_interval", "rollout_batch_size", "epoch_length"):
            if getattr(self, name) < 1:
                raise ValueError(f"mbpo.{name} must be >= 1, got {getattr(self, name)}")
        if self.model_retain_epochs < 1 or self.model_train_steps < 1:
            raise ValueError("mbpo.model_retain_epochs and mbpo.model_train_steps must be >= 1")
        if len(self.rollout_schedule) != 4:
            raise ValueError(
                "mbpo.rollout_schedule is [min_epoch, max_epoch, min_length, max_length], got "
                f"{list(self.rollout_schedule)}"
            )
        low_epoch, high_epoch, low, high = self.rollout_schedule
        if high_epoch <= low_epoch or not 1 <= low <= high:
            raise ValueError(
                f"mbpo.rollout_schedule needs min_epoch < max_epoch and 1 <= min_length <= "
                f"max_length, got {list(self.rollout_schedule)}"
            )
        if self.updates_per_step <= 0 or not 0.0 <= self.real_ratio <= 1.0:
            raise ValueError(
                f"mbpo.updates_per_step must be > 0 and real_ratio in [0, 1], got "
                f"{self.updates_per_step}, {self.real_ratio}"
            )
