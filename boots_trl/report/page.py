"""The results page, generated: ``docs/results.md`` rendered from the data files under
``docs/results/`` through the section registry and its templates, never typed by hand.

``render(results_dir)`` returns the page; ``run(cfg)`` writes it and redraws the figures that
come from data, or (``check=true``) compares it with the committed page and names the first
line that differs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from boots_trl.config import ConfigError, check_output_path
from boots_trl.report.data import load_results, stale_summaries
from boots_trl.report.registry import SECTIONS
from boots_trl.report.templating import render_template


@dataclass(frozen=True)
class ReportConfig:
    """Where the data files, the page and the figures are; ``check``: compare, write nothing."""

    results_dir: str = "docs/results"
    page: str = "docs/results.md"
    figures_dir: str = "docs/figures"
    check: bool = False
    figures: bool = True  # redraw the figures drawn from data (off: the page only)


def validate(cfg: ReportConfig) -> ReportConfig:
    """The results folder must exist and hold data files."""
    folder = Path(cfg.results_dir)
    if not folder.is_dir() or not any(folder.glob("*.json")):
        raise ConfigError(f"results_dir={cfg.results_dir}: no data files (*.json) there")
    if cfg.check and not Path(cfg.page).is_file():
        raise ConfigError(f"check=true: page={cfg.page} does not exist")
    if not cfg.check:  # the page and the figures are regenerated (they hold no data)
        check_output_path(cfg.page, "page", kind="file")
        if cfg.figures:
            check_output_path(cfg.figures_dir, "figures_dir")
    return cfg


def render(results_dir: str | Path, figures_dir: str = "docs/figures") -> str:
    """The whole results page from the data files."""
    results = load_results(results_dir)
    notes = str(Path(results_dir) / "notes")
    where = {"results_dir": str(results_dir),
             "figures": str(figures_dir).removeprefix("docs/")}  # fmt: skip
    sections = []
    for section in SECTIONS:
        context = section.context(results, where)
        if context is not None:
            sections.append(render_template(section.template, context, notes))
    return render_template("page.md.j2", {"sections": sections}, notes)


def first_difference(expected: str, actual: str) -> str | None:
    """``None`` when equal, else the first differing line of the two texts, numbered."""
    old, new = actual.splitlines(), expected.splitlines()
    for number, (a, b) in enumerate(zip(old, new, strict=False), start=1):
        if a != b:
            return f"line {number}: the page has\n  {a}\nthe data give\n  {b}"
    if len(old) != len(new):
        return f"the page has {len(old)} lines, the data give {len(new)}"
    return None


def check(cfg: ReportConfig, page: str) -> None:
    """Fail, naming the first difference, unless the committed page and the stored summaries
    are what the data give."""
    stale = stale_summaries(load_results(cfg.results_dir), cfg.results_dir)
    if stale is not None:  # the page is computed from rows: a summary edited would pass
        raise ConfigError(
            f"{stale}: the data file's summary is not what its rows give; regenerate it "
            "(rerun or merge the ablation)"
        )
    difference = first_difference(page, Path(cfg.page).read_text())
    if difference is not None:
        raise ConfigError(
            f"{cfg.page} differs from what {cfg.results_dir} gives ({difference}); "
            "regenerate it with `python recipes/report.py`"
        )


def run(cfg: ReportConfig) -> dict:
    """Write (or, with ``check``, compare) the page; redraw the data figures."""
    from boots_trl.report.figures import draw_figures

    cfg = validate(cfg)
    page = render(cfg.results_dir, cfg.figures_dir)
    if cfg.check:
        check(cfg, page)
        return {"page": cfg.page, "checked": True, "figures": []}
    Path(cfg.page).write_text(page)
    figures = draw_figures(cfg.results_dir, cfg.figures_dir) if cfg.figures else []
    return {"page": cfg.page, "checked": False, "figures": [str(f) for f in figures]}
