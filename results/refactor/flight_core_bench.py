"""Single and vector env throughput before and after the flight core (issue 22), in one process.

The package as of ``--before`` (a git revision: the multi-user env still in its own shells,
``multiuser_env.py``) is extracted under another name (``before_ris_uav_env``, as
``bench_before_after.py`` does), and with ``--middle`` a second revision too
(``middle_ris_uav_env``: e.g. main before this branch, with the energy of every step of
issue 23), so all versions run interleaved in the same process with the same CartPole
references. Each measurement is repeated ``--repeats`` times, alternating,
and the best kept (interference only slows a run down). Rates are steps per second of the
process's CPU time (``time.process_time``), which the other jobs of a loaded machine disturb
far less than the wall clock (the time the process waits for a core is not counted). Settings: ``RisUav-v0`` and
``RisUavMultiUser-v0``, as a single env and as the native vector env at ``--sizes``.

    python results/refactor/flight_core_bench.py --before 727cce7 --middle d4b0517 --instructions --out results/refactor

``--callgrind-sizes 1024 8192`` counts the instructions of one vector-env call at those sizes too.

``--instructions`` adds the CPU instructions of one single-env step counted by valgrind's
callgrind (the difference between runs of 2 and 1 times ``--callgrind-steps`` steps, so
imports and set-up cancel): independent of the machine's load.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_before_after import extract

from ris_uav_env.records import markdown_table

SETTINGS = {"RisUav-v0": "paper", "RisUavMultiUser-v0": "multiuser"}


def make(version: str, setting: str, num_envs: int | None = None) -> Any:
    """The single (``num_envs`` None) or vector env of ``setting`` in ``version`` ("before",
    "middle": a flight core like "after", or "after")."""
    if version in ("middle", "after"):
        package = "ris_uav_env" if version == "after" else "middle_ris_uav_env"
        if num_envs is None:
            return importlib.import_module(f"{package}.env").RisUavEnv(variant=setting)
        return importlib.import_module(f"{package}.vector").RisUavVectorEnv(num_envs=num_envs, variant=setting)
    if setting == "multiuser":
        shells = importlib.import_module("before_ris_uav_env.multiuser_env")
        if num_envs is None:
            return shells.RisUavMultiUserEnv()
        return shells.RisUavMultiUserVectorEnv(num_envs=num_envs)
    if num_envs is None:
        return importlib.import_module("before_ris_uav_env.env").RisUavEnv()
    return importlib.import_module("before_ris_uav_env.vector").RisUavVectorEnv(num_envs=num_envs)


def single_rate(env: Any, steps: int, discrete: bool = False) -> float:
    """Steps per CPU second of the single env ``env`` (CartPole's with ``discrete``)."""
    env.reset(seed=0)
    if discrete:
        actions: list[Any] = [0, 1] * 8
    else:
        actions = list(np.random.default_rng(0).uniform(-1, 1, (16, *env.action_space.shape)).astype(np.float32))
    start = time.process_time()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i % 16])
        if terminated or truncated:
            env.reset()
    return steps / (time.process_time() - start)


def vector_rate(env: Any, calls: int, discrete: bool = False) -> float:
    K = env.num_envs
    rng = np.random.default_rng(K)
    if discrete:
        actions = rng.integers(0, 2, (16, K))
    else:
        actions = rng.uniform(-1, 1, (16, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=0)
    start = time.process_time()
    for i in range(calls):
        env.step(actions[i % 16])
    return K * calls / (time.process_time() - start)


def extract_as(revision: str, into: Path, name: str) -> None:
    """``ris_uav_env`` at ``revision`` as the package ``name`` under ``into`` (``extract``'s
    ``before_ris_uav_env`` renamed)."""
    staging = into / f"staging-{name}"
    staging.mkdir()
    extract(revision, staging)
    package = into / name
    (staging / "before_ris_uav_env").rename(package)
    for path in package.glob("*.py"):
        path.write_text(path.read_text().replace("before_ris_uav_env", name))


def _steps_only(version: str, setting: str, steps: int, revision: str, num_envs: int | None) -> None:
    """Fly ``steps`` single-env steps (vector-env calls with ``num_envs``) of ``version`` (at
    ``revision`` unless "after"), nothing else (for callgrind)."""
    if version != "after":
        tmp = tempfile.mkdtemp()
        extract_as(revision, Path(tmp), f"{version}_ris_uav_env")
        sys.path.insert(0, tmp)
    if num_envs is None:
        single_rate(make(version, setting), steps)
    else:
        vector_rate(make(version, setting, num_envs), steps)


def instructions_per_step(version: str, setting: str, revision: str, steps: int, num_envs: int | None = None) -> float:
    """Instructions of one single-env step, or of one vector-env call of ``num_envs`` envs."""
    counts = []
    for n in (steps, 2 * steps):
        argv = [sys.executable, __file__, "--steps-only", version, setting, "--steps", str(n), "--before", revision]
        if num_envs is not None:
            argv += ["--steps-envs", str(num_envs)]
        done = subprocess.run(
            ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *argv],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": "0"},
        )
        counts.append(int(re.search(r"Collected : (\d+)", done.stderr).group(1)))
    return (counts[1] - counts[0]) / steps


def _instruction_lines(title: str, counts: dict[str, dict[str, float]], versions: list[str]) -> list[str]:
    return [
        f"{title} (callgrind, independent of the machine's load):",
        "",
        *markdown_table(
            ["env", *versions, *_ratio_names(versions)],
            [[name, *(f"{c[v]:.0f}" for v in versions), *_ratios(c, versions)] for name, c in counts.items()],
        ),
        "",
    ]


def _ratio_names(versions: list[str]) -> list[str]:
    return [f"{v} / before" for v in versions[1:]]


def _ratios(values: dict[str, float], versions: list[str]) -> list[str]:
    """Each later version's value over the first's, to three decimals."""
    return [f"{values[v] / values[versions[0]]:.3f}" for v in versions[1:]]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="727cce7", help="git revision of the 'before' package")
    parser.add_argument("--middle", default=None, help="git revision of a third package, measured between them")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--steps", type=int, default=30_000, help="single-env steps per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1024, 8192])
    parser.add_argument("--calls", type=int, default=200, help="vector steps per measurement")
    parser.add_argument("--out", type=Path, default=None, help="folder for flight_core.md/json (default: print)")
    parser.add_argument("--instructions", action="store_true", help="also count instructions per step (valgrind)")
    parser.add_argument("--callgrind-steps", type=int, default=10_000)
    parser.add_argument(
        "--callgrind-sizes", type=int, nargs="*", default=[], help="vector sizes to count instructions per call at"
    )
    parser.add_argument("--callgrind-calls", type=int, default=100, help="vector calls per callgrind run")
    parser.add_argument("--steps-only", nargs=2, metavar=("VERSION", "SETTING"), help=argparse.SUPPRESS)
    parser.add_argument("--steps-envs", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.steps_only:
        _steps_only(*args.steps_only, args.steps, args.before, args.steps_envs)
        return 0

    from gymnasium.envs.classic_control.cartpole import CartPoleEnv, CartPoleVectorEnv

    from ris_uav_env.records import provenance, provenance_markdown, write_json, write_text

    record: dict[str, Any] = {
        **provenance(),
        "before": args.before,
        "middle": args.middle,
        "repeats": args.repeats,
        "steps": args.steps,
        "calls": args.calls,
    }
    versions = ["before", *(["middle"] if args.middle else []), "after"]
    revisions = {"before": args.before, "middle": args.middle, "after": "the working tree"}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for version in versions[:-1]:
            extract_as(revisions[version], Path(tmp), f"{version}_ris_uav_env")
        sys.path.insert(0, tmp)
        for env_id, setting in SETTINGS.items():
            envs = {**{v: make(v, setting) for v in versions}, "CartPole-v1": CartPoleEnv()}
            best = {name: 0.0 for name in envs}
            for _ in range(args.repeats):
                for name, env in envs.items():
                    best[name] = max(best[name], single_rate(env, args.steps, name == "CartPole-v1"))
            record[f"single {env_id}"] = best
            rows.append([f"{env_id} single", *(f"{best[v] / 1e3:.1f} k" for v in envs), *_ratios(best, versions)])
            for K in args.sizes:
                vector = {
                    **{v: make(v, setting, K) for v in versions},
                    "CartPoleVectorEnv": CartPoleVectorEnv(num_envs=K),
                }
                vbest = {name: 0.0 for name in vector}
                for _ in range(args.repeats):
                    for name, env in vector.items():
                        vbest[name] = max(vbest[name], vector_rate(env, args.calls, name == "CartPoleVectorEnv"))
                record[f"vector {env_id} {K}"] = vbest
                speeds = [f"{vbest[v] / 1e6:.2f} M" for v in vector]
                rows.append([f"{env_id} vector, {K} envs", *speeds, *_ratios(vbest, versions)])
    middle = f", `middle` = at {args.middle}" if args.middle else ""
    lines = [
        "# Env throughput before and after the flight core (issue 22)",
        "",
        *provenance_markdown(record),
        "",
        f"`before` = `ris_uav_env` at {args.before} (the multi-user env in its own shells){middle}, `after` = the"
        f" working tree (every setting on `RisUavEnv` / `RisUavVectorEnv`); steps/s, best of {args.repeats}"
        " interleaved repetitions in one process (steps per CPU second), with the CartPole reference of the same run.",
        "",
        *markdown_table(
            ["env", *(f"{v} steps/s" for v in versions), "CartPole steps/s", *_ratio_names(versions)],
            rows,
        ),
        "",
    ]
    if args.instructions:
        counts = {
            env_id: {v: instructions_per_step(v, setting, revisions[v], args.callgrind_steps) for v in versions}
            for env_id, setting in SETTINGS.items()
        }
        record["instructions_per_step"] = counts
        lines += _instruction_lines("Instructions per single-env step", counts, versions)
    if args.instructions and args.callgrind_sizes:
        vector_counts = {
            f"{env_id} vector, {K} envs": {
                v: instructions_per_step(v, setting, revisions[v], args.callgrind_calls, K) for v in versions
            }
            for env_id, setting in SETTINGS.items()
            for K in args.callgrind_sizes
        }
        record["instructions_per_vector_call"] = vector_counts
        lines += _instruction_lines("Instructions per vector-env call", vector_counts, versions)
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        write_json(args.out / "flight_core.json", record)
        write_text(args.out / "flight_core.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
