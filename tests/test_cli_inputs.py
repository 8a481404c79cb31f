"""Bad input to the ``ris-uav`` commands is one line on stderr and exit status 2 (issue 36): a
record of another family or an empty one, a negative seed, a variant evaluation given two
variants, and an unknown env argument in every command that takes ``--env-kwargs`` (found
from the CLI's own parser, so a new command is covered)."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
PRETRAINED = ROOT / "agents" / "pretrained"
PPO = str(PRETRAINED / "ppo-RisUav-v0.zip")
SWEEP = str(ROOT / "results" / "variants" / "variants.json")


def _one_line(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error: "), err
    return err[0]


@pytest.mark.parametrize("record", ["variants", "empty", "list"])
def test_figures_given_another_familys_record_or_an_empty_one_is_one_line(record, tmp_path, capsys):
    path = tmp_path / "record.json"
    path.write_text({"variants": Path(SWEEP).read_text(), "empty": "{}", "list": "[]"}[record])
    out = tmp_path / "out"
    argv = ["figures", "--env", "RisUavMultiUser-v0", "--baselines", str(path), "--out", str(out)]
    assert main(argv) == 2
    assert str(path) in _one_line(capsys, "figures")
    assert not out.exists()


@pytest.mark.parametrize("record", ["variants", "empty"])
@pytest.mark.parametrize("option", [["--figure", "ee-vs-T", "--scores"], ["--figure", "draw", "--agents"]])
def test_energy_figures_given_another_familys_record_or_an_empty_one_is_one_line(record, option, tmp_path, capsys):
    path = tmp_path / "record.json"
    path.write_text({"variants": Path(SWEEP).read_text(), "empty": "{}"}[record])
    out = tmp_path / "out"
    argv = ["figures", "--env-kwargs", "objective=energy_efficiency", *option, str(path), "--out", str(out)]
    assert main(argv) == 2
    assert f"{path}: not a" in _one_line(capsys, "figures")
    assert not any(out.rglob("*.png"))


def test_animate_refuses_a_negative_seed(tmp_path, capsys):
    out = tmp_path / "flight.gif"
    assert main(["animate", "--seed", "-1", "--out", str(out)]) == 2
    assert "--seed -1: expected a non-negative integer" in _one_line(capsys, "animate")
    assert not out.exists()


def test_evaluate_of_two_variants_at_once_is_one_line(tmp_path, capsys):
    out = tmp_path / "e.json"
    argv = ["evaluate", "--model", str(PRETRAINED / "ppo-RisUav-v0-bits1.zip"), "--env-kwargs", "phase_bits=1"]
    argv += ["csi_error=0.1", "--episodes", "2", "--json", str(out)]
    assert main(argv) == 2
    # No setting serves a b-bit RIS set on an estimate of RisUav-v0 (``baselines.settings``).
    assert "no setting of these env kwargs serves phase=bits+csi" in _one_line(capsys, "evaluate")
    assert not out.exists()


# command -> its arguments besides --env-kwargs, OUT the output folder: the least each takes.
ENV_KWARGS = {
    "animate": ["--out", "OUT/f.gif"],
    "compare": ["--out", "OUT"],
    "evaluate": ["--model", PPO, "--json", "OUT/e.json"],
    "figures": ["--sweep", SWEEP, "--model", PPO, "--name", "p", "--out", "OUT"],
    "imitate": ["--env", "RisUav-v0", "--out", "OUT"],
    "sweep": ["--algo", "ppo", "--seeds", "0", "--timesteps", "64", "--eval-freq", "64", "--out", "OUT"],
    "train": ["--algo", "ppo", "--out", "OUT"],
}


def test_every_command_taking_env_kwargs_is_here():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    taking = {
        name
        for name, command in sub.choices.items()
        if any("--env-kwargs" in a.option_strings for a in command._actions)
    }
    assert taking == set(ENV_KWARGS)


@pytest.mark.parametrize("command", sorted(ENV_KWARGS))
def test_an_unknown_env_argument_is_refused_by_every_command(command, tmp_path, capsys):
    out = tmp_path / "out"
    argv = [command, *(a.replace("OUT", str(out)) for a in ENV_KWARGS[command]), "--env-kwargs", "foo=1"]
    assert main(argv) == 2
    assert "foo" in _one_line(capsys, command)
    assert not out.exists() or not any(out.rglob("*"))
