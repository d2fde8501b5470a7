"""Settings of the learned dynamics models (`DynamicsConfig`), torch-free (see agents/config)."""

from __future__ import annotations

from dataclasses import dataclass

PREDICTIONS = ("mean", "sample", "trajectory")  # ensemble predictions (models/ensemble.py)
STOP_ON = ("mse", "nll")  # the ensemble fit's held-out score (early stopping, elites)

MODEL_KINDS = ("mlp", "fixup", "ensemble")
LOSSES = ("mse", "rms")


@dataclass(frozen=True)
class DynamicsConfig:
    """Model and fitting settings (the authors: lr 1e-3, batch 64, weight decay 1e-5)."""

    # "mlp" (cells), "fixup" (the authors' residual model) or "ensemble" (MBPO's probabilistic
    # ensemble, GaussianEnsembleDynamics: trained on its NLL with early stopping, `loss` unused)
    kind: str = "mlp"
    cells: tuple[int, ...] = (200, 200, 200, 200)  # mlp hidden layers
    fixup_units: int = 200  # fixup width (authors: 200 HalfCheetah/Walker2d, 500 Ant/Humanoid)
    fixup_blocks: int = 2  # fixup residual blocks (authors: 2 / 1)
    ensemble_members: int = 7  # MBPO: 7 members, 5 elites, 4 x 200 swish
    ensemble_elites: int = 5
    ensemble_hidden: int = 200
    ensemble_layers: int = 4
    ensemble_prediction: str = "mean"  # "mean" of the elites, or "sample" (MBPO's rollouts)
    ensemble_patience: int = 5  # epochs without a 1% held-out improvement before stopping
    # the held-out score that stops the fit and picks the elites: "mse" of the mean (MBPO's),
    # or "nll", the Gaussian likelihood the members train on, which also watches the variance
    # head (docs/mbpo.md: on a known heteroscedastic noise "mse" stops before any is learned)
    ensemble_stop_on: str = "mse"
    normalize_action: bool = True  # the authors feed clip(a, -1, 1) unnormalized (fixup preset)
    loss: str = "mse"  # "mse" or "rms" (authors)
    lr: float = 1e-3
    weight_decay: float = 1e-5
    batch_size: int = 256
    steps_per_fit: int = 1000  # Adam steps before each BOOTS evaluation
    updates_per_frame: float = 0.2  # sac_boots: model steps alongside SAC per env step
    validation_fraction: float = 0.1
    grad_clip: float = 1000.0

    def validate(self) -> None:
        """Raise ``ValueError`` on out-of-range settings."""
        if self.kind not in MODEL_KINDS:
            raise ValueError(f"model.kind must be one of {MODEL_KINDS}, got {self.kind!r}")
        if self.loss not in LOSSES:
            raise ValueError(f"model.loss must be one of {LOSSES}, got {self.loss!r}")
        if self.kind == "mlp" and (not self.cells or min(self.cells) < 1):
            raise ValueError(
                f"model.cells needs at least one hidden layer of >= 1 units, got {list(self.cells)}"
            )
        if self.fixup_units < 1 or self.fixup_blocks < 0:
            raise ValueError(
                f"model.fixup_units must be >= 1 and fixup_blocks >= 0, got "
                f"{self.fixup_units}, {self.fixup_blocks}"
            )
        if self.kind == "ensemble":
            if not 1 <= self.ensemble_elites <= self.ensemble_members:
                raise ValueError(
                    f"model.ensemble_elites must be in [1, ensemble_members="
                    f"{self.ensemble_members}], got {self.ensemble_elites}"
                )
            for name in ("ensemble_hidden", "ensemble_layers", "ensemble_patience"):
                if getattr(self, name) < 1:
                    raise ValueError(f"model.{name} must be >= 1, got {getattr(self, name)}")
            if self.ensemble_stop_on not in STOP_ON:
                raise ValueError(
                    f"model.ensemble_stop_on must be one of {STOP_ON}, got "
                    f"{self.ensemble_stop_on!r}"
                )
            if self.ensemble_prediction not in PREDICTIONS:
                raise ValueError(
                    f"model.ensemble_prediction must be one of {PREDICTIONS}, got "
                    f"{self.ensemble_prediction!r}"
                )
        for name in ("lr", "batch_size"):
            if getattr(self, name) <= 0:
                raise ValueError(f"model.{name} must be > 0, got {getattr(self, name)}")
        if self.updates_per_frame < 0:
            raise ValueError(f"model.updates_per_frame must be >= 0, got {self.updates_per_frame}")
        if self.steps_per_fit < 0 or not 0.0 <= self.validation_fraction < 1.0:
            raise ValueError(
                f"model.steps_per_fit must be >= 0 and validation_fraction in [0, 1), got "
                f"{self.steps_per_fit}, {self.validation_fraction}"
            )
