"""Repository rules a newcomer relies on: the README's test command is what CI runs, and
recipes are thin entry points that import no other recipe."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    command = next(line for line in ci.splitlines() if "pytest" in line and "venv" in line)
    assert command.strip() in (ROOT / "README.md").read_text()


def test_recipes_are_thin_and_import_no_recipe():
    for recipe in (ROOT / "recipes").glob("*.py"):
        text = recipe.read_text()
        assert len(text.splitlines()) <= 150, recipe.name
        assert not re.search(r"import_script|spec_from_file_location|from recipes|_recipe\(", text)
        assert "boots_trl" in text, recipe.name


def test_the_library_uses_no_private_torch_inductor_omegaconf_or_torchrl_api():
    """Private APIs break on an upgrade: none in boots_trl/ or envs/ (bench/ may experiment).
    torch._dynamo's config / exceptions are the one allowance (torch documents them for
    compile troubleshooting and has no public equivalent)."""
    private = re.compile(
        r"torch\._inductor|\._set_flag\(|\._get_node\(|\._get_flag\(|\._writer\b|\._sampler\b"
        r"|\._storage\b"
    )
    found = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for folder in ("boots_trl", "envs")
        for path in sorted((ROOT / folder).rglob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if private.search(line)
    ]
    assert not found, "\n".join(found)
