"""``python results/jax/ppo/run.py``: JAX PPO against SB3 PPO on RisUav-v0, trained and timed in one run.

1. The configuration: the candidate of ``selection.json`` (``tune.py``, validation draws) with the
   best mean ratio to SCA.
2. SB3 PPO, ``ris-uav train --algo ppo`` with agents/hyperparams/ppo.yml's RisUav-v0 entry for
   ``SB3_STEPS`` steps (one evaluation and one checkpoint, at the end: the periodic ones would
   add flights to its time), and JAX PPO, ``ris-uav train --algo ppo --backend jax`` with the
   chosen configuration, one after the other, each a fresh process on one thread (torch's
   ``--threads 1``; XLA's ``--threads 1``). Wall time: the whole process (imports, JAX's
   compilation, the final evaluation flight included) and the training call alone (``run.json``).
3. Both policies, SCA (``baselines.sca``) and the heuristic HT/PB fly the same ``TEST_DRAWS`` test
   draws (``ris_uav_env.seeds.test_seeds``), scored by ``baselines.compare``: ratio to SCA per
   draw, mean with a 95% percentile-bootstrap CI (``baselines.stats.bootstrap_ci``).

Writes ``summary.json`` and ``summary.md`` beside this file (the two runs' folders go to a
temporary folder; the JAX policy is kept as ``model.zip``, the one model format of both backends
since this record was made: the committed ``policy.npz`` is the recorded run's, of the format
before, read by ``agents.jax_ppo.load_policy``); ``run.log`` is its output
(``python results/jax/ppo/run.py > results/jax/ppo/run.log``). ``summary.md`` is a function of
``summary.json`` (``markdown``).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from baselines.stats import bootstrap_ci  # noqa: E402
from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text  # noqa: E402
from ris_uav_env.seeds import test_seeds  # noqa: E402

SB3_STEPS = 300_000
TEST_DRAWS = 100
SEED = 0


def chosen() -> tuple[str, dict[str, Any]]:
    """The name and ``PPOConfig`` overrides of the best candidate on validation draws."""
    record = json.loads((HERE / "selection.json").read_text())
    name = max(record["candidates"], key=lambda n: record["candidates"][n]["ratio_mean"])
    return name, record["candidates"][name]["config"]


CPU_S: dict[str, float] = {}
"""CPU time (user + system) of each timed process, s, by its wall-time key: on a shared machine it
depends less on the other jobs than the wall time does."""


def timed(key: str, argv: list[str], **env_vars: str) -> float:
    """Run ``python -m agents.cli ARGV`` to its end (with ``env_vars`` set); its wall time, s (and
    its CPU time into ``CPU_S[key]``)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT), **env_vars}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "agents.cli", *argv], check=True, cwd=ROOT, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU_S[key] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall


def ratio(rates: list[float], reference: list[float]) -> dict[str, Any]:
    values = np.asarray(rates) / np.asarray(reference)
    return {"mean": float(values.mean()), "ci95": bootstrap_ci(values), "worst": float(values.min())}


def main() -> int:
    from agents.policy import load_policy, read_model
    from baselines.compare import HeuristicMethod, PolicyMethod, ScaMethod, compare
    from ris_uav_env.phases import draw_flight
    from ris_uav_env.scenario import Scenario

    record: dict[str, Any] = {**provenance("python results/jax/ppo/run.py"), "load_average_at_start": os.getloadavg()}
    name, overrides = chosen()
    jax_steps = overrides["total_timesteps"]
    params = [f"{k}={v!r}" for k, v in overrides.items() if k != "total_timesteps"]
    work = Path(tempfile.mkdtemp(prefix="jax-ppo-run-"))
    sb3_argv = ["train", "--algo", "ppo", "--timesteps", str(SB3_STEPS), "--seed", str(SEED), "--threads", "1"]
    sb3_argv += ["--eval-freq", str(SB3_STEPS), "--eval-episodes", "1", "--checkpoint-freq", str(SB3_STEPS)]
    sb3_argv += ["--no-progress", "--out", str(work / "sb3")]
    jax_argv = ["train", "--algo", "ppo", "--backend", "jax", "--timesteps", str(jax_steps), "--seed", str(SEED)]
    jax_argv += ["--threads", "1", "--eval-episodes", "1", "--out", str(work / "jax"), "--params", *params]
    # JAX's persistent compilation cache, empty for the timed run; a second, identical run reads
    # it (what a user's rerun of a configuration costs), timed beside it, not instead of it.
    cache = {"JAX_COMPILATION_CACHE_DIR": str(work / "xla-cache"), "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    wall = {"sb3": timed("sb3", sb3_argv), "jax": timed("jax", jax_argv, **cache)}
    warm_argv = [a if a != str(work / "jax") else str(work / "jax-warm") for a in jax_argv]
    wall["jax_warm_cache"] = timed("jax_warm_cache", warm_argv, **cache)
    runs = {k: json.loads((work / k / "run.json").read_text()) for k in ("sb3", "jax", "jax-warm")}
    first, rerun = (read_model(work / k / "model.zip").state_dict for k in ("jax", "jax-warm"))
    if any(not np.array_equal(first[name].numpy(), rerun[name].numpy()) for name in first):
        raise RuntimeError("the rerun of the JAX configuration trained other weights")
    shutil.copyfile(work / "jax" / "model.zip", HERE / "model.zip")

    scenario = Scenario()
    seeds = test_seeds(TEST_DRAWS)
    methods = [
        PolicyMethod(load_policy(HERE / "model.zip"), name="JAX PPO"),
        PolicyMethod(load_policy(work / "sb3" / "model.zip"), name="SB3 PPO"),
        ScaMethod(),
        HeuristicMethod(),
    ]
    rates: dict[str, list[float]] = {m.name: [] for m in methods}
    for seed in seeds:
        channel, theta = draw_flight(scenario, seed, "random")
        for method, result in compare(scenario, channel, methods, theta).items():
            rates[method].append(result.average_rate)
    shutil.rmtree(work)
    sca = rates["JT&PB"]
    record.update(
        chosen={"name": name, "config": overrides},
        commands={"sb3": "ris-uav " + " ".join(sb3_argv), "jax": "ris-uav " + " ".join(jax_argv)},
        steps={"sb3": SB3_STEPS, "jax": jax_steps},
        process_wall_time_s=wall,
        process_cpu_time_s=CPU_S,
        training_wall_time_s={k.replace("-", "_"): runs[k]["wall_time_s"] for k in runs},
        speedup={
            "process": wall["sb3"] / wall["jax"],
            "training": runs["sb3"]["wall_time_s"] / runs["jax"]["wall_time_s"],
            "training_warm_cache": runs["sb3"]["wall_time_s"] / runs["jax-warm"]["wall_time_s"],
            "process_cpu": CPU_S["sb3"] / CPU_S["jax"],
        },
        seeds=seeds,
        average_rate=rates,
        ratio_to_sca={n: ratio(rates[n], sca) for n in ("JAX PPO", "SB3 PPO", "HT/PB")},
        load_average_at_end=os.getloadavg(),
    )
    write_json(HERE / "summary.json", record)
    write_text(HERE / "summary.md", markdown(record))
    print(markdown(record))
    return 0


def markdown(record: dict[str, Any]) -> str:
    r, wall, train = record["ratio_to_sca"], record["process_wall_time_s"], record["training_wall_time_s"]
    cpu = record["process_cpu_time_s"]

    def cell(n: str) -> str:
        return f"{r[n]['mean']:.4f} ({r[n]['ci95'][0]:.4f}-{r[n]['ci95'][1]:.4f})"

    rows = [
        ("JAX PPO", record["steps"]["jax"], cell("JAX PPO"), f"{r['JAX PPO']['worst']:.4f}", f"{train['jax']:.1f}",
         f"{wall['jax']:.1f}", f"{cpu['jax']:.1f}"),
        ("SB3 PPO", record["steps"]["sb3"], cell("SB3 PPO"), f"{r['SB3 PPO']['worst']:.4f}", f"{train['sb3']:.1f}",
         f"{wall['sb3']:.1f}", f"{cpu['sb3']:.1f}"),
        ("HT/PB (heuristic)", "-", cell("HT/PB"), f"{r['HT/PB']['worst']:.4f}", "-", "-", "-"),
    ]  # fmt: skip
    seeds = record["seeds"]
    m = record["machine"]
    return "\n".join(
        [
            "# PPO in JAX against SB3 PPO on RisUav-v0",
            "",
            f"Test draws: seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} draws), scored once. Ratio = R-bar / SCA's "
            "(JT&PB) per draw, mean (95% percentile-bootstrap CI). Both agents trained and timed in this run, one "
            f"after the other, seed {SEED}, each in a fresh process on one thread, on `{m['uname']}` with "
            f"{m['nproc']} CPUs shared with other jobs (load average {record['load_average_at_start'][0]:.1f} at the "
            f"start, {record['load_average_at_end'][0]:.1f} at the end; the wall times depend on that load).",
            "",
            *markdown_table(
                [
                    "agent",
                    "--timesteps",
                    "ratio to SCA (95% CI)",
                    "worst",
                    "training wall s",
                    "process wall s",
                    "process CPU s",
                ],
                rows,
            ),
            "",
            f"Speedup of JAX PPO over SB3 PPO: {record['speedup']['training']:.1f}x in training wall time "
            "(compilation included), "
            f"{record['speedup']['process']:.1f}x in process wall time (imports and the final evaluation flight "
            f"included), {record['speedup']['process_cpu']:.1f}x in process CPU time. Target: >= 10x. "
            f"A rerun of the same JAX command with JAX's persistent compilation cache filled by the first "
            f"(same weights, checked): {train['jax_warm']:.1f} s training, {wall['jax_warm_cache']:.1f} s process, "
            f"{record['speedup']['training_warm_cache']:.1f}x SB3's training wall time.",
            "",
            "Each trains whole rollouts: SB3 rounds `--timesteps` up, JAX down (the steps trained are in "
            "`run.log`, this script's output).",
            "",
            f"JAX configuration: `{record['chosen']['name']}`, chosen on validation draws (`selection.md`): "
            + ", ".join(f"{k}={v}" for k, v in record["chosen"]["config"].items())
            + ".",
            "",
            f"- SB3: `{record['commands']['sb3']}`",
            f"- JAX: `{record['commands']['jax']}`",
            "",
            *provenance_markdown(record),
            "",
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
