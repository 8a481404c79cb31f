"""``python results/jax/ppo/tune.py [NAME ...]``: choose the JAX PPO configuration on validation draws.

Each candidate of ``CANDIDATES`` (``agents.jax_ppo.PPOConfig`` overrides) trains once, seed 0, on
``RisUav-v0`` (``agents.jax_ppo.make_train(...).fit``), and its policy flies the NumPy env on
``VALIDATION_DRAWS`` validation draws (``ris_uav_env.seeds.validation_seeds``); the score is its
R-bar over SCA's (``baselines.sca`` through ``baselines.compare``) per draw. No test draw is read:
``run.py`` scores the chosen one on the test range, once. Writes ``selection.json`` and
``selection.md`` beside this file, after every candidate (a cut-off run keeps what it did); the
candidates of an earlier run on the same draws are kept (``tune.py NAME`` adds or redoes NAME).
Training time is the wall and CPU time of ``fit`` (compilation included) in one process, with
XLA on one thread.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

import numpy as np  # noqa: E402

from agents.evaluate import fly_batched  # noqa: E402
from agents.jax_ppo import NumpyPolicy, config_from, make_train, policy_arrays  # noqa: E402
from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text  # noqa: E402
from ris_uav_env.scenario import Scenario  # noqa: E402
from ris_uav_env.seeds import check_not_test, validation_seeds  # noqa: E402

VALIDATION_DRAWS = 20
SB3_LIKE = {"n_envs": 8, "n_steps": 1024, "n_epochs": 10, "n_minibatches": 16, "anneal_lr": False}
"""agents/hyperparams/ppo.yml's RisUav-v0 entry: 8 envs x 1024 slots, 10 epochs of minibatches of 512."""
FAST = {**SB3_LIKE, "n_envs": 32, "n_steps": 256, "anneal_lr": True}
CANDIDATES: dict[str, dict[str, Any]] = {
    "sb3-like": {**SB3_LIKE, "total_timesteps": 300_000},
    "32x256": {**SB3_LIKE, "n_envs": 32, "n_steps": 256, "total_timesteps": 300_000},
    "32x256-anneal": {**SB3_LIKE, "n_envs": 32, "n_steps": 256, "anneal_lr": True, "total_timesteps": 300_000},
    "32x256-anneal-lr6e-4": {
        **SB3_LIKE,
        "n_envs": 32,
        "n_steps": 256,
        "anneal_lr": True,
        "learning_rate": 6e-4,
        "total_timesteps": 300_000,
    },
    "32x256-anneal-5ep-mb1024": {
        **SB3_LIKE,
        "n_envs": 32,
        "n_steps": 256,
        "anneal_lr": True,
        "n_epochs": 5,
        "n_minibatches": 8,
        "learning_rate": 6e-4,
        "total_timesteps": 300_000,
    },
    "32x256-anneal-lr1e-3": {**FAST, "learning_rate": 1e-3, "total_timesteps": 300_000},
    "sb3-like-600k": {**SB3_LIKE, "total_timesteps": 600_000},
    "32x256-anneal-lr6e-4-600k": {**FAST, "learning_rate": 6e-4, "total_timesteps": 600_000},
    "sb3-like-1M": {**SB3_LIKE, "total_timesteps": 1_000_000},
    "32x256-anneal-lr6e-4-1200k": {**FAST, "learning_rate": 6e-4, "total_timesteps": 1_200_000},
    "32x256-anneal-lr6e-4-2400k": {**FAST, "learning_rate": 6e-4, "total_timesteps": 2_400_000},
    "128x64-anneal-lr6e-4-1200k": {
        **FAST,
        "n_envs": 128,
        "n_steps": 64,
        "learning_rate": 6e-4,
        "total_timesteps": 1_200_000,
    },
    "64x128-anneal-lr6e-4-1200k": {
        **FAST,
        "n_envs": 64,
        "n_steps": 128,
        "learning_rate": 6e-4,
        "total_timesteps": 1_200_000,
    },
    "32x256-anneal-lr6e-4-h32": {**FAST, "learning_rate": 6e-4, "hidden": (32, 32), "total_timesteps": 300_000},
    "32x256-anneal-lr6e-4-h32-600k": {**FAST, "learning_rate": 6e-4, "hidden": (32, 32), "total_timesteps": 600_000},
}


def sca_rates(scenario: Scenario, seeds: list[int]) -> tuple[list[float], list[float]]:
    """R-bar of SCA (JT&PB) and of the heuristic (HT/PB) on each draw, by ``baselines.compare``."""
    from baselines.compare import HeuristicMethod, ScaMethod, compare
    from ris_uav_env.phases import draw_flight

    sca, heuristic = [], []
    for seed in seeds:
        channel, theta = draw_flight(scenario, seed, "random")
        results = compare(scenario, channel, [ScaMethod(), HeuristicMethod()], theta)
        sca.append(results["JT&PB"].average_rate)
        heuristic.append(results["HT/PB"].average_rate)
    return sca, heuristic


def train_and_score(overrides: dict[str, Any], seed: int, scenario: Scenario, seeds: list[int]) -> dict[str, Any]:
    """Train one configuration and fly its policy on ``seeds`` (NumPy vector env)."""
    from ris_uav_env import functional

    config = config_from(overrides)
    wall, cpu = time.perf_counter(), time.process_time()
    env, params = functional.make("RisUav-v0")
    trainer = make_train(env, params, config)
    runner, metrics = trainer.fit(seed)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    policy = NumpyPolicy(policy_arrays(runner, trainer.unravel, config), {})
    rates, _ = fly_batched(policy, scenario, seeds)
    returns = np.asarray(metrics["episode_return"]) / scenario.N
    return {
        "config": overrides,
        "steps": config.steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "rates": rates.tolist(),
        "training_average_rate": [None if np.isnan(r) else float(r) for r in returns],
    }


def main(names: list[str]) -> int:
    unknown = [n for n in names if n not in CANDIDATES]
    if unknown:
        raise SystemExit(f"tune.py: error: unknown candidates {unknown}; expected some of {list(CANDIDATES)}")
    scenario = Scenario()
    seeds = validation_seeds(VALIDATION_DRAWS)
    check_not_test(seeds, "the JAX PPO configuration choice")
    command = " ".join(["python", "results/jax/ppo/tune.py", *names])
    record: dict[str, Any] = {**provenance(command), "seeds": seeds}
    path = HERE / "selection.json"
    earlier = json.loads(path.read_text()) if path.is_file() else None
    if earlier is not None and earlier["seeds"] == seeds:
        # The candidates of earlier runs stay, each with its own command and date.
        record.update(sca=earlier["sca"], heuristic=earlier["heuristic"], candidates=earlier["candidates"])
    else:
        sca, heuristic = sca_rates(scenario, seeds)
        record.update(sca=sca, heuristic=heuristic, candidates={})
    for name in names or list(CANDIDATES):
        result = {"command": command, "date_utc": provenance()["date_utc"]}
        result.update(train_and_score(CANDIDATES[name], 0, scenario, seeds))
        ratio = np.asarray(result["rates"]) / np.asarray(record["sca"])
        result.update(ratio_mean=float(ratio.mean()), ratio_worst=float(ratio.min()))
        record["candidates"][name] = result
        print(f"{name}: ratio {ratio.mean():.4f} (worst {ratio.min():.4f}), {result['wall_s']:.1f} s wall", flush=True)
        write(record)
    return 0


def write(record: dict[str, Any]) -> None:
    rows = [
        (
            f"`{name}`",
            c["steps"],
            f"{c['ratio_mean']:.4f}",
            f"{c['ratio_worst']:.4f}",
            f"{c['wall_s']:.1f}",
            f"{c['cpu_s']:.1f}",
            ", ".join(f"{k}={v}" for k, v in c["config"].items()),
        )
        for name, c in record["candidates"].items()
    ]
    heuristic = np.asarray(record["heuristic"]) / np.asarray(record["sca"])
    lines = [
        "# JAX PPO on RisUav-v0: the configuration chosen on validation draws",
        "",
        f"Validation draws: seeds {record['seeds'][0]}-{record['seeds'][-1]} ({len(record['seeds'])} draws); "
        f"ratio = R-bar / SCA's per draw, mean and worst. The heuristic HT/PB scores {heuristic.mean():.4f} "
        f"(worst {heuristic.min():.4f}) on them. One training seed (0) per candidate; wall and CPU time of the "
        "whole training call, compilation included, XLA on one thread, on a machine shared with other jobs "
        "(the wall time depends on their load; the CPU time less so).",
        "",
        *markdown_table(["candidate", "steps", "ratio", "worst", "wall s", "CPU s", "PPOConfig overrides"], rows),
        "",
        "The candidates come from one or more runs of `tune.py` on these draws; `selection.json` has each "
        "one's command and date. The provenance below is the latest run's.",
        "",
        *provenance_markdown(record),
        "",
    ]
    write_json(HERE / "selection.json", record)
    write_text(HERE / "selection.md", "\n".join(lines))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
