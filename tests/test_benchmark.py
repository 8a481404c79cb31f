"""``ris-uav benchmark``: the task registry, the scores against a hand computation, the draws
of the baselines and of a policy being the same, and the ``--quick`` run (resume, refusal)."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any
from unittest import mock

import gymnasium as gym
import numpy as np
import pytest
from tutorials import load_tutorial_settings

from agents import benchmark as command
from agents.cli import main
from baselines import benchmark
from baselines.benchmark import TASKS
from baselines.multi_uav_report import LAYOUTS
from ris_uav_env.records import provenance
from ris_uav_env.rollout import fly
from ris_uav_env.seeds import TEST, VALIDATION

ISSUE_TASKS = {
    "paper-T740": ("RisUav-v0", {}),
    "paper-T100": ("RisUav-v0", {"T": 100.0}),
    "random": ("RisUavRandom-v0", {}),
    "bits1": ("RisUav-v0", {"phase_bits": 1}),
    "bits2": ("RisUav-v0", {"phase_bits": 2}),
    "csi0.1": ("RisUav-v0", {"csi_error": 0.1}),
    "multiuser-T200": ("RisUavMultiUser-v0", {"T": 200.0}),
    "multiuser-T740": ("RisUavMultiUser-v0", {"T": 740.0}),
    "multiuser-random": ("RisUavMultiUserRandom-v0", {}),
    "multiuser-bits1": ("RisUavMultiUser-v0", {"T": 200.0, "phase_bits": 1}),
    "energy": ("RisUav-v0", {"objective": "energy_efficiency"}),
    "practical": ("RisUav-v0", {"phase_mode": "practical"}),
    "practical-beta0.5": ("RisUav-v0", {"phase_mode": "practical", "beta_min": 0.5}),
    "moving-one": ("RisUavRandom-v0", {"T_range": [100.0, 100.0], "user_speed": 3.0}),
    "moving-four": ("RisUavMultiUser-v0", {"T": 100.0, "user_speed": 4.0}),
    # Issue 34: several UAVs at K = 2 and K = 3.
    "multi-uav-K2": ("RisUavMultiUav-v0", {"K": 2, "T": 200.0, "users": [list(p) for p in LAYOUTS[4]]}),
    "multi-uav-K3": ("RisUavMultiUav-v0", {"K": 3, "T": 200.0, "users": [list(p) for p in LAYOUTS[6]]}),
}


def test_registry_has_the_issue_tasks_with_their_settings_methods() -> None:
    from baselines.composition import METHODS as DESIGNS
    from baselines.energy.scores import DINKELBACH, METHOD_NAMES
    from baselines.mobility import METHODS as MOVING
    from baselines.settings import setting_of

    assert {n: (t.env_id, dict(t.env_kwargs)) for n, t in TASKS.items()} == ISSUE_TASKS
    for task in TASKS.values():
        assert task.kind in benchmark.KINDS and task.reference and task.heuristics
        setting = setting_of(task.env_id, task.env_kwargs)  # every task is a registered setting
        if task.kind in ("rate", "schedule", "multi-uav"):
            assert task.reference == setting.reference, task.name
            names = [m.name for m in setting.baselines(task.env_kwargs, {})]
            assert set(task.methods) <= set(names), (task.name, names)
        elif task.kind == "bits-schedule":
            assert set(task.methods) <= set(DESIGNS)
        elif task.kind == "energy":
            assert task.reference == (DINKELBACH,) and set(task.heuristics) == set(METHOD_NAMES.values())
        else:
            assert set(task.methods) <= set(MOVING)
        # Fixed, disjoint seed lists: the first draws of each range.
        assert task.validation_seeds == list(range(VALIDATION.start, VALIDATION.start + task.draws))
        assert task.test_seeds == list(range(TEST.start, TEST.start + task.draws))
    assert set(benchmark.QUICK_TASKS) <= set(TASKS)
    with pytest.raises(ValueError, match="no such task"):
        benchmark.get_tasks(["paper-T740", "nope"])


def _toy_record() -> dict[str, Any]:
    """Two tasks, two draws each, two entries: A with four runs a task, B = A - 10."""
    paper = {"JT&PB": [2.0, 4.0], "HT/PB": [1.0, 2.0]}
    multi = {"BCD-SCA": [1.0, 1.0], "heuristic": [0.5, 0.5]}
    runs_a = {
        "paper-T100": [[2.0, 4.0], [1.0, 2.0], [1.5, 3.0], [2.5, 4.5]],
        "multiuser-T200": [[1.0, 1.0], [0.75, 0.75], [0.5, 0.5], [0.25, 0.25]],
    }
    seeds = [TEST.start, TEST.start + 1]
    tasks = {}
    for name, values in (("paper-T100", paper), ("multiuser-T200", multi)):
        tasks[name] = {
            "env_id": TASKS[name].env_id,
            "env_kwargs": dict(TASKS[name].env_kwargs),
            "reference": list(TASKS[name].reference),
            "heuristics": list(TASKS[name].heuristics),
            "objective": TASKS[name].objective,
            "seeds": seeds,
            "baselines": {str(s): {m: v[j] for m, v in values.items()} for j, s in enumerate(seeds)},
        }

    def entry(shift: float) -> dict[str, Any]:
        return {
            "recipe": None,
            "runs": {
                t: [
                    {"model": f"{t}-{i}.zip", "values": {str(s): r[j] + shift for j, s in enumerate(seeds)}}
                    for i, r in enumerate(runs)
                ]
                for t, runs in runs_a.items()
            },
        }

    return {
        "meta": provenance("toy"),
        "seed_range": "test",
        "tasks": tasks,
        "entries": {"A": entry(0.0), "B": entry(-10.0)},
    }


def test_normalised_scores_and_iqm_match_a_hand_computation() -> None:
    from rliable import metrics

    with mock.patch.object(metrics, "aggregate_iqm", wraps=metrics.aggregate_iqm) as iqm:
        summary = command.summarise(_toy_record(), reps=200)
    assert iqm.called  # rliable computes the IQM
    paper, multi = summary["tasks"]["A"]["paper-T100"], summary["tasks"]["A"]["multiuser-T200"]
    # paper: mean R_opt 3, mean R_heur 1.5; the runs' means 3, 1.5, 2.25, 3.5.
    np.testing.assert_allclose(paper["normalised_runs"], [1.0, 0.0, 0.5, 4 / 3], rtol=1e-12)
    # multi-user: mean R_opt 1, mean R_heur 0.5; the runs' means 1, 0.75, 0.5, 0.25.
    np.testing.assert_allclose(multi["normalised_runs"], [1.0, 0.5, 0.0, -0.5], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(paper["normalised_mean"], (1 + 0 + 0.5 + 4 / 3) / 4, rtol=1e-12)
    # Ratio R / R_opt: the runs' draws 1, 1 | 0.5, 0.5 | 0.75, 0.75 | 1.25, 1.125.
    np.testing.assert_allclose(paper["ratio_mean"], (2 + 1 + 1.5 + 2.375) / 8, rtol=1e-12)
    assert paper["ratio_worst"] == 0.5
    # The eight scores sorted: -0.5, 0, 0, 0.5, 0.5, 1, 1, 4/3; the IQM drops two at each end.
    a = summary["aggregates"]["A"]
    np.testing.assert_allclose(a["IQM"]["value"], (0 + 0.5 + 0.5 + 1) / 4, rtol=1e-12)
    np.testing.assert_allclose(a["mean"]["value"], (1 + 0 + 0.5 + 4 / 3 + 1 + 0.5 + 0 - 0.5) / 8, rtol=1e-12)
    for stat in ("IQM", "mean"):
        low, high = a[stat]["ci95"]
        assert low <= a[stat]["value"] <= high
    # B's runs are A's minus 10 on every draw: each of its scores is 10 / gap lower.
    b = summary["tasks"]["B"]["paper-T100"]
    np.testing.assert_allclose(b["normalised_runs"], np.array(paper["normalised_runs"]) - 10 / 1.5, rtol=1e-12)
    assert summary["probability_of_improvement"]["P(A > B)"]["value"] == 1.0
    assert summary["matrices"]["A"] == [[1.0, 1.0], [0.0, 0.5], [0.5, 0.0], [4 / 3, -0.5]]


def test_undefined_normalised_score_is_said_and_left_out() -> None:
    record = _toy_record()
    for row in record["tasks"]["multiuser-T200"]["baselines"].values():
        row["heuristic"] = row["BCD-SCA"]
    summary = command.summarise(record, reps=200)
    multi = summary["tasks"]["A"]["multiuser-T200"]
    assert multi["normalised_mean"] is None and "not below" in multi["undefined"]
    assert summary["aggregated_tasks"]["A"] == ["paper-T100"]
    assert "undefined" in command.markdown({**record, "summary": summary})


class Replay:
    """A policy flying a design through ``env``: each action the move to the design's next
    position from where the env's UAV is (and a one-hot score of its served user)."""

    def __init__(self, env: Any, q: Any, schedule: Any = None) -> None:
        self.env, self.q, self.schedule = env, q, schedule

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        u = self.env.unwrapped
        n = len(u.trajectory) - 1
        move = (self.q[n + 1] - u.trajectory[-1]) / u.scenario.D if n + 1 < len(self.q) else np.zeros(2)
        if self.schedule is None:
            return move, None
        return np.concatenate([move, np.eye(u.U)[self.schedule[n]]]), None


def _design(task: Any, env: Any, seed: int, method: str) -> tuple[Any, Any]:
    """``method``'s design (trajectory, schedule or None) of the draw ``seed`` of ``task``."""
    from baselines.compare import compare
    from baselines.composition import flight_of
    from baselines.mobility import METHODS
    from baselines.mobility.sweep import draw
    from baselines.settings import setting_of

    if task.kind == "schedule":
        (found,) = [
            m for m in setting_of(task.env_id, task.env_kwargs).baselines(task.env_kwargs, {}) if m.name == method
        ]
        design = found.design(flight_of(env, seed))
        return design.trajectory, design.schedule
    if task.kind == "moving":
        return METHODS[method](
            *draw(task.env_id, dict(task.env_kwargs), task.env_kwargs["user_speed"], seed)
        ).trajectory, None
    env.reset(seed=seed)
    u = env.unwrapped
    methods = [m for m in setting_of(task.env_id, task.env_kwargs).baselines(task.env_kwargs, {}) if m.name == method]
    return compare(u.scenario, u.channel, methods, theta=u.theta)[method].trajectory, None


@pytest.mark.parametrize(
    ("name", "method"),
    [
        ("paper-T100", "JT&PB"),
        ("csi0.1", "SCA on the estimate"),
        ("multiuser-T200", "BCD-SCA"),
        ("moving-one", "track"),
    ],
)
def test_a_policy_flying_a_baselines_design_scores_its_value_on_the_same_draw(name: str, method: str) -> None:
    """The baselines and the policy score the same draw: replaying a baseline's design through
    the task's env (under imperfect CSI, the design made on the estimate; among moving users,
    track's flight on the user's path) gives that baseline's value."""
    seed = TEST.start + 1
    task = TASKS[name]
    values = benchmark.baseline_values(task, seed)
    env = benchmark.make_env(task)
    q, schedule = _design(task, env, seed, method)
    R = benchmark.fly_policy(task, Replay(env, q, schedule), seed, env)
    np.testing.assert_allclose(R, values[method], rtol=1e-9)


def test_the_energy_task_scores_a_flight_as_its_baselines_are_scored() -> None:
    """EE of the flown trajectory on the draw's channel (``draw_flight``), the function that
    scores Dinkelbach-SCA and the heuristics (``baselines.energy.scores.score_draw``)."""
    from baselines import energy
    from ris_uav_env.phases import draw_flight

    seed = TEST.start
    task = TASKS["energy"]
    env = benchmark.make_env(task)
    env.reset(seed=seed)
    u = env.unwrapped
    q = energy.HEURISTICS["hover"](u.scenario, u.channel, a_max=energy.FROM_SCENARIO).trajectory
    R = benchmark.fly_policy(task, Replay(env, q), seed, env)
    channel, _ = draw_flight(u.scenario, seed)
    expected = energy.efficiency(u.scenario, channel, np.asarray(u.trajectory))[0]
    np.testing.assert_allclose(R, expected, rtol=1e-12)
    assert u.scenario.a_max == 5.0  # the objective's bound, which score_draw's FROM_SCENARIO reads


def test_refusals_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (
        (["--quick"], "name what to score"),
        (["--policy", "a.zip", "--recipe", "sb3-ppo"], "not both"),
        (["--recipe", "sb3-ppo"], "needs --budget"),
        (["--quick", "--recipe", "sb3-ppo", "--tasks", "nope"], "no such task"),
        (["--quick", "--policy", "nope=x.zip"], "no selected task"),
        (["--quick", "--policy", "agents/pretrained/ppo-RisUav-v0.zip"], "which is no selected task"),
        (["--quick", "--recipe", "sb3-ppo", "--resume"], "needs --out"),
    ):
        assert (
            main(["benchmark", *argv, "--out", str(tmp_path / "x")] if "--resume" not in argv else ["benchmark", *argv])
            == 2
        )
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_quick_recipe_run_resumes_adds_an_entry_and_refuses_a_used_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench"
    argv = ["benchmark", "--quick", "--recipe", "sb3-ppo", "--seeds", "0", "1", "--reps", "200", "--out", str(out)]
    assert main(argv) == 0
    record = json.loads((out / command.RECORD).read_text())
    assert list(record["tasks"]) == list(benchmark.QUICK_TASKS)
    for name, task in record["tasks"].items():
        assert task["seeds"] == [TEST.start, TEST.start + 1, TEST.start + 2]
        assert set(task["baselines"]) == {str(s) for s in task["seeds"]}
        runs = record["entries"]["sb3-ppo"]["runs"][name]
        assert [Path(r["model"]).parent.name for r in runs] == ["seed0-512", "seed1-512"]
    summary = record["summary"]
    assert summary["aggregated_tasks"]["sb3-ppo"] == list(benchmark.QUICK_TASKS)
    assert np.asarray(summary["matrices"]["sb3-ppo"]).shape == (2, 2)
    for name in (command.TABLE, command.PROFILE, command.AGGREGATES):
        assert (out / name).stat().st_size > 0
    capsys.readouterr()
    # A used folder is refused, in one line, and left as it was.
    before = (out / command.RECORD).read_text()
    assert main(argv) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / command.RECORD).read_text() == before
    # --resume recomputes nothing: no baseline, no training; a new --name adds an entry.
    models = [r["model"] for r in record["entries"]["sb3-ppo"]["runs"]["paper-T100"]]
    with (
        mock.patch.object(benchmark, "baseline_values", side_effect=AssertionError("recomputed")),
        mock.patch("agents.train.run", side_effect=AssertionError("retrained")),
    ):
        assert main([*argv, "--resume"]) == 0
        again = json.loads((out / command.RECORD).read_text())
        assert again["entries"] == record["entries"] and again["tasks"] == record["tasks"]
        assert (
            main(
                [
                    "benchmark",
                    "--quick",
                    "--tasks",
                    "paper-T100",
                    "--policy",
                    f"paper-T100={models[0]}",
                    "--name",
                    "one",
                    "--reps",
                    "200",
                    "--out",
                    str(out),
                    "--resume",
                ]
            )
            == 0
        )
    summary = json.loads((out / command.RECORD).read_text())["summary"]
    assert set(summary["aggregates"]) == {"sb3-ppo", "one"}
    poi = summary["probability_of_improvement"]["P(sb3-ppo > one)"]
    assert poi["tasks"] == ["paper-T100"] and 0.0 <= poi["value"] <= 1.0
    assert "P(sb3-ppo > one)" in (out / command.TABLE).read_text()


def test_a_jax_recipe_is_refused_on_a_task_with_no_functional_env() -> None:
    """A task whose setting has a NumPy-only part (the tutorial's ``Ring-v0``) is refused before any
    work, in one line naming it; so is every registered task that has no functional env."""
    load_tutorial_settings()
    ring = replace(TASKS["paper-T100"], name="ring", env_id="Ring-v0", env_kwargs={"T": 100.0})
    with pytest.raises(ValueError, match="task ring has no functional env") as caught:
        command._check_recipe("jax-ppo", [ring])
    assert "\n" not in str(caught.value)
    for task in TASKS.values():
        try:
            command._check_recipe("jax-ppo", [task])
        except ValueError as exc:
            assert f"task {task.name} has no functional env" in str(exc) and "\n" not in str(exc)


def test_agents_jax_ppo_selects_its_run_on_the_settings_objective() -> None:
    """Several users: a run is scored by the users' min rate (``info["objective"]``), which their
    flights report instead of R-bar (a KeyError before)."""
    from agents import jax_ppo

    env_kwargs = {"T": 60.0}
    size = gym.make("RisUavMultiUser-v0", **env_kwargs).action_space.shape[0]

    class Hover:
        def predict(self, obs: Any, **_: Any) -> tuple[Any, None]:
            return np.zeros(size, dtype=np.float32), None

    scores = jax_ppo.validation_rates(Hover(), "RisUavMultiUser-v0", env_kwargs, [5, 6])
    for seed, score in zip([5, 6], scores, strict=True):
        flight = fly(Hover(), gym.make("RisUavMultiUser-v0", **env_kwargs), seed)
        assert score == pytest.approx(flight.info["objective"], rel=1e-12)


@pytest.mark.slow
def test_quick_jax_recipe_scores_its_model_zip(tmp_path: Path) -> None:
    pytest.importorskip("jax")
    out = tmp_path / "bench"
    argv = ["benchmark", "--quick", "--recipe", "jax-ppo", "--seeds", "0", "1", "--tasks", "paper-T100"]
    assert main([*argv, "--out", str(out), "--reps", "200"]) == 0
    record = json.loads((out / command.RECORD).read_text())
    runs = record["entries"]["jax-ppo"]["runs"]["paper-T100"]
    assert [r["model"].rsplit("/", 2)[-2] for r in runs] == ["seed0-512", "seed1-512"]
    assert all(len(r["values"]) == 3 for r in runs)
    assert record["summary"]["tasks"]["jax-ppo"]["paper-T100"]["runs"] == 2
    # Both seeds in one program, each moved to its own folder.
    trained = out / "train" / "jax-ppo" / "paper-T100"
    assert sorted(p.name for p in trained.iterdir()) == ["seed0-512", "seed1-512"]
    for seed in (0, 1):
        assert json.loads((trained / f"seed{seed}-512" / "run.json").read_text())["seeds_in_program"] == [0, 1]


def test_a_policy_file_goes_to_the_task_its_metadata_names() -> None:
    shipped = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
    files = {
        "paper-T740": shipped / "ppo-RisUav-v0.zip",
        "multiuser-T200": shipped / "ppo-RisUavMultiUser-v0-T200.zip",
        "moving-one": shipped / "ppo-RisUavRandom-v0-moving.zip",
        "energy": shipped / "ppo-RisUav-v0-ee.zip",
    }
    found = command.policy_tasks([str(p) for p in files.values()], benchmark.get_tasks(None))
    assert found == {task: [str(path)] for task, path in files.items()}


class FleetReplay:
    """A policy flying a several-UAV design through ``env``: ``baselines.multi_uav.actions`` at the
    env's positions, as ``baselines.multi_uav.fly`` does."""

    def __init__(self, env: Any, design: Any) -> None:
        self.env, self.design, self.n = env, design, 0

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        from baselines.multi_uav import actions

        u = self.env.unwrapped
        self.n = 1 if episode_start is not None and episode_start[0] else self.n + 1
        return actions(u.fleet, self.design, u.flight.q, self.n), None


@pytest.mark.slow
def test_a_policy_flying_the_multi_uav_designs_scores_their_values_on_the_same_draw() -> None:
    """The several-UAV task's baselines (BCD-SCA and the heuristic, flown through the env) and a
    policy replaying their designs through the task's env score the same draw alike."""
    from baselines import multi_uav_bcd

    seed = TEST.start + 1
    task = TASKS["multi-uav-K2"]
    values = benchmark.baseline_values(task, seed)
    d = multi_uav_bcd.draw(seed, **dict(task.env_kwargs))
    env = benchmark.make_env(task)
    for method, result in (("heuristic", multi_uav_bcd.heuristic(d)), ("BCD-SCA", multi_uav_bcd.bcd_sca(d))):
        R = benchmark.fly_policy(task, FleetReplay(env, result.design), seed, env)
        np.testing.assert_allclose(R, values[method], rtol=1e-9)
    assert values["BCD-SCA"] > values["heuristic"]


def test_every_recipe_has_the_issues_seed_count_by_default() -> None:
    assert set(command.DEFAULT_SEEDS) == set(command.RECIPES)
    assert len(command.DEFAULT_SEEDS["jax-ppo"]) >= 5
    assert all(len(seeds) >= 3 and len(set(seeds)) == len(seeds) for seeds in command.DEFAULT_SEEDS.values())


RECORDS = sorted((Path(__file__).resolve().parents[1] / "results" / "benchmark").glob("*/benchmark.json"))
"""The committed benchmark records (the quick run, the leaderboard)."""


NUMBER = re.compile(r"-?\d+\.\d+")


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.parent.name)
def test_a_committed_records_tables_are_rendered_from_its_json(path: Path) -> None:
    """``benchmark.md`` is ``agents.benchmark.markdown`` of the committed ``benchmark.json``: the tables
    say what the record holds. The text between numbers is equal; each printed decimal is within one unit
    of its last place (the heuristic's ratio is a mean the tables compute on this CPU)."""
    rendered, committed = command.markdown(json.loads(path.read_text())), (path.parent / "benchmark.md").read_text()
    assert NUMBER.split(rendered) == NUMBER.split(committed)
    pairs = list(zip(NUMBER.findall(rendered), NUMBER.findall(committed), strict=True))
    for ours, theirs in pairs:
        assert abs(float(ours) - float(theirs)) <= 10.0 ** -len(theirs.partition(".")[2]), (ours, theirs)


def test_the_leaderboard_is_among_the_committed_records() -> None:
    assert "leaderboard" in {p.parent.name for p in RECORDS}
