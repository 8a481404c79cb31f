"""``ris-uav evaluate`` on a RisUavRandom-v0 policy (the "instances" family, ``agents.instances``): a
smoke run with a tiny PPO writes every output."""

import argparse
import json
from pathlib import Path

import pytest

from agents import instances, reproduce
from agents.cli import COMMANDS, main
from agents.train import main as train_main
from ris_uav_env import seeds
from ris_uav_env.phases import draw_flight
from ris_uav_env.scenario import Scenario


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One PPO rollout on the random env: n_steps * n_envs = 256 steps.
    runs = tmp_path_factory.mktemp("runs")
    out = runs / "gen"
    hyperparams = runs / "ppo.yml"
    hyperparams.write_text(
        "RisUavRandom-v0:\n  policy: 'MlpPolicy'\n  normalize: true\n"
        "  policy_kwargs: 'dict(net_arch=dict(pi=[16], vf=[16]))'\n"
    )
    argv = ["--algo", "ppo", "--env", "RisUavRandom-v0", "--n-envs", "2", "--out", str(out)]
    argv += ["--hyperparams", str(hyperparams)]
    argv += ["--timesteps", "256", "--params", "n_steps=128", "batch_size=64", "--eval-freq", "100000"]
    argv += ["--eval-episodes", "1", "--checkpoint-freq", "100000", "--no-progress"]
    assert train_main(argv) == 0
    return out / "model.zip"


def _evaluate(model: Path, out: Path, *argv: str) -> int:
    """The exit status of ``ris-uav evaluate``: what ``main`` returns, or what its parser exits with."""
    try:
        return main(["evaluate", "--model", str(model), *argv, "--json", str(out / "evaluation.json"), "--no-progress"])
    except SystemExit as exc:
        return int(exc.code)


def test_registered_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert COMMANDS["evaluate"][0] == "agents.evaluate" and "generalist" not in COMMANDS
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--help"])
    assert exit_info.value.code == 0
    assert "--paper-draws" in capsys.readouterr().out


@pytest.mark.slow
def test_smoke_run_writes_valid_outputs(tiny_model: Path, tmp_path: Path) -> None:
    argv = ["--episodes", "2", "--paper-draws", "1", "--paper-T", "60"]
    argv += ["--jobs", "2", "--worst", "2", "--sca-max-iter", "5"]
    assert _evaluate(tiny_model, tmp_path, *argv) == 0
    for name in ("evaluation.json", "summary.md", "ratio_hist.png", "worst_trajectories.png"):
        assert (tmp_path / name).stat().st_size > 0
    doc = json.loads((tmp_path / "evaluation.json").read_text())
    assert [r["seed"] for r in doc["instances"]] == seeds.test_seeds(2)
    for r in doc["instances"]:
        assert r["ratio"] == pytest.approx(r["generalist_rate"] / r["sca_rate"])
        assert max(r["sca_rate"], r["generalist_rate"], r["heuristic_rate"], r["expert_rate"]) <= r["upper_bound"]
        assert r["expert_rate"] > 0
        assert r["classes"]
    cost = doc["summary"]["cost"]
    # The batched flights replay the per-instance ones: same R-bar up to float32 observations.
    assert cost["batch_max_abs_diff"] < 1e-6
    assert cost["batch_policy_calls"] == max(r["N"] for r in doc["instances"]) - 1
    assert cost["batch_s"] == pytest.approx(sorted(cost["batch_repeats_s"])[2])
    assert cost["sca_total_s"] == pytest.approx(sum(r["sca_wall_time_s"] for r in doc["instances"]))
    # The paper-scenario draws are test draws too.
    assert [(p["T"], p["seed"]) for p in doc["paper"]] == [(60, seeds.TEST.start)]
    channel, _ = draw_flight(Scenario(T=60.0), seeds.TEST.start)
    assert doc["paper"][0]["sca_rate"] > 0 and abs(channel.h_tilde) > 0
    assert set(doc["summary"]["targets"]) == {
        "mean_ratio_ge_0.98",
        "no_instance_below_0.90",
        "batch_speedup_ge_1000",
        "paper_within_2pct_every_T",
    }
    assert doc["meta"]["command"].startswith("ris-uav evaluate --model")
    assert "machine" in doc["meta"] and "date_utc" in doc["meta"]
    md = (tmp_path / "summary.md").read_text()
    assert "| target | measured | met |" in md and "Command: `ris-uav evaluate" in md


def test_classify_the_paper_instance() -> None:
    sc = Scenario(T=60.0)
    channel, _ = draw_flight(sc, 0)
    geometry = instances.landmarks(sc, channel)
    # The q0-qF segment is y = 20 m: the paper's user (y = 70 m) sits 50 m off it, the RIS 20 m.
    off = 20.0 if geometry["better_landmark"] == "RIS" else 50.0
    assert geometry["off_route_m"] == pytest.approx(off)
    assert geometry["flight_m"] == pytest.approx(60 * sc.D)
    assert geometry["route_m"] == pytest.approx(2 * (500**2 + off**2) ** 0.5)
    assert geometry["better_landmark"] == (
        "RIS" if geometry["hover_rate_ris"] > geometry["hover_rate_user"] else "user"
    )
    user_wins = {**geometry, "hover_rate_user": 1.0, "hover_rate_ris": 0.5}
    assert instances.classify(user_wins) == [instances.OTHER]
    ris_wins = {**geometry, "hover_rate_user": 0.5, "hover_rate_ris": 1.0}
    assert instances.classify(ris_wins) == [instances.RIS_DOMINATED]
    short = {**geometry, "flight_m": geometry["route_m"] - 1.0, "off_route_m": 150.0}
    assert instances.SHORT_T in instances.classify(short)
    assert instances.LONG_DETOUR in instances.classify(short)


@pytest.mark.slow
def test_rejects_bad_options(tiny_model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (
        (["--episodes", "0"], "argument --episodes: 0: must be >= 1"),
        (["--worst", "0"], "--worst 0: must be >= 1"),
        (["--model", str(tiny_model)], "2 --model: the instances evaluation scores one policy"),
    ):
        assert _evaluate(tiny_model, tmp_path, *argv) == 2
        assert message in capsys.readouterr().err
    assert _evaluate(tmp_path / "none.zip", tmp_path) == 2
    assert "none.zip" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_reproduce_adds_the_learned_curve(tiny_model: Path, tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    reproduce.configure(parser)
    argv = ["--draws", "2", "--T", "60", "--jobs", "2", "--out", str(tmp_path), "--no-progress"]
    assert reproduce.run(parser.parse_args([*argv, "--policy", str(tiny_model)])) == 0
    doc = json.loads((tmp_path / "fig3.json").read_text())
    for record in doc["draws"]:
        assert 0 < record[reproduce.LEARNED] <= record["upper bound"]
    ratio = doc["summary"]["60"][reproduce.LEARNED + " / JT&PB"]
    assert ratio["min"] <= ratio["of_means"] <= ratio["max"]
    assert doc["checks"]["learned_within_2pct_at_every_T"] == (abs(ratio["mean"] - 1) <= 0.02)
    assert doc["meta"]["command"].endswith(f"--policy {tiny_model}")
    md = (tmp_path / "reproduce.md").read_text()
    assert f"| T (s) | JT&PB | T/NPB | HT/PB | HT/NPB | {reproduce.LEARNED} |" in md
    assert reproduce.LEARNED in {row.split(",")[1] for row in (tmp_path / "fig3.csv").read_text().splitlines()}


@pytest.mark.slow
def test_first_draw_shifts_the_seeds(tiny_model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert seeds.test_seeds(3, 100) == [1_000_100, 1_000_101, 1_000_102]
    assert _evaluate(tiny_model, tmp_path, "--episodes", "10", "--first-draw", "9995") == 2
    assert "test draws 9995 .. 10004" in capsys.readouterr().err
    argv = ["--episodes", "1", "--first-draw", "7", "--seed-range", "validation", "--paper-draws", "1"]
    argv += ["--paper-T", "60", "--jobs", "1", "--worst", "1", "--sca-max-iter", "3"]
    assert _evaluate(tiny_model, tmp_path, *argv) == 0
    doc = json.loads((tmp_path / "evaluation.json").read_text())
    first = seeds.VALIDATION.start + 7
    assert [r["seed"] for r in doc["instances"]] == [first] and doc["meta"]["paper_seeds"] == [first]


@pytest.mark.slow
def test_without_paper_draws_the_paper_target_is_not_measured(tiny_model: Path, tmp_path: Path) -> None:
    argv = ["--episodes", "1", "--paper-draws", "0", "--jobs", "1", "--worst", "1", "--sca-max-iter", "3"]
    assert _evaluate(tiny_model, tmp_path, *argv) == 0
    doc = json.loads((tmp_path / "evaluation.json").read_text())
    assert doc["summary"]["targets"]["paper_within_2pct_every_T"] is None and doc["paper"] == []
    md = (tmp_path / "summary.md").read_text()
    assert "| no draws (--paper-draws 0) | not measured |" in md and "## Paper scenario" not in md
    assert "| 1 trajectories >= 1000x" in md
