"""Draw docs/figures/architecture/architecture.png: the package's layers and the planner's parts.

python docs/figures/architecture/draw.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

LAYERS = [  # top to bottom: a layer imports only the layers below it
    ("recipes/", "Hydra entry points: sac_boots, mbsac_boots, mbpo_boots, ablation, report"),
    ("training/  experiments/", "OnlineTrainer, paired evaluation, run dirs; toy, ablation"),
    ("agents/  planners/  models/", "SAC / DQN / MBSAC / MBPO; BootsPlanner; world models"),
    ("envs/  piecewise/", "TorchRL EnvBase MDPs, MuJoCo wrappers; exact piecewise solver"),
    ("keys  config  stats  seeding  compile", "shared, torch-light foundations"),
]
PLANNER = {  # name: (x, y, text)
    "planner": (0.5, 0.88, "BootsPlanner (TensorDictModuleBase)\nobs, step_count -> action, value"),
    "discrete": (0.25, 0.6, "discrete: exhaustive / beam\nsearch (functional.py)"),
    "cem": (0.75, 0.6, "continuous: CEMSearch (cem.py)\nwarm start; compiled iteration"),
    "rollout": (0.5, 0.32, "RolloutModel (rollout.py): checked step,\nreduced Q, policy action"),
    "transition": (0.5, 0.08, "(s, a) -> (s', r, done):\nCallableTransition, ModelEnvTransition"),
}
EDGES = [("planner", "discrete"), ("planner", "cem"), ("discrete", "rollout"),
         ("cem", "rollout"), ("rollout", "transition")]  # fmt: skip


def box(ax, x: float, y: float, text: str, width: float, colour: str) -> None:
    ax.add_patch(FancyBboxPatch((x - width / 2, y - 0.075), width, 0.15, boxstyle="round,pad=0.01",
                                facecolor=colour, edgecolor="0.3"))  # fmt: skip
    ax.text(x, y, text, ha="center", va="center", fontsize=7.5)


def main() -> None:
    fig, (layers, planner) = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, title in ((layers, "layers (imports point down only)"), (planner, "the planner")):
        ax.set_xlim(0, 1), ax.set_ylim(-0.05, 1.0), ax.axis("off"), ax.set_title(title, fontsize=10)
    for i, (name, text) in enumerate(LAYERS):
        y = 0.88 - i * 0.2
        box(layers, 0.5, y, f"{name}\n{text}", 0.95, "#dbe9f6")
        if i:
            layers.annotate("", (0.5, y + 0.08), (0.5, y + 0.12), arrowprops={"arrowstyle": "->"})
    for x, y, text in PLANNER.values():
        box(planner, x, y, text, 0.44 if x != 0.5 else 0.6, "#fde9d9")
    for start, end in EDGES:
        (x0, y0, _), (x1, y1, _) = PLANNER[start], PLANNER[end]
        planner.annotate("", (x1, y1 + 0.08), (x0, y0 - 0.08), arrowprops={"arrowstyle": "->"})
    out = Path(__file__).with_name("architecture.png")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(out)


if __name__ == "__main__":
    main()
