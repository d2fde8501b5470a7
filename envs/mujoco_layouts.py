"""Observation layouts of the gymnasium v5 MuJoCo envs with x kept (`sec:benchmark`), torch-free.

The configs check group names and env names against these before torch, gymnasium or mujoco
load; :mod:`boots_trl.envs.mujoco_envs` builds the envs, rewards and terminations on them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class MujocoLayout:
    """Observation layout and constants of one gymnasium v5 env with x kept.

    ``slices`` name the parts of ``"observation"``; ``forward_x`` is the index of the x that the
    forward reward differentiates; ``dt = frame_skip * model.opt.timestep``.
    """

    name: str
    frame_skip: int
    dt: float
    nq: int
    nv: int
    nu: int
    obs_dim: int
    forward_x: int
    slices: dict[str, slice] = field(default_factory=dict)
    qvel_clip: float | None = None  # Hopper/Walker2d clip observed qvel to [-10, 10]
    extra_x: str | None = None  # appended entry: "torso_xpos_x" (Ant) / "com_x" (Humanoid)
    full_obs_from_data: bool = False  # obs has data-derived parts (cfrc_ext, cinert, ...)

    @property
    def sim_state_dim(self) -> int:
        """``[qpos, qvel]``, plus ``qacc_warmstart`` [nv] where the obs needs the last sub-step."""
        return self.nq + self.nv + (self.nv if self.full_obs_from_data else 0)


def _s(start: int, stop: int) -> slice:
    return slice(start, stop)


LAYOUTS: dict[str, MujocoLayout] = {
    "HalfCheetah": MujocoLayout(
        "HalfCheetah", 5, 0.05, 9, 9, 6, 18, 0, {"qpos": _s(0, 9), "qvel": _s(9, 18)}
    ),
    "Hopper": MujocoLayout(
        "Hopper", 4, 0.008, 6, 6, 3, 12, 0, {"qpos": _s(0, 6), "qvel": _s(6, 12)}, qvel_clip=10.0
    ),
    "Walker2d": MujocoLayout(
        "Walker2d", 4, 0.008, 9, 9, 6, 18, 0, {"qpos": _s(0, 9), "qvel": _s(9, 18)}, 10.0
    ),
    "Ant": MujocoLayout(
        "Ant",
        5,
        0.05,
        15,
        14,
        8,
        108,
        107,
        {"qpos": _s(0, 15), "qvel": _s(15, 29), "cfrc_ext": _s(29, 107), "torso_x": _s(107, 108)},
        extra_x="torso_xpos_x",
        full_obs_from_data=True,
    ),
    "Humanoid": MujocoLayout(
        "Humanoid",
        5,
        0.015,
        24,
        23,
        17,
        351,
        350,
        {
            "qpos": _s(0, 24),
            "qvel": _s(24, 47),
            "cinert": _s(47, 177),
            "cvel": _s(177, 255),
            "qfrc_actuator": _s(255, 272),
            "cfrc_ext": _s(272, 350),
            "com_x": _s(350, 351),
        },
        extra_x="com_x",
        full_obs_from_data=True,
    ),
}
MUJOCO_ENV_NAMES: tuple[str, ...] = tuple(LAYOUTS)


def _layout(name: str) -> MujocoLayout:
    base = name[: -len("-v5")] if name.endswith("-v5") else name
    if base not in LAYOUTS:
        raise ValueError(f"unknown MuJoCo env name {name!r}; valid: {list(MUJOCO_ENV_NAMES)}")
    return LAYOUTS[base]


def position_indices(name: str) -> tuple[int, ...]:
    """Observation entries holding absolute positions (x; y for Ant/Humanoid; the appended x).

    gymnasium's default observation leaves these out because good behaviour does not depend on
    where the robot is; we keep them for the reward of (s, a, s'), and agents that should be
    blind to them (SAC's policy and critics) drop these entries from their input.
    """
    layout = _layout(name)
    planar = name.removesuffix("-v5") in ("Ant", "Humanoid")
    indices = [0, 1] if planar else [0]
    if layout.extra_x is not None:
        indices.append(layout.forward_x)
    return tuple(indices)


def group_indices(name: str, groups: tuple[str, ...] | list[str]) -> tuple[int, ...]:
    """Observation entries of the named layout groups (``"cfrc_ext"``, ``"cvel"``, ...).

    Raises ``ValueError`` naming the unknown groups and the ones ``name`` has.
    """
    layout = _layout(name)
    unknown = sorted(set(groups) - set(layout.slices))
    if unknown:
        raise ValueError(
            f"{layout.name} has no observation groups {unknown}; it has {list(layout.slices)}"
        )
    return tuple(i for g in groups for i in range(layout.obs_dim)[layout.slices[g]])
