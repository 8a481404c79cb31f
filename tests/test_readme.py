"""The README as a newcomer meets it: every Python block runs pasted alone, the page stays a front
page, and its test command is the one CI runs."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ris_uav_env

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
# A block that imports a layer above the core needs that layer's extra (the core-only CI step has none).
EXTRA_OF = {"baselines": "cvxpy", "agents": "stable_baselines3"}
# An error at the prompt ends the session with this status (the prompt itself goes on after an error).
ERROR_EXIT = 3
EXIT_ON_ERROR = (
    '__import__("sys").excepthook = lambda *e: '
    f'(__import__("sys").__excepthook__(*e), __import__("os")._exit({ERROR_EXIT}))'
)


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)


BLOCKS = python_blocks(README)
# The README's blocks each pasted into a fresh prompt; a tutorial's blocks one after another into one prompt.
SESSIONS = [(f"README block {i + 1}", [block]) for i, block in enumerate(BLOCKS)]
SESSIONS += [(f"docs/tutorials/{path.name}", python_blocks(path.read_text())) for path in TUTORIALS]
SESSIONS = [(name, blocks) for name, blocks in SESSIONS if blocks]


def _needs_torch(blocks: list[str]) -> bool:
    return any(re.search(r"^\s*(from|import) agents\b", block, flags=re.MULTILINE) for block in blocks)


def paste(blocks: list[str]) -> subprocess.CompletedProcess:
    """Type ``blocks`` into ``python -i`` line by line, Enter after each block, from the checkout's root, as a
    user pasting them into the prompt: a blank line ends a compound statement there, and an indented line
    after it is an error."""
    lines = [EXIT_ON_ERROR]
    for block in blocks:
        lines += [*block.rstrip("\n").split("\n"), ""]
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "OMP_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }
    return subprocess.run(
        [sys.executable, "-i", "-q"],
        input="\n".join(lines) + "\n",
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_readme_has_python_blocks() -> None:
    assert len(BLOCKS) >= 3, "the quick start lost its Python blocks"
    assert any(name.startswith("docs/tutorials/") for name, _ in SESSIONS), "the tutorials lost their Python blocks"


@pytest.mark.parametrize(
    "name, blocks",
    [pytest.param(n, b, marks=[pytest.mark.slow] if _needs_torch(b) else []) for n, b in SESSIONS],
    ids=[name for name, _ in SESSIONS],
)
def test_blocks_run_pasted_into_the_prompt(name: str, blocks: list[str]) -> None:
    """Every Python block of the README and the tutorials, pasted into the interactive prompt with nothing
    defined before it (a tutorial's blocks in order), runs without an error and prints no NaN."""
    for layer, needs in EXTRA_OF.items():
        pattern = rf"^\s*(from|import) {layer}\b"
        if any(re.search(pattern, b, flags=re.MULTILINE) for b in blocks) and not importlib.util.find_spec(needs):
            pytest.skip(f"needs the {layer} extra ({needs})")
    done = paste(blocks)
    assert done.returncode == 0, f"{name} failed pasted into the prompt:\n{done.stderr[-3000:]}"
    assert "Error" not in done.stderr and "Traceback" not in done.stderr, done.stderr[-3000:]
    if name.startswith("README"):
        assert done.stdout.strip(), f"{name} printed nothing"
    assert "nan" not in done.stdout.lower(), done.stdout


def test_paste_fails_on_a_loop_without_its_blank_line() -> None:
    """The check can fail: a statement right after a loop is a syntax error at the prompt."""
    done = paste(["for i in range(2):\n    x = i\nprint(x)"])
    assert done.returncode == ERROR_EXIT and "SyntaxError" in done.stderr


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


def test_ci_runs_the_slow_tier_and_the_pins_under_other_kernels() -> None:
    """`pytest -q` is the fast tier (slow deselected, the 15 slowest durations printed); `.ci/run` runs the slow
    tier after it, and the pinned and record-comparing tests (every one of them a test that exists) under
    torch's generic kernels, another OpenBLAS core type and NumPy without AVX-512."""
    addopts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["addopts"]
    assert "-m 'not slow'" in addopts and "--durations=15" in addopts
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^tier -q -m slow$", ci, flags=re.MULTILINE)
    pinned = re.search(r"^PINNED=\((.*?)^\)$", ci, flags=re.DOTALL | re.MULTILINE).group(1).split()
    for node in pinned:
        path, _, name = node.partition("::")
        assert (ROOT / path).is_file(), node
        assert not name or f"def {name}(" in (ROOT / path).read_text(), node
    kernels = ("ATEN_CPU_CAPABILITY=default", "OPENBLAS_CORETYPE=Haswell", 'NPY_DISABLE_CPU_FEATURES="$NO_AVX512"')
    for variable in kernels:
        assert f'\n{variable} tier -q -m "" "${{PINNED[@]}}"\n' in ci, variable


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


PAPER_RECORD = ROOT / "results" / "test-range" / "paper" / "evaluation.json"
OUTPUT_OPTIONS = {"--json", "--plot", "--out"}  # where a command writes, not what it computes
TIMES = ROOT / "results" / "readme_times" / "times.json"


def _main_command() -> list[str]:
    """The README's main command (its first bash block, after the install) as ``ris-uav`` arguments."""
    bash = re.findall(r"^```bash\n(.*?)^```$", README, flags=re.DOTALL | re.MULTILINE)
    words = shlex.split(bash[0].strip().rpartition(" && ")[2])
    assert words[0] == "ris-uav"
    return words[1:]


def _computing(words: list[str]) -> list[str]:
    """``words`` without the options that only say where to write, nor ``--no-progress``."""
    kept, skip = [], False
    for word in words:
        if skip:
            skip = False
        elif word in OUTPUT_OPTIONS:
            skip = True
        elif word != "--no-progress":
            kept.append(word)
    return kept


def _readme_row(label: str) -> list[str]:
    row = next(line for line in README.splitlines() if line.startswith(f"| {label} |"))
    return [cell.strip() for cell in row.strip("|").split("|")]


def test_the_main_command_is_the_committed_record_of_the_readme_table() -> None:
    """The README's main command computes what the committed record of its PPO and SAC rows computed (the
    same models, names and draws), and those rows show that record's numbers."""
    record = json.loads(PAPER_RECORD.read_text())
    assert _computing(_main_command()) == _computing(shlex.split(record["command"])[3:])
    seeds = record["seeds"]
    assert f"each scored once on {len(seeds)} test draws" in README
    assert f"seeds {seeds[0]}-{seeds[-1]}" in README
    heuristic = record["summary"]["HT/PB"]["ratio_to_sca_mean"]
    for name in ("PPO", "SAC"):
        s = record["summary"][name]
        low, high = s["ratio_to_sca_ci95"]
        cells = _readme_row(f"{name}, `RisUav-v0`")
        assert cells[2] == f"{s['ratio_to_sca_mean']:.4f} ({low:.4f}-{high:.4f})", cells
        assert cells[3] == f"HT/PB {heuristic:.4f}", cells


@pytest.mark.slow
def test_the_main_command_prints_the_readme_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Run the README's main command: it prints the README's PPO, SAC and HT/PB ratios (95% CIs included)."""
    from agents.cli import main

    assert main([*_main_command(), "--json", str(tmp_path / "evaluation.json"), "--no-progress"]) == 0
    printed = {
        cells[0]: cells[2]
        for line in capsys.readouterr().out.splitlines()
        if line.startswith("| ") and len(cells := [c.strip() for c in line.strip("|").split("|")]) > 2
    }
    for name in ("PPO", "SAC"):
        assert printed[name] == _readme_row(f"{name}, `RisUav-v0`")[2]
    assert f"HT/PB {printed['HT/PB'].split()[0]}" == _readme_row("PPO, `RisUav-v0`")[3]


def test_the_quoted_times_are_measured() -> None:
    """Every time the README quotes for a command is the one results/readme_times/measure.py measured for it,
    and the README names the record; the record ran the README's commands as they stand."""
    record = json.loads(TIMES.read_text())
    sys.path.insert(0, str(TIMES.parent))
    try:
        from measure import readme_commands
    finally:
        sys.path.remove(str(TIMES.parent))
    commands = readme_commands()
    assert "results/readme_times/times.md" in README
    for row in record["rows"]:
        assert row["command"] == commands[row["name"]], row["name"]
        assert f"{round(row['wall_s'])} s" in README, f"the README does not quote {row['name']}'s {row['wall_s']} s"
    flat = " ".join(README.split())
    fast = next(row for row in record["rows"] if row["name"] == "fast-tier")
    passed = re.search(r"(\d+) passed", fast["last_line"])
    assert passed and f"`pytest -q` is the fast tier, {passed.group(1)} tests" in flat
    assert "results/readme_times/ci.md" in README and (TIMES.parent / "ci.md").is_file()
