"""The practical-RIS sweep's record with an added curve (``baselines.practical_sweep``) and the agent's
curve (``ris-uav figures``' "practical" family): the validation choice, the scoring on the sweep's draws,
the refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ris_uav_env  # noqa: F401  (registers the ids)
from agents import figures
from baselines import practical
from baselines import practical_sweep as sweep
from baselines.stats import t_half_width
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.phases import make_phase_model
from ris_uav_env.seeds import test_seeds, validation_seeds

ROOT = Path(__file__).resolve().parents[1]
PHI = make_phase_model("practical").reflection.phi
PRACTICAL = ["--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical"]


class Constant:
    """A policy of one action, whatever the observation."""

    def __init__(self, action: tuple[float, float]) -> None:
        self.action = np.array(action, dtype=np.float32)
        self.metadata: dict = {}

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.action, None


def fake_draws(rng: np.random.Generator, curves: tuple[str, ...], n: int = 3) -> list[dict]:
    points = [("beta_min", 0.4), ("alpha", 2.4)]
    return [
        {
            "seed": 1_000_000 + k,
            "ideal_sca": 2.0,
            sweep.BOUND: 2.1,
            "points": [
                {"sweep": s, "value": v, **{c: float(rng.uniform(1.0, 2.0)) for c in curves}} for s, v in points
            ],
        }
        for k in range(n)
    ]


def test_summary_table_and_figure_carry_an_added_curve(tmp_path):
    curves = (*sweep.CURVES, figures.PRACTICAL_AGENT)
    draws = fake_draws(np.random.default_rng(3), curves)
    s = sweep.summary(draws, curves)
    entry = s["points"]["alpha=2.4"]
    agent = np.array([d["points"][1][figures.PRACTICAL_AGENT] for d in draws])
    mismatched = np.array([d["points"][1][practical.MISMATCHED] for d in draws])
    matched = np.array([d["points"][1][practical.MATCHED] for d in draws])
    gap = entry["minus_mismatched"][figures.PRACTICAL_AGENT]
    assert gap["mean"] == pytest.approx(np.mean(agent - mismatched), rel=1e-12)
    assert gap["ci95"] == pytest.approx(t_half_width(agent - mismatched), rel=1e-12)
    assert gap["min"] == pytest.approx(np.min(agent - mismatched), rel=1e-12)
    assert entry["ratio_to_matched"][figures.PRACTICAL_AGENT] == pytest.approx(np.mean(agent / matched), rel=1e-12)
    assert set(entry["ratio_to_matched"]) == {figures.PRACTICAL_AGENT}  # the baselines get no ratio column
    assert practical.MISMATCHED not in entry["minus_mismatched"]
    record = {
        "command": "test",
        "date_utc": "now",
        "machine": {"uname": "here", "nproc": 1, "versions": {}},
        "curves": list(curves),
        "draws": 3,
        "seed_range": "test",
        "seeds": [d["seed"] for d in draws],
        "T": 100.0,
        "M": 90,
        "beta_phi": PHI,
        "notes": ["a note", ""],
        "summary": s,
    }
    text = sweep.markdown(record)
    assert f"| {figures.PRACTICAL_AGENT} - {practical.MISMATCHED} |" in text
    assert f"| {figures.PRACTICAL_AGENT} / {practical.MATCHED} |" in text
    assert "a note" in text
    sweep.figure(record, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000
    baselines_only = sweep.markdown({**record, "curves": list(sweep.CURVES)})
    assert figures.PRACTICAL_AGENT not in baselines_only and f" / {practical.MATCHED}" not in baselines_only


def flown_rate(policy: Constant, T: float, seed: int, beta_min: float, alpha: float) -> float:
    """The mean reward of a flight of the point's env: the env's own rates, not ``average_rate``."""
    env = gym.make("RisUav-v0", phase_mode="practical", T=T, beta_min=beta_min, beta_alpha=alpha).unwrapped
    channel, _ = draw_flight(Scenario(T=T), seed)
    obs, _ = env.reset(options={"channel": channel})
    rewards, done = [], False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        rewards.append(reward)
        done = terminated or truncated
    return float(np.mean(rewards))


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_the_agent_is_chosen_on_validation_and_scored_on_the_sweeps_draws():
    T = 50.0
    seeds = test_seeds(2)
    points = [{"sweep": "beta_min", "value": 0.5}, {"sweep": "alpha", "value": 1.6}]  # the second: the paper's fit
    record = {"T": T, "beta_phi": PHI, "per_draw": [{"seed": s, "points": [dict(p) for p in points]} for s in seeds]}
    east, hover = Constant((1.0, 0.0)), Constant((0.0, 0.0))
    asked = []

    def candidates_at(beta_min, alpha):
        asked.append((beta_min, alpha))
        return [("east", "east.zip", east), ("hover", "hover.zip", hover)]

    validation = validation_seeds(1)
    draws, chosen = figures.add_practical_agent(record, candidates_at, validation, log=lambda _: None)
    assert set(chosen) == {"beta_min=0.5,alpha=1.6", "beta_min=0.2,alpha=1.6"}
    for i, (beta_min, alpha) in enumerate([(0.5, 1.6), (0.2, 1.6)]):
        entry = chosen[f"beta_min={beta_min:g},alpha={alpha:g}"]
        means = {c["candidate"]: c["mean"] for c in entry["validation"]}
        for name, policy in (("east", east), ("hover", hover)):
            assert means[name] == pytest.approx(flown_rate(policy, T, validation[0], beta_min, alpha), rel=1e-9)
        winner = max(means, key=means.get)
        assert entry["chosen"] == winner
        for d in draws:
            expected = flown_rate({"east": east, "hover": hover}[winner], T, d["seed"], beta_min, alpha)
            assert d["points"][i][figures.PRACTICAL_AGENT] == pytest.approx(expected, rel=1e-9)
    assert record["per_draw"][0]["points"][0] == points[0]  # the sweep's record is left as it was


def test_clones_are_found_by_the_env_they_were_trained_on(tmp_path):
    shipped = ROOT / figures.SHIPPED_PRACTICAL
    (tmp_path / "a").mkdir()
    shutil.copy(shipped, tmp_path / "a" / "model.zip")
    clones = figures.clones_by_point(tmp_path)
    assert figures.clone_at(clones, (740.0, 0.2, 1.6, PHI))[0] == tmp_path / "a" / "model.zip"
    with pytest.raises(ValueError, match=r"no clone trained at T = 100 s, beta_min = 0.2, alpha = 1.6"):
        figures.clone_at(clones, (100.0, 0.2, 1.6, PHI))
    (tmp_path / "b").mkdir()
    shutil.copy(shipped, tmp_path / "b" / "model.zip")
    with pytest.raises(ValueError, match="two clones of one env"):
        figures.clones_by_point(tmp_path)


def test_the_command_refuses_a_record_of_validation_draws(tmp_path, capsys):
    (tmp_path / "clones" / "a").mkdir(parents=True)
    shutil.copy(ROOT / figures.SHIPPED_PRACTICAL, tmp_path / "clones" / "a" / "model.zip")
    record = {"seed_range": "validation", "draws": 2, "seeds": validation_seeds(2), "T": 740.0, "beta_phi": PHI}
    (tmp_path / "practical.json").write_text(json.dumps(record))
    argv = ["--sweep", str(tmp_path / "practical.json"), "--clones", str(tmp_path / "clones"), "--out", str(tmp_path)]
    assert figures.main([*PRACTICAL, *argv]) == 2
    err = capsys.readouterr().err
    assert "expected a record of test draws" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "practical.md").exists()


@pytest.mark.slow
def test_the_command_writes_the_record_with_the_agents_curve(tmp_path):
    from agents.cli import main as cli

    T = 50.0
    clone = tmp_path / "clones" / "fit"
    imitate = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical", f"T={T:g}"]
    tiny = ["--expected-draws", "3", "--rounds", "1", "--steps", "50", "--n-envs", "2", "--epochs", "1", "--net", "8"]
    assert cli([*imitate, *tiny, "--out", str(clone)]) == 0
    seeds = test_seeds(2)
    rng = np.random.default_rng(0)
    # Both sweeps' points at the paper's fit: one env, one clone, chosen and flown once.
    points = [
        {"sweep": s, "value": v, **{c: float(rng.uniform(1, 2)) for c in sweep.CURVES}}
        for s, v in (("beta_min", 0.2), ("alpha", 1.6))
    ]
    record = {
        "command": "ris-uav compare ...",
        "date_utc": "then",
        "machine": {"uname": "there", "nproc": 2, "versions": {}},
        "draws": 2,
        "seed_range": "test",
        "seeds": seeds,
        "T": T,
        "M": 90,
        "beta_phi": PHI,
        "per_draw": [
            {"seed": s, "ideal_sca": 2.0, sweep.BOUND: 2.5, "points": [dict(p) for p in points]} for s in seeds
        ],
    }
    (tmp_path / "practical.json").write_text(json.dumps(record))
    shipped = str(ROOT / figures.SHIPPED_PRACTICAL)
    argv = ["--sweep", str(tmp_path / "practical.json"), "--clones", str(tmp_path / "clones"), "--also", shipped]
    assert figures.main([*PRACTICAL, *argv, "--validation-draws", "1", "--out", str(tmp_path / "out")]) == 0
    out = json.loads((tmp_path / "out" / "practical.json").read_text())
    assert out["command"].startswith(
        "python -m agents.figures --env RisUav-v0 --env-kwargs phase_mode=practical --sweep"
    )
    assert out["sweep_record"]["command"] == "ris-uav compare ..." and out["curves"][-1] == figures.PRACTICAL_AGENT
    assert list(out["validation"]) == ["beta_min=0.2,alpha=1.6"]
    entry = out["validation"]["beta_min=0.2,alpha=1.6"]
    assert [c["candidate"] for c in entry["validation"]] == [
        figures.AT_THE_POINT,
        "trained at T = 740 s, beta_min = 0.2, alpha = 1.6",
    ]
    chosen = figures.load_policy(entry["model"])
    for d in out["per_draw"]:
        flown = figures.practical_rate(chosen, Scenario(T=T), d["seed"], 0.2, 1.6, PHI)
        for point, given in zip(d["points"], points, strict=True):
            assert {c: point[c] for c in sweep.CURVES} == {c: given[c] for c in sweep.CURVES}  # copied, not redone
            assert point[figures.PRACTICAL_AGENT] == pytest.approx(flown, rel=1e-12)
    assert figures.PRACTICAL_AGENT in (tmp_path / "out" / "practical.md").read_text()
    assert (tmp_path / "out" / "practical.png").stat().st_size > 10_000
    assert (
        figures.main([*PRACTICAL, *argv, "--validation-draws", "1", "--out", str(tmp_path / "out")]) == 2
    )  # no overwrite
