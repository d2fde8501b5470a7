"""Markdown helpers: wrapped paragraphs, percentages, and the one table builder every console
and logged table (ablation, sweep, toy, random MDPs) goes through."""

from __future__ import annotations

import textwrap
from collections.abc import Iterable, Sequence


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A markdown table: a header row, its rule, one line per row (cells as ``str``), ending
    with a line break."""

    def line(cells: Sequence[object]) -> str:
        return "| " + " | ".join(str(c) for c in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header)), *map(line, rows)]) + "\n"


def paragraph(text: str) -> str:
    """A markdown paragraph wrapped at the page's width (never inside a hyphenated word)."""
    return textwrap.fill(text, width=96, break_on_hyphens=False)


def percent(value: float, digits: int = 1) -> str:
    """``0.089`` -> ``8.9%``."""
    return f"{100 * value:.{digits}f}%"
