"""The results page from data and templates: ``render``, ``run`` (``recipes/report.py``).

Each data file under ``docs/results/`` declares its ``kind``; :mod:`.registry` maps kinds to
sections, each a ``context(results, where)`` (numbers and computed readings) and a Jinja2
template under ``templates/`` (the prose, the tables and each verdict's rule); hand-written
judgements live in ``docs/results/notes/``; figures come from :mod:`.figures`."""

from boots_trl.report.page import ReportConfig, first_difference, render, run, validate

__all__ = ["ReportConfig", "first_difference", "render", "run", "validate"]
