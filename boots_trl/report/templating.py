"""The page's Jinja2 environment: templates under ``boots_trl/report/templates/``, strict
about missing context keys, with the number formats every table shares as filters."""

from __future__ import annotations

from functools import cache

import jinja2

from boots_trl.experiments.markdown import paragraph


def ci(value: float, low: float, high: float, digits: int = 0) -> str:
    """``value [low, high]``: a mean and its interval."""
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def signed_ci(value: float, low: float, high: float, digits: int = 0) -> str:
    """``+value [+low, +high]``: a difference and its interval."""
    return f"{value:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}]"


def percent_ci(value: float, low: float, high: float, digits: int = 1) -> str:
    """``+39.7% [+12.0, +70.1]``: a relative gain and its interval, as percentages."""
    return f"{100 * value:+.{digits}f}% [{100 * low:+.{digits}f}, {100 * high:+.{digits}f}]"


def run_level(row: dict, lead: str = "; ", trail: str = "") -> str:
    """``lead[+low, +high]trail``: a paired row's run-level interval of the difference (seeds
    resampled), where it has one (3 or more runs); ``""`` otherwise."""
    if "run_difference_low" not in row:
        return ""
    low, high = row["run_difference_low"], row["run_difference_high"]
    return f"{lead}[{low:+.0f}, {high:+.0f}]{trail}"


def seed_list(by_seed: list[dict]) -> str:
    """``s0 +129, s1 -4``: each seed's paired mean difference."""
    return ", ".join(f"{s['seed']} {s['difference']:+.0f}" for s in by_seed)


def pct(value: float, digits: int = 1) -> str:
    """``0.089`` -> ``8.9%``."""
    return f"{100 * value:.{digits}f}%"


def steps(frames: int) -> str:
    """``100000`` -> ``100k`` (env steps as the page writes them)."""
    return f"{frames // 1000}k" if frames % 1000 == 0 else f"{frames / 1000:g}k"


def paragraph_block(text: str) -> str:
    """A ``{% filter paragraph %}`` block: its text wrapped at the page's width, one line
    break after it (the blank line that follows it in the template stays)."""
    return paragraph(" ".join(text.split())) + "\n"


def capitalised(text: str) -> str:
    """The text with its first letter upper-case (a list joined into a sentence)."""
    return text[:1].upper() + text[1:]


FILTERS = {
    "ci": ci,
    "signed_ci": signed_ci,
    "percent_ci": percent_ci,
    "pct": pct,
    "run_level": run_level,
    "seed_list": seed_list,
    "steps": steps,
    "paragraph": paragraph_block,
    "capitalised": capitalised,
}


@cache
def environment(notes_dir: str = "docs/results/notes") -> jinja2.Environment:
    """Templates from the package (``notes/<name>``: the hand-written notes in ``notes_dir``),
    a missing key an error, blocks without stray blank lines."""
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(
            [
                jinja2.PackageLoader("boots_trl.report", "templates"),
                jinja2.PrefixLoader({"notes": jinja2.FileSystemLoader(notes_dir)}),
            ]
        ),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,  # markdown, not HTML
    )
    env.filters.update(FILTERS)
    return env


def render_template(name: str, context: dict, notes_dir: str = "docs/results/notes") -> str:
    """``templates/<name>`` filled with ``context``."""
    return environment(str(notes_dir)).get_template(name).render(**context)
