"""Typed experiment records: one evaluated episode (:class:`EpisodeRecord`) and one cell of a
BOOTS ablation (:class:`AblationRow`: which run, how BOOTS planned, its episodes).

The paired evaluation (:mod:`~boots_trl.training.paired`) makes the episodes; the ablation
(:mod:`boots_trl.experiments.ablation`), its sweep and the frontier make and read the rows.
Their JSON form is the data files' (``results.json``, ``docs/results/*.json``): ``to_dict``
writes today's field names, and ``from_dict`` is the one place that maps what older files
named differently (an ablation row's ``"episodes"`` as a count, before rows kept their
episodes). Optional fields a file lacks stay absent from ``to_dict``, so a row read from a
file is written back as it was.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


def _check_fields(data: Mapping[str, Any], allowed: set[str], what: str) -> None:
    """``ValueError`` naming any key of ``data`` not in ``allowed`` (and the valid ones)."""
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{what} has unknown field(s) {unknown}; valid: {sorted(allowed)}")


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode from a seeded start (:func:`~boots_trl.training.paired.play_episode`).

    JSON: ``{"start_seed", "return", "length", "terminated", "ms_per_action",
    "planned_value", "x_distance", "reward_parts"}``; a field that was not recorded is
    ``None`` here and absent there (``planned_value``: planners only; ``x_distance`` and
    ``reward_parts``: the MuJoCo breakdown of :func:`~boots_trl.envs.episode_breakdown`)."""

    start_seed: int
    episode_return: float  # JSON "return"
    length: int
    terminated: bool | None = None  # None: not recorded
    ms_per_action: float | None = None
    planned_value: float | None = None
    x_distance: float | None = None  # metres the forward reward differentiates
    reward_parts: dict[str, float] | None = None  # the return's parts (they add up to it)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (today's field names, ``"return"`` for the return; fields not
        recorded absent)."""
        data = dataclasses.asdict(self)
        data = {"return" if k == "episode_return" else k: v for k, v in data.items()}
        return {k: v for k, v in data.items() if v is not None}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EpisodeRecord:
        """An episode from its JSON form (``ValueError`` naming an unknown field)."""
        names = {f.name for f in dataclasses.fields(cls)} - {"episode_return"} | {"return"}
        _check_fields(data, names, "an episode record")
        values = dict(data)
        return cls(episode_return=values.pop("return"), **values)


@dataclass(frozen=True)
class RowSetup:
    """What every row of one evaluated run shares: which run, and how BOOTS planned on it
    (the planner's settings, the episode count and cap). Also the first fields of the
    ablation's model fits, model errors and plan errors. Only ``run`` is always there: a
    field an older file lacks is ``None`` here and absent from :meth:`to_dict`."""

    run: str  # the run directory's name (``@<frames>`` for a chosen checkpoint)
    identity: str | None = None  # ``<env>-<recipe>-seed<seed>``
    recipe: str | None = None
    agent: str | None = None  # the evaluation bundle's path, when the run was one
    frames: int | None = None  # the evaluated checkpoint's env steps
    model_kind: str | None = None
    ensemble_planning: str | None = None
    method: str | None = None
    action_init: str | None = None
    autocast: str | None = None
    compile: bool | None = None
    keep_elites: int | None = None
    num_candidates: int | None = None  # the CEM search each row was measured with
    num_iterations: int | None = None
    num_elites: int | None = None
    init_std: float | None = None
    num_episodes: int | None = None  # episodes per cell (from the same seeded starts)
    max_steps: int | None = None  # their cap

    @property
    def env(self) -> str | None:
        """The run's env (from its identity), if recorded."""
        return None if self.identity is None else self.identity.split("-", 1)[0]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: today's field names in the data files' order, ``None`` ones absent."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


CELL_FIELDS = ("variant", "k", "episodes", "return", "gain", "ms_per_action")


@dataclass(frozen=True)
class AblationRow:
    """One cell of a BOOTS ablation: a run's policy (``variant="policy"``, ``k=0``) or BOOTS
    through ``variant``'s dynamics (``"model"``, ``"oracle"``) at planning horizon ``k``.

    JSON: the :class:`RowSetup` fields, then ``variant``, ``k``, ``episodes`` (one
    :class:`EpisodeRecord` each), ``return`` (their mean) and, for a BOOTS row, ``gain``
    (relative to the run's policy; ``null`` when the policy's mean is within noise of zero)
    and ``ms_per_action``."""

    setup: RowSetup
    variant: str
    k: int
    episodes: tuple[EpisodeRecord, ...]  # () for rows written before rows kept them
    mean_return: float  # JSON "return": the episodes' mean
    gain: float | None = None
    ms_per_action: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "episodes", tuple(self.episodes))

    @property
    def is_policy(self) -> bool:
        """Whether the row is the policy's own (the control every BOOTS row pairs with)."""
        return self.variant == "policy"

    def cell(self) -> tuple[str, str, int]:
        """``(run, variant, k)``: what the row measured."""
        return self.setup.run, self.variant, int(self.k)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (today's field names; a policy row has no gain or ms per action)."""
        data = {
            **self.setup.to_dict(),
            "variant": self.variant,
            "k": self.k,
            "episodes": [e.to_dict() for e in self.episodes],
            "return": self.mean_return,
        }
        if not self.is_policy:
            data.update(gain=self.gain, ms_per_action=self.ms_per_action)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AblationRow:
        """A row from its JSON form, any version (the one place older names are mapped).

        Rows written before rows kept their episodes hold ``"episodes"``, the count (now
        ``num_episodes``), and BOOTS rows a ``"policy_return"`` (the run's policy row holds
        it); a row with episodes but no ``num_episodes`` counts them. ``ValueError`` names
        any other unknown field."""
        values = dict(data)
        if not isinstance(values.get("episodes", []), list):  # older rows: the count
            values.setdefault("num_episodes", values.pop("episodes"))
            values.pop("policy_return", None)
        elif "episodes" in values:  # rows that keep their episodes count them
            values.setdefault("num_episodes", len(values["episodes"]))
        setup_names = {f.name for f in dataclasses.fields(RowSetup)}
        _check_fields(values, setup_names | set(CELL_FIELDS), "an ablation row")
        setup = RowSetup(**{k: v for k, v in values.items() if k in setup_names})
        return cls(
            setup,
            values["variant"],
            int(values["k"]),
            tuple(EpisodeRecord.from_dict(e) for e in values.get("episodes", [])),
            values["return"],
            values.get("gain"),
            values.get("ms_per_action"),
        )

    @classmethod
    def parse(cls, row: AblationRow | Mapping[str, Any]) -> AblationRow:
        """``row`` itself, or the row of its JSON form (a data file's rows, as read)."""
        return row if isinstance(row, AblationRow) else cls.from_dict(row)
