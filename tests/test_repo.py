"""Repository rules a newcomer relies on: the README's test command is what CI runs, and
recipes are thin entry points that import no other recipe."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_recipes_are_thin_and_import_no_recipe():
    for recipe in (ROOT / "recipes").glob("*.py"):
        text = recipe.read_text()
        assert len(text.splitlines()) <= 150, recipe.name
        assert not re.search(r"import_script|spec_from_file_location|from recipes|_recipe\(", text)
        assert "boots_trl" in text, recipe.name


# the one module that subclasses TorchRL's SACLoss through its internals (its docstring says
# why; tests/agents/test_sac.py gates it on the TorchRL version it was checked against)
TORCHRL_INTERNALS = "boots_trl/agents/sac_loss.py"


def test_the_library_uses_no_private_torch_inductor_omegaconf_or_torchrl_api():
    """Private APIs break on an upgrade: none in boots_trl/ or envs/ (bench/ may experiment),
    torch._dynamo's config and exceptions included, TorchRL's loss internals outside the one
    module that needs them."""
    private = re.compile(
        r"torch\._inductor|torch\._dynamo|\._set_flag\(|\._get_node\(|\._get_flag\("
        r"|\._writer\b|\._sampler\b|\._storage\b|\._vmap_qnetwork|\._make_vmap|\._version\b"
        r"|\._compute_target_v2|\._maybe_get_priority_weight|\._reduce_loss|\._step\("
    )
    found = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for folder in ("boots_trl", "envs")
        for path in sorted((ROOT / folder).rglob("*.py"))
        if path.relative_to(ROOT).as_posix() != TORCHRL_INTERNALS
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if private.search(line)
    ]
    assert not found, "\n".join(found)


def test_a_recipe_checks_its_config_before_importing_torch():
    """``--help`` and a bad override answer before torch / TorchRL / gymnasium load (about a
    second instead of ~8), for every recipe: the configs, their validation and the layouts are
    torch-free."""
    import subprocess
    import sys

    heavy = ("torch", "torchrl", "tensordict", "gymnasium", "mujoco")
    probe = (
        "import runpy, sys\n"
        "sys.argv = ['{recipe}', {argv}]\n"
        "try:\n"
        "    runpy.run_path('recipes/{recipe}.py', run_name='__main__')\n"
        "except SystemExit as stop:\n"
        "    print('exit', stop.code)\n"
        f"print('loaded', sorted(m for m in {heavy!r} if m in sys.modules))\n"
    )
    training = (
        ("'--help'", "0", "== Config =="),
        ("'sac.lr=-1'", "2", "error: sac.lr must be > 0, got -1"),
        ("'env=humanoid', 'agent_ignored_groups=[nope]'", "2", "no observation groups"),
    )
    cases = {
        **dict.fromkeys(("sac_boots", "mbsac_boots", "mbpo_boots"), training),
        "toy_boots": (("'--help'", "0", "== Config =="), ("'boots_k=[0]'", "2", "boots_k")),
        "q_complexity": (("'workers=0'", "2", "error: workers must be >= 1"),),
        "boots_ablation": (("'episodes=0'", "2", "error: episodes must be >= 1"),),
        "training_curves": (("'window=0'", "2", "error: runs=[...] must name at least one"),),
        "report": (("'--help'", "0", "== Config =="),),
    }
    for recipe, checks in cases.items():
        for argv, code, message in checks:
            run = subprocess.run(
                [sys.executable, "-c", probe.format(recipe=recipe, argv=argv)],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=120,
            )
            out = run.stdout + run.stderr
            assert f"exit {code}" in out and message in out, (recipe, argv, out[-2000:])
            assert "loaded []" in out, (recipe, argv, out[-500:])
