"""The practical RIS's optimisers on NumPy before and after they took the array namespace of their
inputs (issue 35: the same functions under ``jax.jit`` and ``jax.vmap``), in one process.

``--before`` (default 6fbb75a, the branch's base) is extracted as ``before_ris_uav_env`` beside the
working tree's ``ris_uav_env`` (``results/refactor/bench_before_after.extract``). The slots: ``--draws``
flights of the paper's scenario (seeds 1000-...), ``--slots`` uniform positions each (x in [-600, 600] m,
y in [-200, 200] m), their coefficients ``a0``, ``c`` from ``channel.cascade_coefficients``. For the
paper's fit, beta_min = 0.5 with alpha = 2.5, and the ideal RIS: the largest relative difference of the
rate log2(1 + gamma0 |S|^2) between the versions, for ``best_phases`` on the batch and slot by slot, and
``best_levels`` with 1 and 2 bits; and the time of each (best of ``--repeats``, interleaved).

    PYTHONPATH=. python results/practical/numpy_before_after.py --out results/practical/numpy_before_after
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "refactor"))
from bench_before_after import extract

from ris_uav_env import Scenario, draw_flight
from ris_uav_env.channel import cascade_coefficients
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

REFLECTIONS: dict[str, tuple[float, float, float]] = {
    "paper fit": (0.2, 0.43 * np.pi, 1.6),
    "beta_min 0.5, alpha 2.5": (0.5, 0.43 * np.pi, 2.5),
    "ideal": (1.0, 0.43 * np.pi, 1.6),
}


SECONDS = ("cpu_s_before", "cpu_s_after")


def slots(draws: int, per_draw: int) -> tuple[np.ndarray, np.ndarray]:
    """``a0`` (S,) and ``c`` (S, M) of ``draws`` x ``per_draw`` slots of the paper's scenario."""
    sc = Scenario()
    rng = np.random.default_rng(123)
    a0, c = [], []
    for seed in range(draws):
        channel, _ = draw_flight(sc, 1000 + seed)
        x, y = rng.uniform(-600, 600, per_draw), rng.uniform(-200, 200, per_draw)
        a, b = cascade_coefficients(sc, channel, x, y)
        a0.append(a)
        c.append(b)
    return np.concatenate(a0), np.concatenate(c)


def solvers(module: Any, reflection: Any, a0: np.ndarray, c: np.ndarray) -> dict[str, Callable[[], np.ndarray]]:
    """The moduli |S| (S,) of each way of solving the slots, as functions."""
    return {
        "best_phases, batch": lambda: module.best_phases(reflection, a0, c)[1],
        "best_phases, slot by slot": lambda: np.array(
            [module.best_phases(reflection, a, b)[1] for a, b in zip(a0, c, strict=True)]
        ),
        "best_levels, 1 bit": lambda: module.best_levels(reflection, 2, a0, c)[1],
        "best_levels, 2 bits": lambda: module.best_levels(reflection, 4, a0, c)[1],
    }


def timed(solve: Callable[[], np.ndarray]) -> tuple[np.ndarray, float]:
    start = time.process_time()
    result = solve()
    return result, time.process_time() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="6fbb75a", help="git revision of the 'before' package")
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--slots", type=int, default=20, help="slots per draw")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, required=True, help="folder for numpy_before_after.json and .md")
    add_overwrite_argument(parser)
    args = parser.parse_args()
    claim_outputs([args.out / "numpy_before_after.json", args.out / "numpy_before_after.md"], args.overwrite)
    gamma0 = Scenario().gamma0
    a0, c = slots(args.draws, args.slots)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        extract(args.before, Path(folder))
        sys.path.insert(0, folder)
        versions = {
            "before": importlib.import_module("before_ris_uav_env.practical"),
            "after": importlib.import_module("ris_uav_env.practical"),
        }
        for name, parameters in REFLECTIONS.items():
            ways = {v: solvers(m, m.Reflection(*parameters), a0, c) for v, m in versions.items()}
            for way in ways["after"]:
                results: dict[str, np.ndarray] = {}
                seconds: dict[str, float] = {v: float("inf") for v in versions}
                for _ in range(args.repeats):
                    for version in versions:
                        results[version], spent = timed(ways[version][way])
                        seconds[version] = min(seconds[version], spent)
                before, after = (np.log2(1 + gamma0 * results[v] ** 2) for v in ("before", "after"))
                rows.append(
                    {
                        "reflection": name,
                        "solver": way,
                        "slots": len(a0),
                        "rate_rel_max": float(np.max(np.abs(after - before) / before)),
                        "cpu_s_before": seconds["before"],
                        "cpu_s_after": seconds["after"],
                    }
                )
    record = {**provenance(), "before": args.before, "repeats": args.repeats, "rows": rows}
    write_json(args.out / "numpy_before_after.json", record)
    worst = max(r["rate_rel_max"] for r in rows)
    lines = [
        "# The practical RIS's optimisers on NumPy, before and after the array namespace",
        "",
        *provenance_markdown(record),
        "",
        f"Before: `{args.before}`. {len(a0)} slots of the paper's scenario ({args.draws} draws, {args.slots} positions",
        "each); the rate log2(1 + gamma0 |S|^2) of each version's optimum, and CPU seconds (best of"
        f" {args.repeats}, interleaved).",
        "",
        *markdown_table(
            ("reflection", "solver", "largest rate difference (rel.)", "CPU s before", "CPU s after"),
            (
                (r["reflection"], r["solver"], f"{r['rate_rel_max']:.1e}", *(f"{r[k]:.3f}" for k in SECONDS))
                for r in rows
            ),
        ),
        "",
        f"Largest relative rate difference: {worst:.1e} (the criterion: 1e-9).",
        "",
    ]
    write_text(args.out / "numpy_before_after.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
