"""Which section reads which kind of data file, in page order: each a template and a
``context(results, where) -> dict | None`` (``None``: the section is left off)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from boots_trl.report.sections import (
    ablations,
    agents,
    frontier,
    headline,
    provenance,
    q_complexity,
    sac_settings,
    toy,
)

Context = Callable[[dict, dict], "dict | None"]


def static(results: dict[str, dict], where: dict) -> dict:
    """A section with no data: its template is its text."""
    return {}


@dataclass(frozen=True)
class Section:
    """One section of the page: its template, the kinds it reads, its context."""

    template: str
    kinds: tuple[str, ...]
    context: Context


SECTIONS = (
    Section("reading.md.j2", (), static),
    Section("q_complexity.md.j2", ("q_complexity",), q_complexity.context),
    Section("construction.md.j2", (), static),
    Section("toy.md.j2", ("toy_boots",), toy.context),
    Section("ablations.md.j2", ("boots_ablation",), ablations.context),
    Section("sac_settings.md.j2", ("training_curves", "public_references"), sac_settings.context),
    Section(
        "headline.md.j2",
        ("boots_ablation", "training_curves", "public_references"),
        headline.context,
    ),  # fmt: skip
    Section("ant.md.j2", ("boots_ablation", "public_references"), headline.ant_context),
    Section("frontier.md.j2", ("planner_frontier",), frontier.context),
    Section("agents.md.j2", (), agents.context),
    Section("speed.md.j2", (), static),
    Section("provenance.md.j2", (), provenance.context),
)
