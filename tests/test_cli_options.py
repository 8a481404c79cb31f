"""The options every command shares, read one way (issue 32's papercuts): ``--env-kwargs`` as JSON
or ``KEY=VALUE`` in every command, ``train``'s included; a bad count named by its option; one
wording of an unknown id, with a close match; both training backends round ``--timesteps`` up
to whole rollouts and say so in the same line."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from agents.cli import main
from agents.hyperparams import whole_rounds
from ris_uav_env.options import parse_env_kwargs

ROOT = Path(__file__).resolve().parents[1]
PPO = ROOT / "agents" / "pretrained" / "ppo-RisUav-v0.zip"
GENERALIST = ROOT / "agents" / "pretrained" / "ppo-RisUavRandom-v0.zip"


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {argv[0]}: error: "), err
    return err[0]


def test_train_reads_the_json_env_kwargs_that_docs_cli_documents():
    from agents.train import configure, prepare

    parser = argparse.ArgumentParser()
    configure(parser)
    args = parser.parse_args(["--algo", "ppo", "--env-kwargs", '{"T": 60, "phase_bits": 1}', "--timesteps", "64"])
    setup = prepare(args)
    assert setup.env_kwargs == {"T": 60, "phase_bits": 1}
    items = parser.parse_args(["--algo", "ppo", "--env-kwargs", "T=60", "phase_bits=1", "--timesteps", "64"])
    assert prepare(items).env_kwargs == setup.env_kwargs
    assert parse_env_kwargs(['{"T": 60, "phase_bits": 1}']) == setup.env_kwargs


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate", "--model", str(PPO), "--episodes", "-3"], "argument --episodes: -3: must be >= 1"),
        (["evaluate", "--model", str(GENERALIST), "--episodes", "0"], "argument --episodes: 0: must be >= 1"),
        (["train", "--algo", "ppo", "--timesteps", "-5"], "--timesteps -5: must be >= 1"),
        (["train", "--algo", "ppo", "--n-envs", "0"], "--n-envs 0: must be >= 1"),
        (["train", "--algo", "ppo", "--backend", "jax", "--timesteps", "-5"], "--timesteps -5: must be >= 1"),
        (["train", "--algo", "ppo", "--params", "n_steps"], "--params 'n_steps': expected KEY=VALUE"),
        (["train", "--algo", "ppo", "--env-kwargs", "{1"], "--env-kwargs '{1': not a JSON object"),
    ],
)
def test_a_bad_option_is_named_in_its_error(argv, message, capsys, tmp_path):
    out = ["--json", str(tmp_path / "e.json")] if argv[0] == "evaluate" else ["--out", str(tmp_path / "run")]
    assert message in _error(capsys, [*argv, *out])
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--algo", "ppo", "--env", "RisUav-v9"],
        ["bench", "--quick", "--env", "RisUav-v9"],
        ["compare", "--env", "RisUav-v9"],
        ["figures", "--env", "RisUav-v9"],
        ["imitate", "--env", "RisUav-v9"],
        ["evaluate", "--model", str(PPO), "--env", "RisUav-v9"],
    ],
)
def test_an_unknown_id_is_worded_one_way_everywhere_with_its_close_match(argv, capsys, tmp_path):
    extra = ["--json", str(tmp_path / "e.json")] if argv[0] == "evaluate" else ["--out", str(tmp_path / "o")]
    message = _error(capsys, [*argv, *extra])
    assert "--env RisUav-v9: unknown env id (did you mean 'RisUav-v0'?); registered: RisUav-v0, " in message
    assert not any(tmp_path.iterdir())


def test_both_backends_say_how_they_round_timesteps_to_whole_rollouts_in_one_wording():
    from agents.jax_ppo import PPOConfig

    config = PPOConfig(total_timesteps=1000, n_envs=8, n_steps=100)
    rollout, detail = config.n_envs * config.n_steps, f"n_steps x n_envs = {config.n_steps} x {config.n_envs}"
    # JAX: whole rollouts in the total (the committed runs' count), said now; it was silent.
    target, line = whole_rounds(config.total_timesteps, rollout, "rollout", detail, up=False)
    assert config.steps == target == 800 and config.n_updates == 1
    assert line == "--timesteps 1000 rounded down to 800 = 1 rollout of n_steps x n_envs = 100 x 8"
    # SB3's line (tests/test_train_safety.py runs it): the same function, the same words.
    assert whole_rounds(300, 128, "rollout", "n_steps x n_envs = 64 x 2") == (
        384,
        "--timesteps 300 rounded up to 384 = 3 rollouts of n_steps x n_envs = 64 x 2",
    )
    assert whole_rounds(500, 128, "rollout", "x", start=256)[1].endswith("x after the 256 steps resumed")
    assert whole_rounds(1600, rollout, "rollout", detail) == whole_rounds(1600, rollout, "rollout", detail, up=False)
    assert whole_rounds(1600, rollout, "rollout", detail) == (1600, None)


def test_the_jax_backend_prints_its_rounding(tmp_path, capsys, monkeypatch):
    """The line is printed before the run: the trainer is stopped there (no compilation here)."""
    from agents import jax_ppo

    class StopError(Exception):
        pass

    def stop(*args, **kwargs):
        raise StopError

    monkeypatch.setattr(jax_ppo, "make_train", stop)
    argv = ["train", "--algo", "ppo", "--backend", "jax", "--timesteps", "1000", "--n-envs", "8"]
    with pytest.raises(StopError):
        main([*argv, "--params", "n_steps=100", "n_minibatches=4", "--out", str(tmp_path / "run")])
    assert "--timesteps 1000 rounded down to 800 = 1 rollout of n_steps x n_envs = 100 x 8" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "prefix", "message"),
    [
        (["trian"], "ris-uav", "invalid choice: 'trian' (choose from 'train', "),
        (
            ["train", "--algo", "ppp"],
            "ris-uav train",
            "argument --algo: invalid choice: 'ppp' (choose from 'ppo', 'sac')",
        ),
    ],
)
def test_a_bad_choice_gets_its_close_match(argv, prefix, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"{prefix}: error: ") and message in line, line
    assert line.endswith(f"(did you mean {'train' if argv == ['trian'] else 'ppo'!r}?) (see --help)"), line
