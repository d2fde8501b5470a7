"""Markdown helpers the generated pages share (the results page, the frontier section)."""

from __future__ import annotations

import textwrap


def paragraph(text: str) -> str:
    """A markdown paragraph wrapped at the page's width (never inside a hyphenated word)."""
    return textwrap.fill(text, width=96, break_on_hyphens=False)


def percent(value: float, digits: int = 1) -> str:
    """``0.089`` -> ``8.9%``."""
    return f"{100 * value:.{digits}f}%"
