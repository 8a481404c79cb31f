"""Every ``ris-uav`` command that writes, run twice into one output: the second run is refused in
one line (exit 2) and leaves the first run's files as they were; ``--overwrite`` (or, for the
commands that continue a run, ``--resume``; for ``imitate``, a new ``--out``) is the way on.

The table is checked against the CLI's own command table (``agents.cli.COMMANDS``), so a new
command fails here until it has its case. The budgets are the smallest each command takes.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]
ENERGY = ROOT / "results" / "energy"
PRETRAINED = ROOT / "agents" / "pretrained"
TINY_PPO = ["--params", "n_steps=64", "batch_size=64", "n_epochs=1", "--eval-freq", "64", "--eval-episodes", "1"]

# command -> (argv with OUT for the output folder and MODEL for a tiny T = 60 s policy; the option
# that lets the second run on).
TWICE: dict[str, tuple[list[str], str]] = {
    "train": (
        ["train", "--algo", "ppo", "--n-envs", "1", "--env-kwargs", "T=40", "--timesteps", "64", *TINY_PPO,
         "--no-progress", "--out", "OUT"],
        "--resume",
    ),
    "sweep": (
        ["sweep", "--algo", "ppo", "--seeds", "0", "--timesteps", "64", "--n-envs", "1", "--env-kwargs", "T=40",
         *TINY_PPO, "--out", "OUT"],
        "--resume",
    ),
    "evaluate": (["evaluate", "--model", "MODEL", "--episodes", "2", "--no-progress", "--json", "OUT/e.json"],
                 "--overwrite"),
    "imitate": (
        ["imitate", "--env", "RisUav-v0", "--env-kwargs", "T=60", "--rounds", "1", "--n-envs", "2", "--steps", "8",
         "--epochs", "1", "--out", "OUT"],
        "choose a new --out",  # a clone's folder is never written over
    ),
    "compare": (
        ["compare", "--draws", "2", "--parts", "sweep", "--bits", "1", "--bits-T", "60", "--eps", "0.1",
         "--csi-T", "60", "--jobs", "1", "--out", "OUT"],
        "--overwrite",
    ),
    "figures": (
        ["figures", "--env-kwargs", "objective=energy_efficiency", "--figure", "ee-vs-T", "--scores",
         *(str(ENERGY / f"scores_T{T}_validation.json") for T in (120, 240)), "--out", "OUT"],
        "--overwrite",
    ),
    "reproduce": (["reproduce", "--draws", "2", "--T", "60", "--no-progress", "--out", "OUT"], "--overwrite"),
    "sca-scaling": (["sca-scaling", "--draws", "1", "--N", "40", "--out", "OUT"], "--overwrite"),
    "animate": (["animate", "--model", "MODEL", "--frames", "2", "--out", "OUT/flight.gif"], "--overwrite"),
    "bench": (["bench", "--quick", "--out", "OUT"], "--overwrite"),
    "benchmark": (
        ["benchmark", "--policy", f"paper-T100={PRETRAINED / 'ppo-RisUav-v0.zip'}", "--tasks", "paper-T100",
         "--draws", "2", "--seed-range", "validation", "--reps", "100", "--out", "OUT"],
        "--overwrite",
    ),
}  # fmt: skip
SLOW = {"bench", "benchmark", "compare", "imitate", "reproduce", "sca-scaling", "sweep"}
"""Over ~20 s each on a loaded 2-core machine: run with ``-m slow``."""


def test_every_command_of_the_cli_is_run_twice_here() -> None:
    assert set(TWICE) == set(COMMANDS), f"add a case for {sorted(set(COMMANDS) - set(TWICE))}"


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_safe_load import tiny_model as make

    return make(tmp_path_factory.mktemp("model") / "tiny.zip")


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize(
    "command", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c for c in sorted(TWICE)]
)
def test_a_second_run_into_one_output_is_refused(
    command: str, tmp_path: Path, tiny_model: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    template, way_on = TWICE[command]
    out = tmp_path / "out"
    argv = [a.replace("OUT", str(out)).replace("MODEL", str(tiny_model)) for a in template]
    assert main(argv) == 0, capsys.readouterr().err[-2000:]
    first = _tree(out)
    assert first, f"{command} wrote nothing under --out"
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error: ") and way_on in err[0], err
    assert _tree(out) == first
