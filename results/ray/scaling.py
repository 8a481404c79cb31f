"""The predicted wall time of the K = 1000, 8-T, 3-variant Fig. 3 sweep on 1, 8 and 64 Ray nodes.

``PYTHONPATH=. python results/ray/scaling.py --draws 5 --bench results/ray/bench.json --out results/ray``

The per-task cost is measured here as CPU time (``time.process_time``), serially in this process
on ``--draws`` draws at each of the 8 flight times, so other users' load on the shared machine
does not inflate it as it inflates wall time. A task's first run at each T also compiles that
scenario's DPP problem: the extra is measured as first minus median. The scheduler's costs
(connection, chunk round trip, per-task cost inside a chunk) are those ``bench.py`` measured on
the local 2-node cluster (``--bench``). Writes ``scaling.md`` and ``scaling.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench import _hms  # results/ray/bench.py, beside this script

from baselines.executor import CHUNKS_PER_CPU
from baselines.reproduce import FIG3_T, _task
from ris_uav_env.records import check_writable, fresh_run_dir, write_text

K = 1000
N_T = 8
VARIANTS = 3
NODES = (1, 8, 64)
CORES_PER_NODE = 2


def measure(draws: int, phase_draws: int) -> dict[str, Any]:
    """CPU seconds of every (T, draw) task, run serially here; the first at each T compiles."""
    began = time.process_time()
    import baselines.compare  # noqa: F401  (the solvers' imports, out of the first task's time)

    import_s = time.process_time() - began
    cpu: dict[int, list[float]] = {}
    for T in sorted(FIG3_T, reverse=True):
        for seed in range(draws):
            t = time.process_time()
            _task(T, seed, phase_draws)
            cpu.setdefault(T, []).append(time.process_time() - t)
    steady = {T: statistics.median(ts[1:]) for T, ts in cpu.items()}
    compile_s = {T: max(ts[0] - steady[T], 0.0) for T, ts in cpu.items()}
    return {
        "import_cpu_s": import_s,
        "task_cpu_s": {str(T): ts for T, ts in cpu.items()},
        "steady_task_cpu_s": statistics.fmean(steady.values()),
        "steady_by_T_s": {str(T): v for T, v in steady.items()},
        "compile_cpu_s": statistics.fmean(compile_s.values()),
    }


def predict(m: dict[str, Any], overhead: dict[str, float], nodes: int) -> dict[str, float]:
    """wall = connect + n t / P + warm-up + driver overhead (+ one chunk for the tail, upper)."""
    n = K * N_T * VARIANTS
    P = CORES_PER_NODE * nodes
    chunks = CHUNKS_PER_CPU * P
    compute = n * m["steady_task_cpu_s"] / P
    warmup = m["import_cpu_s"] + N_T * VARIANTS * m["compile_cpu_s"]
    driver = overhead["ray_connect_s"] + chunks * overhead["ray_per_chunk_s"] + n * overhead["ray_per_item_in_chunk_s"]
    tail = n * m["steady_task_cpu_s"] / chunks
    return {
        "cpus": P,
        "tasks": n,
        "chunks": chunks,
        "compute_s": compute,
        "warmup_s": warmup,
        "driver_s": driver,
        "tail_s": tail,
        "wall_s": compute + warmup + driver,
        "wall_upper_s": compute + warmup + driver + tail,
    }


def markdown(doc: dict[str, Any]) -> str:
    m, o, meta = doc["measured"], doc["overhead"], doc["meta"]
    lines = [
        f"# Predicted wall time of the K = {K}, {N_T}-T, {VARIANTS}-variant sweep on Ray",
        "",
        f"Measured per task (CPU time, serially, {doc['draws']} draws at each T = {', '.join(map(str, FIG3_T))} s, "
        f"`--phase-draws {doc['phase_draws']}`): steady **{m['steady_task_cpu_s']:.3f} s** per task (mean over T of "
        f"the median), by T: "
        + ", ".join(f"{T}: {v:.3f}" for T, v in m["steady_by_T_s"].items())
        + f" s; imports {m['import_cpu_s']:.2f} s once per worker; DPP compile {m['compile_cpu_s']:.3f} s per "
        "worker and scenario.",
        "",
        f"Scheduler costs, measured on the local 2-node cluster by `{doc['bench_command']}` ({doc['bench']}): driver "
        f"connection {o['ray_connect_s']:.2f} s, chunk round trip {1e3 * o['ray_per_chunk_s']:.2f} ms, per task "
        f"inside a chunk {1e3 * o['ray_per_item_in_chunk_s']:.4f} ms (one Ray task per task would cost "
        f"{1e3 * o['ray_per_task_unbatched_s']:.2f} ms, "
        f"{100 * o['ray_per_task_unbatched_s'] / m['steady_task_cpu_s']:.2f}% of a task).",
        "",
        f"Model, for {K * N_T * VARIANTS} tasks (a variant assumed to cost what a paper task costs) on nodes of "
        f"{CORES_PER_NODE} cores, P = {CORES_PER_NODE} x nodes CPUs, {CHUNKS_PER_CPU} chunks per CPU: wall = "
        "n_tasks x t_task / P (compute) + imports + 24 DPP compiles per worker (warm-up) + connection + chunks x "
        "round trip + n_tasks x per-task cost (driver); the upper bound adds one chunk's time (the last chunk "
        "finishing alone). Not counted: starting the cluster, and nodes slower than this one.",
        "",
        "| nodes | CPUs | chunks | compute | warm-up (s) | driver (s) | predicted wall | upper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n, p in doc["predictions"].items():
        lines.append(
            f"| {n} | {p['cpus']} | {p['chunks']} | {_hms(p['compute_s'])} | {p['warmup_s']:.1f} | "
            f"{p['driver_s']:.2f} | {_hms(p['wall_s'])} | {_hms(p['wall_upper_s'])} |"
        )
    check = doc["check"]
    lines += [
        "",
        f"Check on the benchmark's own sweep ({check['tasks']} tasks, 8 T, one node of 2 cores): the model gives "
        f"{check['predicted_s']:.0f} s; `bench.py` measured {check['local_s']:.0f} s (local pool) and "
        f"{check['ray_s']:.0f} s (Ray), medians, with other users' load on the machine during those runs "
        f"({check['foreign_cores']:.2f} cores on average), so the measured times are the slower.",
        "",
        f"- Command: `{meta['command']}`",
        f"- Date (UTC): {meta['date_utc']}; machine `{meta['machine']['uname']}`, nproc = {meta['machine']['nproc']}, "
        f"Python {meta['machine']['python']}.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=5, help="draws per T for the per-task CPU time (>= 2)")
    parser.add_argument("--phase-draws", type=int, default=32)
    parser.add_argument("--bench", type=Path, default=Path("results/ray/bench.json"))
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/ray-scaling-<timestamp>/)",
    )
    args = parser.parse_args(argv)
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("ray-scaling"))
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need >= 2 (the first at each T also compiles)")
    bench = json.loads(args.bench.read_text())
    measured = measure(args.draws, args.phase_draws)
    overhead = dict(bench["overhead"])
    predictions = {str(n): predict(measured, overhead, n) for n in NODES}
    tasks = bench["sweep"]["tasks"]
    runs = bench["runs"]["local"] + bench["runs"]["ray"]
    foreign = bench["foreign_cpu_s"]["local"] + bench["foreign_cpu_s"]["ray"]
    check = {
        "tasks": tasks,
        "predicted_s": tasks * measured["steady_task_cpu_s"] / CORES_PER_NODE
        + measured["import_cpu_s"]
        + len(bench["sweep"]["T"]) * measured["compile_cpu_s"],
        "local_s": bench["local_wall_s"],
        "ray_s": bench["ray_wall_s"],
        "foreign_cores": sum(foreign) / sum(runs),
    }
    u = platform.uname()
    doc = {
        "meta": {
            "command": shlex.join(["python", "results/ray/scaling.py", *(sys.argv[1:] if argv is None else argv)]),
            "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": {"uname": " ".join(u), "nproc": os.cpu_count(), "python": platform.python_version()},
        },
        "draws": args.draws,
        "phase_draws": args.phase_draws,
        "bench": str(args.bench),
        "bench_command": bench["meta"]["command"],
        "measured": measured,
        "overhead": overhead,
        "predictions": predictions,
        "check": check,
    }
    write_text(args.out / "scaling.json", json.dumps(doc, indent=1) + "\n")
    write_text(args.out / "scaling.md", markdown(doc))
    print((args.out / "scaling.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
