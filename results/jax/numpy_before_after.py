"""The NumPy envs' speed before and after the leaf functions took the array namespace of their
inputs (the functional JAX env's branch), in one process.

``--before`` (default d4b0517, the branch's base) is extracted as ``before_ris_uav_env`` beside
the working tree's ``ris_uav_env`` (``results/refactor/bench_before_after.extract``), and both
run interleaved with the same CartPole references, best of ``--repeats``, in steps per CPU
second (``results/refactor/flight_core_bench``'s measures). ``--instructions`` adds the CPU
instructions of one single-env step (valgrind's callgrind), which the machine's load does not
change. Settings: the single env and the native vector env of ``RisUav-v0``, a 1-bit RIS and
``RisUavMultiUser-v0``.

    python results/jax/numpy_before_after.py --instructions --out results/jax
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "refactor"))
from bench_before_after import extract
from flight_core_bench import instructions_per_step, single_rate, vector_rate

SETTINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "RisUav-v0": ("paper", {}),
    "RisUav-v0, phase_bits=1": ("paper", {"phase_bits": 1}),
    "RisUavMultiUser-v0": ("multiuser", {}),
}


def make(version: str, variant: str, kwargs: dict[str, Any], num_envs: int | None = None) -> Any:
    """The single (``num_envs`` None) or vector env of ``variant`` in ``version``."""
    package = "ris_uav_env" if version == "after" else "before_ris_uav_env"
    if num_envs is None:
        return importlib.import_module(f"{package}.env").RisUavEnv(variant=variant, **kwargs)
    return importlib.import_module(f"{package}.vector").RisUavVectorEnv(num_envs=num_envs, variant=variant, **kwargs)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="d4b0517", help="git revision of the 'before' package")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20_000, help="single-env steps per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1024, 8192])
    parser.add_argument("--calls", type=int, default=100, help="vector steps per measurement")
    parser.add_argument("--bits-calls", type=int, default=10, help="vector steps per measurement with phase_bits")
    parser.add_argument("--out", type=Path, default=None, help="folder for numpy_before_after.md/json")
    parser.add_argument("--instructions", action="store_true", help="also count instructions per step (valgrind)")
    parser.add_argument("--callgrind-steps", type=int, default=5_000)
    args = parser.parse_args()

    from gymnasium.envs.classic_control.cartpole import CartPoleEnv, CartPoleVectorEnv

    from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text

    record: dict[str, Any] = {**provenance(), "before": args.before, "repeats": args.repeats}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        extract(args.before, Path(tmp))
        sys.path.insert(0, tmp)
        for name, (variant, kwargs) in SETTINGS.items():
            if not kwargs:
                envs = {
                    "before": make("before", variant, kwargs),
                    "after": make("after", variant, kwargs),
                    "CartPole-v1": CartPoleEnv(),
                }
                best = {v: 0.0 for v in envs}
                for _ in range(args.repeats):
                    for v, env in envs.items():
                        best[v] = max(best[v], single_rate(env, args.steps, v == "CartPole-v1"))
                record[f"single {name}"] = best
                speeds = [f"{best[v] / 1e3:.1f} k" for v in envs]
                rows.append([f"{name} single", *speeds, best["after"] / best["before"]])
            calls = args.bits_calls if "phase_bits" in kwargs else args.calls
            for K in args.sizes:
                vector = {
                    "before": make("before", variant, kwargs, K),
                    "after": make("after", variant, kwargs, K),
                    "CartPoleVectorEnv": CartPoleVectorEnv(num_envs=K),
                }
                vbest = {v: 0.0 for v in vector}
                for _ in range(args.repeats):
                    for v, env in vector.items():
                        vbest[v] = max(vbest[v], vector_rate(env, calls, v == "CartPoleVectorEnv"))
                record[f"vector {name} {K}"] = vbest
                speeds = [f"{vbest[v] / 1e6:.2f} M" for v in vector]
                rows.append([f"{name} vector, {K} envs", *speeds, vbest["after"] / vbest["before"]])
    lines = [
        "# NumPy env speed before and after the array-namespace leaf functions (functional JAX env)",
        "",
        *provenance_markdown(record),
        "",
        f"`before` = `ris_uav_env` at {args.before} (the branch's base), `after` = the working tree, whose leaf"
        " functions (`channel`, `motion`, `flight`, `phases`, `multiuser`, `objectives`, `observation`, `energy`)"
        " take the array namespace of their inputs so that `ris_uav_env.functional` runs them under JAX."
        f" Steps per CPU second, best of {args.repeats} interleaved repetitions in one process, with the CartPole"
        " reference of the same run.",
        "",
        *markdown_table(
            ["env", "before steps/s", "after steps/s", "CartPole steps/s", "after / before"],
            [[*row[:4], f"{row[4]:.3f}"] for row in rows],
        ),
        "",
    ]
    if args.instructions:
        counts = {
            name: {v: instructions_per_step(v, variant, args.before, args.callgrind_steps) for v in ("before", "after")}
            for name, (variant, kwargs) in SETTINGS.items()
            # ``flight_core_bench``'s "before" multi-user env is the shells of 727cce7, gone at d4b0517.
            if variant == "paper" and not kwargs
        }
        record["instructions_per_step"] = counts
        lines += [
            "Instructions per single-env step (callgrind, independent of the machine's load):",
            "",
            *markdown_table(
                ["env", "before", "after", "after / before"],
                [
                    [name, f"{c['before']:.0f}", f"{c['after']:.0f}", f"{c['after'] / c['before']:.3f}"]
                    for name, c in counts.items()
                ],
            ),
            "",
        ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        write_json(args.out / "numpy_before_after.json", record)
        write_text(args.out / "numpy_before_after.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
