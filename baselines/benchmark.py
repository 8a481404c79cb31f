"""The benchmark's tasks and its scoring: one registry of tasks, every task scored the same way
(``ris-uav benchmark``, ``agents.benchmark``, runs it).

A *task* (``Task``) is a registered env id with its env kwargs, the optimiser it is measured
against (``reference``: the best of those methods on each draw), its cheap heuristic(s)
(``heuristics``: the best of them on each draw), and fixed lists of validation and test seeds
(``ris_uav_env.seeds``: draw j of a task is ``env.reset(seed=...)`` of its j-th seed). The
methods are the existing ones, looked up through the project's registries
(``baselines.settings``' baselines of the task's setting, ``baselines.composition``'s designs
flown with a b-bit RIS, ``baselines.energy.scores``' Dinkelbach-SCA and heuristics,
``baselines.mobility``'s MPC and track); nothing here optimises.

Each task's *objective* is what its env reports at the end of a flight: R-bar of eq. (8) in
bps/Hz (one user), the min user rate min_k Rbar_k in bps/Hz (several users), or the energy
efficiency in bit/Hz/J (``baselines.energy.efficiency`` of the flown trajectory, as the energy
reports compute it). ``baseline_values`` scores the task's methods on one draw and
``fly_policy`` flies a policy (anything with SB3's ``predict``) on the same draw.

Scores (``task_summary``, ``aggregate``), with R a policy's objective, R_opt the reference's and
R_heur the heuristic's on the same draws:

* per task and run: the ratio R / R_opt on each draw, its mean with a percentile-bootstrap 95%
  CI over draws (``baselines.stats.bootstrap_ci``), and the normalised score
  (mean R - mean R_heur) / (mean R_opt - mean R_heur): 1 is the optimiser, 0 the heuristic
  (D4RL's and Atari's normalisation, the heuristic in the place of the random policy). It is
  affine in mean R, so the mean over runs of the runs' scores is the score of the runs' mean.
  Its CI resamples the draws (``scipy.stats.bootstrap``, paired, percentile). Where the
  heuristic is not below the optimiser on a task's draws the score is undefined: it is None,
  said so, and the task is left out of the aggregates.
* across tasks and runs (training seeds), each entry's normalised scores as a (runs, tasks)
  matrix: the interquartile mean (IQM) and the mean with stratified-bootstrap 95% CIs, the
  performance profile (the fraction of runs with a score above tau) and the probability of
  improvement of one entry over another, all computed by ``rliable`` (Agarwal et al., NeurIPS
  2021).

Standard library at import; every solver and ``rliable`` are imported where used.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines import multi_uav_bcd
from baselines.compare import compare
from baselines.mobility.sweep import draw
from baselines.multi_uav_report import LAYOUTS
from baselines.settings import setting_of
from baselines.stats import BOOTSTRAP_RESAMPLES, bootstrap_ci
from ris_uav_env.seeds import scored_seeds

KINDS = ("rate", "schedule", "bits-schedule", "energy", "moving", "multi-uav")
"""How a task's baselines are scored on a draw: ``compare`` of the setting's baselines (one
user), the setting's multi-user designs of the draw's ``Flight``, those designs flown through a
b-bit env (``baselines.composition.quantised_after``), ``baselines.energy.scores.score_draw``,
``baselines.mobility``'s designs on the draw's user path, the several-UAV designs of the draw
(``baselines.multi_uav_bcd``), each flown through the env."""


@dataclass(frozen=True)
class Task:
    """One task of the benchmark.

    Attributes:
        name: the key in ``TASKS``, what ``--tasks`` names.
        env_id: the registered Gymnasium id.
        env_kwargs: its env kwargs (JSON values).
        kind: one of ``KINDS``.
        reference: the optimiser's method names; R_opt is the best of them on each draw.
        heuristics: the cheap heuristics' method names; R_heur is the best of them on each draw.
        draws: how many draws of a seed range the full benchmark scores.
        objective: what R is, with its unit.
        description: one line for the table.
    """

    name: str
    env_id: str
    env_kwargs: Mapping[str, Any]
    kind: str
    reference: tuple[str, ...]
    heuristics: tuple[str, ...]
    draws: int
    objective: str
    description: str
    options: Mapping[str, Any] = field(default_factory=dict)
    """Keyword arguments of the kind's methods (MPC's re-plan period ``k``)."""

    def seeds(self, seed_range: str, count: int | None = None) -> list[int]:
        """The task's first ``count`` (default ``draws``) seeds of ``seed_range`` (test or validation)."""
        return scored_seeds(seed_range, self.draws if count is None else count)

    @property
    def validation_seeds(self) -> list[int]:
        return self.seeds("validation")

    @property
    def test_seeds(self) -> list[int]:
        return self.seeds("test")

    @property
    def methods(self) -> tuple[str, ...]:
        return (*self.reference, *self.heuristics)


RATE = "R-bar (bps/Hz)"
MIN_RATE = "min user rate (bps/Hz)"
EE = "energy efficiency (bit/Hz/J)"

TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task(
            "paper-T740", "RisUav-v0", {}, "rate", ("JT&PB",), ("HT/PB",), 50, RATE, "the paper's scenario, T = 740 s"
        ),
        Task("paper-T100", "RisUav-v0", {"T": 100.0}, "rate", ("JT&PB",), ("HT/PB",), 50, RATE, "T = 100 s"),
        Task("random", "RisUavRandom-v0", {}, "rate", ("JT&PB",), ("HT/PB",), 50, RATE, "random instances and T"),
        *(
            Task(
                f"bits{b}",
                "RisUav-v0",
                {"phase_bits": b},
                "rate",
                ("SCA, quantise after", "SCA, quantisation-aware"),
                ("HT",),
                30,
                RATE,
                f"{b}-bit RIS phases, T = 740 s",
            )
            for b in (1, 2)
        ),
        Task(
            "csi0.1",
            "RisUav-v0",
            {"csi_error": 0.1},
            "rate",
            ("SCA on the estimate",),
            ("HT/PB",),
            30,
            RATE,
            "imperfect CSI, NMSE 0.1, T = 740 s",
        ),
        *(
            Task(
                f"multiuser-T{T}",
                "RisUavMultiUser-v0",
                {"T": float(T)},
                "schedule",
                ("BCD-SCA",),
                ("heuristic",),
                20,
                MIN_RATE,
                f"four fixed users, T = {T} s",
            )
            for T in (200, 740)
        ),
        Task(
            "multiuser-random",
            "RisUavMultiUserRandom-v0",
            {},
            "schedule",
            ("BCD-SCA",),
            ("heuristic",),
            20,
            MIN_RATE,
            "random user layouts",
        ),
        Task(
            "multiuser-bits1",
            "RisUavMultiUser-v0",
            {"T": 200.0, "phase_bits": 1},
            "bits-schedule",
            ("BCD-SCA",),
            ("hover heuristic",),
            20,
            MIN_RATE,
            "four fixed users, 1-bit RIS (designs quantised after), T = 200 s",
        ),
        Task(
            "energy",
            "RisUav-v0",
            {"objective": "energy_efficiency"},
            "energy",
            ("Dinkelbach-SCA",),
            ("straight line", "fly-hover-fly", "fly-loiter-fly"),
            10,
            EE,
            "energy efficiency, a_max = 5 m/s^2, T = 740 s",
        ),
        *(
            Task(
                name,
                "RisUav-v0",
                {"phase_mode": "practical", **extra},
                "rate",
                ("SCA, matched",),
                ("HT",),
                20,
                RATE,
                f"practical RIS (phase-dependent amplitude, {label}), T = 740 s",
            )
            for name, extra, label in (
                ("practical", {}, "beta_min = 0.2, phi = 0.43 pi, alpha = 1.6"),
                ("practical-beta0.5", {"beta_min": 0.5}, "beta_min = 0.5"),
            )
        ),
        Task(
            "moving-one",
            "RisUavRandom-v0",
            {"T_range": [100.0, 100.0], "user_speed": 3.0},
            "moving",
            ("MPC",),
            ("track",),
            20,
            RATE,
            "one Gauss-Markov user at 3 m/s, random layouts, T = 100 s",
            {"k": 1},
        ),
        Task(
            "moving-four",
            "RisUavMultiUser-v0",
            {"T": 100.0, "user_speed": 4.0},
            "moving",
            ("MPC",),
            ("track",),
            10,
            MIN_RATE,
            "four Gauss-Markov users at 4 m/s, T = 100 s",
            {"k": 10},
        ),
        *(
            Task(
                f"multi-uav-K{K}",
                "RisUavMultiUav-v0",
                {"K": K, "T": 200.0, "users": [list(p) for p in users]},
                "multi-uav",
                ("BCD-SCA",),
                ("heuristic",),
                10,
                MIN_RATE,
                f"{K} UAVs, {len(users)} users, one RIS, T = 200 s",
            )
            for K, users in ((2, LAYOUTS[4]), (3, LAYOUTS[6]))
        ),
    )
}
"""Every task, in table order. MPC re-plans from the users' positions held fixed (``baselines.
mobility.mpc``), every slot for one user and every 10 slots for four (``baselines.mobility.sweep``'s
periods)."""

QUICK_TASKS = ("paper-T100", "multiuser-T200")
"""``--quick``'s two tasks: their baselines take about a second a draw."""


def get_tasks(names: Sequence[str] | None) -> list[Task]:
    """The tasks named (all, in table order, for None); ``ValueError`` naming an unknown one."""
    if names is None:
        return list(TASKS.values())
    unknown = [n for n in names if n not in TASKS]
    if unknown:
        raise ValueError(f"--tasks {' '.join(unknown)}: no such task (the tasks: {', '.join(TASKS)})")
    if len(set(names)) != len(names):
        raise ValueError(f"--tasks {' '.join(names)}: a task named twice")
    return [TASKS[n] for n in names]


def make_env(task: Task) -> Any:
    return gym.make(task.env_id, **dict(task.env_kwargs))


# Baselines on one draw -------------------------------------------------------------------


def baseline_values(task: Task, seed: int) -> dict[str, float]:
    """Every method of ``task`` (``Task.methods``) on the draw of ``reset(seed=seed)``: its
    objective, and ``wall_time_s`` (all of them together), by method name."""
    began = time.perf_counter()
    values = _SCORERS[task.kind](task, seed)
    missing = [m for m in task.methods if m not in values]
    if missing:
        raise RuntimeError(f"task {task.name}: its baselines gave no {', '.join(missing)} (they gave {sorted(values)})")
    out = {m: float(values[m]) for m in task.methods}
    out["wall_time_s"] = time.perf_counter() - began
    return out


def _rate_values(task: Task, seed: int) -> dict[str, float]:
    """The setting's baselines (``baselines.settings``) through ``compare`` on the env's draw:
    designed on what each one's phase model lets it know, scored on the true channel."""

    env = make_env(task)
    env.reset(seed=seed)
    u = env.unwrapped
    methods = setting_of(task.env_id, task.env_kwargs).baselines(task.env_kwargs, {})
    methods = [m for m in methods if m.name in task.methods]
    results = compare(u.scenario, u.channel, methods, theta=u.theta)
    return {name: r.average_rate for name, r in results.items()}


def _schedule_values(task: Task, seed: int) -> dict[str, float]:
    """The setting's multi-user designs of the draw's ``Flight`` (layout and channels of the reset)."""
    from baselines.composition import flight_of

    flight = flight_of(make_env(task), seed)
    methods = setting_of(task.env_id, task.env_kwargs).baselines(task.env_kwargs, {})
    return {m.name: m.design(flight).min_rate for m in methods if m.name in task.methods}


def _bits_schedule_values(task: Task, seed: int) -> dict[str, float]:
    """The continuous designs flown through the b-bit env (``composition.quantised_after``)."""
    from baselines.composition import quantised_after

    kwargs = {k: v for k, v in task.env_kwargs.items() if k != "phase_bits"}
    bits = int(task.env_kwargs["phase_bits"])
    return {m: quantised_after(seed, bits, m, env_id=task.env_id, **kwargs) for m in task.methods}


def _energy_values(task: Task, seed: int) -> dict[str, float]:
    from baselines.energy.scores import score_draw

    env = make_env(task)
    env.reset(seed=seed)
    scenario = env.unwrapped.scenario
    # The env's scenario holds the bound its flights take (the objective's 5 m/s^2 unless a_max is given).
    draw = score_draw(scenario, seed, scenario.a_max)
    return {name: m["energy_efficiency"] for name, m in draw["methods"].items()}


def _moving_values(task: Task, seed: int) -> dict[str, float]:
    from baselines import mobility

    kwargs = dict(task.env_kwargs)
    scenario, channel, path = draw(task.env_id, kwargs, kwargs["user_speed"], seed)
    out = {}
    for name in task.methods:
        method = mobility.METHODS[name]
        result = method(scenario, channel, path, **task.options) if name == "MPC" else method(scenario, channel, path)
        out[name] = result.average_rate
    return out


def _multi_uav_values(task: Task, seed: int) -> dict[str, float]:
    """The several-UAV designs of the draw (``baselines.multi_uav_bcd.draw``), flown through the env."""
    d = multi_uav_bcd.draw(seed, **dict(task.env_kwargs))
    methods = setting_of(task.env_id, task.env_kwargs).baselines(task.env_kwargs, {})
    return {m.name: m.design(d).min_rate for m in methods if m.name in task.methods}


_SCORERS = {
    "rate": _rate_values,
    "schedule": _schedule_values,
    "bits-schedule": _bits_schedule_values,
    "energy": _energy_values,
    "moving": _moving_values,
    "multi-uav": _multi_uav_values,
}


# A policy on one draw --------------------------------------------------------------------


def fly_policy(task: Task, policy: Any, seed: int, env: Any = None) -> float:
    """The objective of ``policy`` (deterministic ``predict``) flying ``reset(seed=seed)`` of the
    task's env (``env``, made once by the caller, or a new one): the env's ``info["objective"]``
    (min user rate), its R-bar (one user), or for the energy task the efficiency of the flown
    trajectory on the draw's channel (``baselines.energy.efficiency``, as its baselines are
    scored)."""

    env = make_env(task) if env is None else env
    obs, _ = env.reset(seed=seed)
    state = None
    start = np.ones((1,), dtype=bool)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros((1,), dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    if task.kind == "energy":
        from baselines import energy

        u = env.unwrapped
        return float(energy.efficiency(u.scenario, u.channel, np.asarray(info["trajectory"], dtype=float))[0])
    return float(info["objective"] if "objective" in info else info["average_rate"])


# Scores ----------------------------------------------------------------------------------


def per_draw(task: Task, baselines: Mapping[str, Mapping[str, float]], seeds: Sequence[int]) -> tuple[Any, Any]:
    """(R_opt, R_heur) on ``seeds``, each the best of its methods on every draw, as arrays."""

    rows = [baselines[str(s)] for s in seeds]
    reference = np.array([max(r[m] for m in task.reference) for r in rows])
    heuristic = np.array([max(r[m] for m in task.heuristics) for r in rows])
    return reference, heuristic


def normalised(R: Any, R_opt: Any, R_heur: Any) -> float | None:
    """(mean R - mean R_heur) / (mean R_opt - mean R_heur); None where the heuristic is not
    below the optimiser on these draws."""

    gap = float(np.mean(R_opt) - np.mean(R_heur))
    if not gap > 0:
        return None
    return float((np.mean(R) - np.mean(R_heur)) / gap)


def _normalised_ci(R: Any, R_opt: Any, R_heur: Any, level: float = 0.95) -> list[float] | None:
    """Percentile-bootstrap CI of ``normalised`` over draws (paired: a draw keeps its three values)."""
    from scipy import stats

    if len(R) < 2:
        return None

    def statistic(r: Any, o: Any, h: Any, axis: int = -1) -> Any:
        gap = o.mean(axis=axis) - h.mean(axis=axis)
        return np.divide(r.mean(axis=axis) - h.mean(axis=axis), gap, out=np.full_like(gap, np.nan), where=gap > 0)

    result = stats.bootstrap(
        (np.asarray(R), np.asarray(R_opt), np.asarray(R_heur)),
        statistic,
        paired=True,
        vectorized=True,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=level,
        method="percentile",
        rng=np.random.default_rng(0),
    )
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    return None if math.isnan(low) or math.isnan(high) else [low, high]


def task_summary(
    task: Task, baselines: Mapping[str, Mapping[str, float]], seeds: Sequence[int], runs: Sequence[Sequence[float]]
) -> dict[str, Any]:
    """The scores of one entry on ``task``: ``runs`` holds each run's objective on the draws
    ``seeds``, in that order; ``baselines`` the methods' values by ``str(seed)``.

    Returns the mean ratio R / R_opt over runs and draws with its bootstrap CI over draws (each
    draw's ratio averaged over the runs), each run's normalised score, their mean and a CI of it
    over draws, and the means of R, R_opt and R_heur."""

    R_opt, R_heur = per_draw(task, baselines, seeds)
    R = np.asarray(runs, dtype=float)
    if R.ndim != 2 or R.shape[1] != len(seeds) or R.shape[0] < 1:
        raise ValueError(f"task {task.name}: runs of shape {R.shape}, expected (runs >= 1, {len(seeds)} draws)")
    ratio = R / R_opt
    draw_ratio = ratio.mean(axis=0)
    mean_R = R.mean(axis=0)
    scores = [normalised(r, R_opt, R_heur) for r in R]
    defined = normalised(mean_R, R_opt, R_heur) is not None
    return {
        "draws": len(seeds),
        "runs": int(R.shape[0]),
        "mean_R": float(R.mean()),
        "mean_R_opt": float(R_opt.mean()),
        "mean_R_heur": float(R_heur.mean()),
        "heuristic_ratio": float((R_heur / R_opt).mean()),
        "ratio_mean": float(ratio.mean()),
        "ratio_ci95": list(bootstrap_ci(draw_ratio)),
        "ratio_worst": float(ratio.min()),
        "normalised_runs": scores,
        "normalised_mean": float(np.mean(scores)) if defined else None,
        "normalised_ci95": _normalised_ci(mean_R, R_opt, R_heur) if defined else None,
        "undefined": None if defined else "the heuristic is not below the optimiser on these draws",
    }


def score_matrix(summaries: Mapping[str, Mapping[str, Any]], tasks: Sequence[str]) -> Any:
    """An entry's normalised scores as the (runs, tasks) matrix rliable takes, the tasks in
    ``tasks`` order; ``ValueError`` where they hold different numbers of runs."""

    counts = {t: summaries[t]["runs"] for t in tasks}
    if len(set(counts.values())) != 1:
        raise ValueError(f"runs per task differ ({counts}): the stratified bootstrap needs as many on every task")
    return np.array([summaries[t]["normalised_runs"] for t in tasks], dtype=float).T


AGGREGATE_NAMES = ("IQM", "mean")


def _interval_estimates(scores: Mapping[str, Any], func: Any, reps: int, seed: int) -> tuple[Any, Any]:
    """``rliable.library.get_interval_estimates`` seeded with a ``RandomState`` (arch, under
    rliable, warns that it will take a ``Generator`` instead: the seeded state is what makes
    the CIs reproducible, so that warning is silenced)."""

    from rliable import library as rly

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        return rly.get_interval_estimates(dict(scores), func, reps=reps, random_state=np.random.RandomState(seed))


def _iqm_and_mean(scores: Any) -> Any:
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(scores), metrics.aggregate_mean(scores)])


def aggregate(matrices: Mapping[str, Any], reps: int = 2000, seed: int = 0) -> dict[str, dict[str, Any]]:
    """Per entry (its (runs, tasks) matrix of normalised scores): the IQM and the mean with their
    stratified-bootstrap 95% CIs (``rliable.library.get_interval_estimates``, ``reps`` resamples,
    seeded)."""
    points, intervals = _interval_estimates(matrices, _iqm_and_mean, reps, seed)
    out: dict[str, dict[str, Any]] = {}
    for name in matrices:
        out[name] = {
            stat: {
                "value": float(points[name][i]),
                "ci95": [float(intervals[name][0, i]), float(intervals[name][1, i])],
            }
            for i, stat in enumerate(AGGREGATE_NAMES)
        }
    return out


def improvement(x: Any, y: Any, reps: int = 2000, seed: int = 0) -> dict[str, Any]:
    """P(X > Y), the probability of improvement of the entry with score matrix ``x`` over ``y``
    (same tasks), with its stratified-bootstrap 95% CI (rliable)."""
    from rliable import metrics

    points, intervals = _interval_estimates({"x,y": (x, y)}, metrics.probability_of_improvement, reps, seed)
    ci = np.asarray(intervals["x,y"]).ravel()
    return {"value": float(points["x,y"]), "ci95": [float(ci[0]), float(ci[1])]}


def performance_profiles(matrices: Mapping[str, Any], taus: Any, reps: int = 2000, seed: int = 0) -> tuple[Any, Any]:
    """rliable's performance profiles (``score_distributions``: the fraction of runs with a
    normalised score above each tau) with their stratified-bootstrap CIs, as
    ``create_performance_profile`` computes them, seeded."""
    from rliable import library as rly

    return _interval_estimates(matrices, lambda scores: rly.score_distributions(scores, taus), reps, seed)
