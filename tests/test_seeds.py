"""The three seed ranges (``ris_uav_env.seeds``): disjoint, and the test range is read only by
the final scoring commands, never by training or by a choice."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from ris_uav_env import seeds
from ris_uav_env.seeds import TEST, TRAINING, VALIDATION


def test_the_ranges_are_disjoint_and_the_test_range_is_new() -> None:
    spans = [TRAINING, VALIDATION, TEST]
    for i, a in enumerate(spans):
        for b in spans[i + 1 :]:
            assert not set(a) & set(b)
    assert (TRAINING.start, TRAINING.stop, VALIDATION.start, VALIDATION.stop) == (0, 10_000, 10_000, 30_000)
    # Every seed any earlier run read (training < 10000, evaluation 10000+, "held-out" 20000+) is validation or below.
    assert TEST.start >= VALIDATION.stop and len(TEST) == 10_000


def test_seed_functions_stay_in_their_range() -> None:
    assert seeds.validation_seeds(3) == [10_000, 10_001, 10_002]
    assert seeds.test_seeds(2, first=5) == [1_000_005, 1_000_006]
    assert set(seeds.test_seeds(len(TEST))) == set(TEST)
    assert seeds.scored_seeds("validation", 2) == seeds.validation_seeds(2)
    assert seeds.scored_seeds("test", 2) == seeds.test_seeds(2)
    for bad in (
        lambda: seeds.test_seeds(0),
        lambda: seeds.test_seeds(2, len(TEST) - 1),
        lambda: seeds.test_seeds(1, -1),
    ):
        with pytest.raises(ValueError, match="test draws"):
            bad()
    with pytest.raises(ValueError, match="validation draws"):
        seeds.validation_seeds(len(VALIDATION) + 1)
    with pytest.raises(ValueError, match="seed range"):
        seeds.scored_seeds("held-out", 2)
    seeds.check_training_seeds(0, len(TRAINING))
    for first, count in ((TRAINING.stop - 2, 8), (-1, 2), (VALIDATION.start, 1), (TEST.start, 1), (0, 0)):
        with pytest.raises(ValueError, match="training seeds"):
            seeds.check_training_seeds(first, count)


def test_check_not_test_refuses_any_test_seed(tmp_path: Path) -> None:
    seeds.check_not_test([*TRAINING[:3], *VALIDATION[-3:], TEST.start - 1, TEST.stop], "a stage choice")
    with pytest.raises(ValueError, match=r"a stage choice would read the test seeds 1000007 \.\. 1000007"):
        seeds.check_not_test([10_000, TEST.start + 7], "a stage choice")
    # The learning curves behind ris-uav sweep's choice of hyperparameters: refused before any solve.
    from agents.curves import sca_rates

    with pytest.raises(ValueError, match="learning curves"):
        sca_rates(seeds.test_seeds(2), {}, tmp_path / "cache.json")
    assert not (tmp_path / "cache.json").exists()


def test_the_training_time_evaluation_reads_validation_seeds(monkeypatch, tmp_path: Path) -> None:
    """``ris-uav train``'s periodic evaluation, which picks the best model (early stopping),
    draws validation seeds; its callback refuses test seeds."""
    from agents import train

    class CapturedError(Exception):
        pass

    seen: dict[str, list[int]] = {}

    def capture(eval_env, *, seeds, **kw):  # stands in for HeldOutEval
        seen["seeds"] = seeds
        raise CapturedError

    monkeypatch.setattr(train, "HeldOutEval", capture)
    argv = ["--algo", "ppo", "--env-kwargs", "T=60", "--timesteps", "64", "--params", "n_steps=32", "batch_size=32"]
    argv += ["--eval-episodes", "7", "--out", str(tmp_path / "run"), "--no-progress"]
    parser = argparse.ArgumentParser()
    train.configure(parser)
    with pytest.raises(CapturedError):
        train.run(parser.parse_args(argv))
    assert seen["seeds"] == seeds.validation_seeds(7) and set(seen["seeds"]) <= set(VALIDATION)
    monkeypatch.undo()
    with pytest.raises(ValueError, match=r"training-time evaluation .* test seeds"):
        train.HeldOutEval(None, seeds=seeds.test_seeds(2), out=tmp_path, metadata={}, clock=None)


@pytest.mark.parametrize("seed", ["1000000", "9999"])
def test_train_refuses_training_seeds_outside_the_training_range(seed: str, tmp_path: Path, capsys) -> None:
    from agents.cli import main

    argv = ["train", "--algo", "ppo", "--seed", seed, "--n-envs", "2", "--timesteps", "64"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    assert "training seeds must lie in [0, 10000)" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("seed", "rounds", "draws"), [("1000000", "1", "4"), ("9990", "2", "8"), ("10000", "1", "1")])
def test_multiuser_imitation_refuses_draws_outside_training(seed, rounds, draws, tmp_path: Path, capsys) -> None:
    from agents.cli import main

    argv = ["imitate", "--env", "RisUavMultiUser-v0", "--seed", seed, "--rounds", rounds, "--draws", draws]
    argv += ["--out", str(tmp_path / "m")]
    assert main(argv) == 2
    assert "training seeds must lie in [0, 10000)" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()


def test_imitation_labels_training_draws_only(monkeypatch) -> None:
    """``agents.imitation.collect`` resets its vector env on a block of training seeds."""
    import numpy as np

    from agents.imitation import collect
    from ris_uav_env.vector import RisUavRandomVectorEnv

    vec = RisUavRandomVectorEnv(num_envs=3)
    firsts: list[int] = []
    reset = vec.reset

    def recording_reset(*, seed=None, **kw):
        firsts.append(seed)
        return reset(seed=seed, **kw)

    monkeypatch.setattr(vec, "reset", recording_reset)
    rng = np.random.default_rng(0)
    for _ in range(5):
        collect(vec, lambda obs, label: label, 1, rng, 0.0)
    assert len(firsts) == 5
    for first in firsts:
        assert TRAINING.start <= first and first + vec.num_envs <= TRAINING.stop


class _CapturedError(Exception):
    """Raised by a stand-in once it has seen the seeds a command would score."""


def _capture(seen: list, position: int):
    def stand_in(*args, **kwargs):
        seen.append(args[position])
        raise _CapturedError

    return stand_in


PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"


@pytest.mark.parametrize(
    ("argv", "target", "position"),
    [
        (["evaluate", "--model", "ppo-RisUav-v0.zip"], "agents.evaluate.compare_seed", 1),
        (["evaluate", "--model", "ppo-RisUavMultiUser-v0-T200.zip"], "agents.evaluate.evaluate_schedule", 4),
        (["evaluate", "--model", "ppo-RisUav-v0-bits2.zip"], "agents.evaluate.draw_flight", 1),
        (
            ["evaluate", "--model", "ppo-RisUav-v0.zip", "--env-kwargs", "csi_error=0.1"],
            "agents.evaluate.draw_flight",
            1,
        ),
        (["evaluate", "--model", "ppo-RisUavRandom-v0.zip"], "agents.instances.run_instances", 1),
    ],
)
def test_scoring_commands_default_to_the_test_range(argv, target, position, monkeypatch, tmp_path: Path) -> None:
    """What each final scoring command flies by default: test draws (and, with
    ``--seed-range validation``, validation draws to choose on)."""
    import importlib

    from agents.cli import build_parser

    module, name = target.rsplit(".", 1)
    seen: list = []
    monkeypatch.setattr(importlib.import_module(module), name, _capture(seen, position))
    argv = [argv[0], "--model", str(PRETRAINED / argv[2]), *argv[3:]]
    out = ["--json", str(tmp_path / "e.json")]
    for extra, expected in (([], TEST), (["--seed-range", "validation"], VALIDATION)):
        args = build_parser().parse_args([*argv, *out, *extra, "--no-progress"])
        with pytest.raises(_CapturedError):
            importlib.import_module(args._module).run(args)
        drawn = seen.pop()
        drawn = [drawn] if isinstance(drawn, int) else list(drawn)
        assert drawn and set(drawn) <= set(expected), (argv, extra, drawn[:3])
