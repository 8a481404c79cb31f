"""Single and vector env throughput before and after the architecture refactor, in one process.

The package as of ``--before`` (a git revision) is extracted from the repository's history
into a temporary folder under another name (``before_ris_uav_env``), so both versions run
interleaved in the same process with the same CartPole references: the machine is shared
and noisy, and only ratios measured side by side compare. Each measurement is repeated
``--repeats`` times, alternating, and the best kept (interference only slows a run down).

    python results/refactor/bench_before_after.py --before ef7ff01 --instructions --out results/refactor

``--instructions`` adds a load-independent measure: the CPU instructions of one single-env
step, counted by valgrind's callgrind (the difference between runs of 40 000 and 20 000
steps, so imports and set-up cancel), for both versions.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def extract(revision: str, into: Path) -> None:
    """``ris_uav_env`` at ``revision`` as the package ``before_ris_uav_env`` under ``into``."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", revision, "ris_uav_env"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "ris_uav_env").rename(into / "before_ris_uav_env")
    for path in (into / "before_ris_uav_env").glob("*.py"):
        path.write_text(path.read_text().replace("ris_uav_env", "before_ris_uav_env"))


def single_rate(env, steps: int) -> float:
    env.reset(seed=0)
    actions = list(np.random.default_rng(0).uniform(-1, 1, (16, 2)).astype(np.float32))
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i % 16])
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def cartpole_rate(env, steps: int) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(i % 2)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_rate(env, calls: int, discrete: bool = False) -> float:
    K = env.num_envs
    rng = np.random.default_rng(K)
    actions = rng.integers(0, 2, (16, K)) if discrete else rng.uniform(-1, 1, (16, K, 2)).astype(np.float32)
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(calls):
        env.step(actions[i % 16])
    return K * calls / (time.perf_counter() - start)


def _steps_only(version: str, steps: int, before: str) -> None:
    """Fly ``steps`` single-env steps of ``version`` ("before" or "after"), nothing else."""
    if version == "before":
        tmp = tempfile.mkdtemp()
        extract(before, Path(tmp))
        sys.path.insert(0, tmp)
        from before_ris_uav_env.env import RisUavEnv as Env
    else:
        from ris_uav_env import RisUavEnv as Env
    single_rate(Env(), steps)


def instructions_per_step(version: str, before: str) -> float:
    counts = []
    for steps in (20_000, 40_000):
        done = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--callgrind-out-file=/dev/null",
                sys.executable,
                __file__,
                "--steps-only",
                version,
                "--steps",
                str(steps),
                "--before",
                before,
            ],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": "0"},
        )
        counts.append(int(re.search(r"Collected : (\d+)", done.stderr).group(1)))
    return (counts[1] - counts[0]) / 20_000


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="ef7ff01", help="git revision of the 'before' package")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--steps", type=int, default=60_000, help="single-env steps per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1024])
    parser.add_argument("--calls", type=int, default=740, help="vector steps per measurement (one flight)")
    parser.add_argument("--out", type=Path, default=None, help="folder for before_after.md/json (default: print)")
    parser.add_argument("--instructions", action="store_true", help="also count instructions per step (valgrind)")
    parser.add_argument("--steps-only", choices=["before", "after"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.steps_only:
        _steps_only(args.steps_only, args.steps, args.before)
        return 0

    from gymnasium.envs.classic_control.cartpole import CartPoleEnv, CartPoleVectorEnv

    from ris_uav_env import RisUavEnv, RisUavVectorEnv
    from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text

    with tempfile.TemporaryDirectory() as tmp:
        extract(args.before, Path(tmp))
        sys.path.insert(0, tmp)
        from before_ris_uav_env.env import RisUavEnv as BeforeEnv
        from before_ris_uav_env.vector import RisUavVectorEnv as BeforeVector

        single = {"before": BeforeEnv(), "after": RisUavEnv(), "CartPole-v1": CartPoleEnv()}
        best = {name: 0.0 for name in single}
        for _ in range(args.repeats):
            for name, env in single.items():
                measure = cartpole_rate if name == "CartPole-v1" else single_rate
                best[name] = max(best[name], measure(env, args.steps))
        rows = [
            ["single", name, f"{best[name] / 1e3:.1f} k", f"{best[name] / best['CartPole-v1']:.3f}x"] for name in best
        ]
        record = {**provenance(), "before": args.before, "repeats": args.repeats, "single": best, "vector": {}}
        for K in args.sizes:
            vector = {
                "before": BeforeVector(num_envs=K),
                "after": RisUavVectorEnv(num_envs=K),
                "CartPoleVectorEnv": CartPoleVectorEnv(num_envs=K),
            }
            vbest = {name: 0.0 for name in vector}
            for _ in range(args.repeats):
                for name, env in vector.items():
                    vbest[name] = max(vbest[name], vector_rate(env, args.calls, name == "CartPoleVectorEnv"))
            record["vector"][str(K)] = vbest
            rows += [
                [f"vector, {K} envs", name, f"{v / 1e6:.2f} M", f"{v / vbest['CartPoleVectorEnv']:.3f}x"]
                for name, v in vbest.items()
            ]
    if args.instructions:
        record["instructions_per_step"] = {v: instructions_per_step(v, args.before) for v in ("before", "after")}
    lines = [
        "# Env throughput before and after the architecture refactor",
        "",
        *provenance_markdown(record),
        "",
        f"`before` = `ris_uav_env` at {args.before}, `after` = the working tree; best of {args.repeats} "
        "interleaved repetitions in one process; ratio = steps/s over the CartPole reference of the same run.",
        "",
        *markdown_table(["env", "version", "steps/s", "ratio to CartPole"], rows),
        "",
        f"after / before: single {best['after'] / best['before']:.3f}; "
        + "; ".join(f"vector {K} {v['after'] / v['before']:.3f}" for K, v in record["vector"].items()),
        "",
    ]
    if args.instructions:
        counts = record["instructions_per_step"]
        lines += [
            "Instructions per single-env step (callgrind, independent of the machine's load): "
            f"before {counts['before']:.0f}, after {counts['after']:.0f}, "
            f"after / before {counts['after'] / counts['before']:.3f}.",
            "",
        ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        write_json(args.out / "before_after.json", record)
        write_text(args.out / "before_after.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
