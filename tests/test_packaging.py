"""The wheel ships every library package, with `envs/` as `boots_trl.envs`; README matches CI."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def package_dirs() -> set[str]:
    """Import names of every folder with an __init__.py under boots_trl/ and envs/."""
    names = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "boots_trl").rglob("__init__.py")
    }
    names |= {
        ".".join(("boots_trl", *p.parent.relative_to(ROOT).parts))
        for p in (ROOT / "envs").rglob("__init__.py")
    }
    return names


def test_wheel_contains_every_package_and_maps_envs(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path), str(ROOT)],
        check=True, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("boots_trl-*.whl")
    files = set(zipfile.ZipFile(wheel).namelist())
    shipped = {
        name.rsplit("/", 1)[0].replace("/", ".") for name in files if name.endswith("__init__.py")
    }
    assert package_dirs() <= shipped, f"missing from pyproject packages: {package_dirs() - shipped}"
    assert "boots_trl/envs/piecewise_env.py" in files
    assert not any(name.startswith("envs/") for name in files)
    # the wheel imports on its own: unpack and import boots_trl.envs from there only
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = "import boots_trl.envs as e, sys; print(e.__file__); e.paper_semi_rand_mdp()"
    out = subprocess.run(
        [sys.executable, "-S", "-c", f"import sys; sys.path[:0] = [{str(target)!r}] + "
         f"[p for p in {sys.path!r} if 'site-packages' in p]; {code}"],
        check=True, capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert out.stdout.strip().startswith(str(target))


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text().splitlines()
    commands = [line.strip() for line in readme[:12] if line.startswith("    python3 -m venv")]
    assert len(commands) == 2, "README's first lines must give the demo and the test command"
    demo, tests = commands
    assert "recipes/" in demo and "pytest" in tests
    assert tests.replace(" -q ", " ").rstrip() in (ROOT / ".ci" / "run").read_text().replace(
        " -q ", " "
    )
