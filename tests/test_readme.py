"""The README as a newcomer meets it: every Python block runs pasted alone, the page stays a front
page, and its test command is the one CI runs."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ris_uav_env

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"^```python\n(.*?)^```$", README, flags=re.DOTALL | re.MULTILINE)
# A block that imports a layer above the core needs that layer's extra (the core-only CI step has none).
EXTRA_OF = {"baselines": "cvxpy", "agents": "stable_baselines3"}


def test_readme_has_python_blocks() -> None:
    assert len(BLOCKS) >= 3, "the quick start lost its Python blocks"


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=[f"block{i + 1}" for i in range(len(BLOCKS))])
def test_readme_block_runs_alone(index: int) -> None:
    """Each block in a fresh interpreter, from the checkout's root, with nothing defined before it."""
    code = BLOCKS[index]
    for layer, needs in EXTRA_OF.items():
        if re.search(rf"^\s*(from|import) {layer}\b", code, flags=re.MULTILINE) and not importlib.util.find_spec(needs):
            pytest.skip(f"needs the {layer} extra ({needs})")
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "OMP_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, f"README block {index + 1} failed alone:\n{code}\n{done.stderr}"
    assert done.stdout.strip(), f"README block {index + 1} printed nothing"
    assert "nan" not in done.stdout.lower(), done.stdout


def test_readme_is_a_front_page() -> None:
    assert len(README.splitlines()) <= 250
    assert "![A flight](docs/assets/flight.gif)" in README
    for env_id in ("RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0"):
        assert f"`{env_id}`" in README, env_id


def test_readme_test_command_is_what_ci_runs() -> None:
    """`.ci/run`'s first command is the README's second bash block, verbatim."""
    bash = re.findall(r"^```bash\n(.*?)^```$", README, flags=re.DOTALL | re.MULTILINE)
    test_command = bash[1].strip()
    assert test_command.endswith("&& pytest -q")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    commands = [line for line in ci if line.strip() and not line.startswith(("#", "set ", "cd "))]
    assert commands[0] == test_command


def test_citation_and_license_match_the_package() -> None:
    """CITATION.cff cites this version and the seed paper; LICENSE is the MIT text pyproject names."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    citation = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf"^version: {re.escape(project['version'])}$", citation, flags=re.MULTILINE)
    assert project["version"] == ris_uav_env.__version__
    assert "IEEE Wireless Communications Letters" in citation and "references:" in citation
    assert project["license"] == "MIT" and "LICENSE" in project["license-files"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License\n\nCopyright (c) 2026 the ris-uav-env authors\n")
    assert (ROOT / "CHANGELOG.md").read_text().count(f"## [{project['version']}]") == 1
