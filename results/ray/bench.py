"""The Fig. 3 sweep through Ray on a local multi-node cluster against the local process pool.

``PYTHONPATH=. python results/ray/bench.py --draws 50 --nodes 2 --out results/ray``

Same run, same machine: the (T, draw) tasks of ``ris-uav reproduce`` (``baselines.reproduce._task``,
each timed where it runs) go through ``baselines.executor`` once on the local process pool of
``nodes * cpus_per_node`` workers and once on a ``ray.cluster_utils.Cluster`` of ``--nodes``
nodes with ``--cpus-per-node`` CPUs each (a real Ray cluster: a head and more nodes, each its
own raylet), in the order local, Ray, Ray, local, ... (``--repeats``) so that drift in the
machine's load hits both alike. The numbers of every draw are checked equal across the runs.

Then it measures the scheduler's cost per task (no-op tasks, one per Ray task and chunked) and
writes, under ``--out``, ``bench.md`` and ``bench.json``: the timings, the overhead, and the
predicted wall time of the K = 1000, 8-T, 3-variant sweep on 1, 8 and 64 nodes (the model is
stated in the file).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from baselines.executor import CHUNKS_PER_CPU, Executor, map_tasks
from baselines.reproduce import FIG3_T, _task
from ris_uav_env.records import check_writable, fresh_run_dir, write_text

PREDICT_K = 1000
PREDICT_T = 8
PREDICT_VARIANTS = 3
PREDICT_NODES = (1, 8, 64)
NOOP_TASKS = 2000


def timed_task(T: int, seed: int, phase_draws: int) -> tuple[dict[str, Any], float, int]:
    """``_task`` with its wall time and the worker's pid (the cost of a task where it runs)."""
    began = time.perf_counter()
    record = _task(T, seed, phase_draws)
    return record, time.perf_counter() - began, os.getpid()


def noop(i: int) -> int:
    return i


def numbers(record: Any) -> Any:
    """A record without its wall-clock timings (measurements of the machine, not results)."""
    if isinstance(record, dict):
        return {k: numbers(v) for k, v in record.items() if k != "wall_time_s"}
    return record


def _cpu_by_pid() -> dict[int, tuple[int, float]]:
    """(parent pid, user + system CPU seconds) of every process, from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        table[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    return table


class ForeignLoad:
    """CPU seconds used during a run by processes outside this one's tree (another user's jobs
    on the shared machine), sampled every ``period`` s: what makes two runs' times incomparable."""

    def __init__(self, period: float = 0.5) -> None:
        self.period = period
        self.first: dict[int, float] = {}
        self.last: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _sample(self) -> None:
        table = _cpu_by_pid()
        mine = {os.getpid()}
        grew = True
        while grew:
            grew = False
            for pid, (ppid, _) in table.items():
                if ppid in mine and pid not in mine:
                    mine.add(pid)
                    grew = True
        for pid, (_, cpu) in table.items():
            if pid not in mine:
                self.first.setdefault(pid, cpu)
                self.last[pid] = cpu

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __enter__(self) -> ForeignLoad:
        self._sample()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()

    @property
    def cpu_s(self) -> float:
        return sum(self.last[pid] - self.first[pid] for pid in self.last)


def _wait_quiet(max_wait_s: float, window_s: float = 3.0, busy_cores: float = 0.1) -> float:
    """Wait (at most ``max_wait_s``) until other processes use under ``busy_cores`` cores over
    ``window_s``; return the foreign load of the last window in cores. Only waits: never touches
    the other processes."""
    deadline = time.monotonic() + max_wait_s
    while True:
        with ForeignLoad() as foreign:
            time.sleep(window_s)
        load = foreign.cpu_s / window_s
        if load < busy_cores or time.monotonic() > deadline:
            return load
        print(f"waiting: other processes use {load:.2f} cores", flush=True)


def _sweep(executor: Executor, tasks: list[tuple[int, int, int]]) -> dict[str, Any]:
    with ForeignLoad() as foreign:
        began = time.perf_counter()
        out = executor.map(timed_task, tasks)
        wall = time.perf_counter() - began
    return {
        "wall_s": wall,
        "foreign_cpu_s": foreign.cpu_s,
        "task_sum_s": sum(t for _, t, _ in out),
        "records": [r for r, _, _ in out],
        "task_s": [t for _, t, _ in out],
        "pids": [p for _, _, p in out],
    }


def _warmup_s(tasks: list[tuple[int, int, int]], run: dict[str, Any]) -> dict[str, Any]:
    """The extra time of a worker's first tasks over the median task at the same T: at its very
    first task a worker imports the solvers (``import_s``, with that T's compile), at its first task
    of every other T it compiles that scenario's DPP problem (``compile_s``)."""
    by_T: dict[int, list[float]] = {}
    for (T, _, _), t in zip(tasks, run["task_s"], strict=True):
        by_T.setdefault(T, []).append(t)
    median = {T: statistics.median(ts) for T, ts in by_T.items()}
    seen: set[tuple[int, int]] = set()
    started: set[int] = set()
    first_extra: list[float] = []
    compile_extra: list[float] = []
    for (T, _, _), t, pid in zip(tasks, run["task_s"], run["pids"], strict=True):
        if (pid, T) in seen:
            continue
        seen.add((pid, T))
        (compile_extra if pid in started else first_extra).append(t - median[T])
        started.add(pid)
    compile_s = statistics.fmean(compile_extra) if compile_extra else 0.0
    return {
        "workers": len(started),
        "compile_s": compile_s,
        "import_s": statistics.fmean(first_extra) - compile_s,
        "total_extra_s": sum(first_extra) + sum(compile_extra),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=50)
    parser.add_argument("--T", type=int, nargs="+", default=list(FIG3_T))
    parser.add_argument("--phase-draws", type=int, default=32)
    parser.add_argument("--nodes", type=int, default=2)
    parser.add_argument("--cpus-per-node", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=1, help="pairs of runs (local, Ray), in ABBA order")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/ray-bench-<timestamp>/)",
    )
    parser.add_argument(
        "--max-wait", type=float, default=600, help="s to wait before a run for other users' load to end"
    )
    parser.add_argument("--render", type=Path, help="only rewrite bench.md from this bench.json (no runs)")
    args = parser.parse_args(argv)
    args.out = check_writable(args.out if args.out is not None else fresh_run_dir("ray-bench"))
    if args.render is not None:
        doc = json.loads(args.render.read_text())
        write_text(args.render.with_name("bench.md"), markdown(doc))
        print(args.render.with_name("bench.md").read_text())
        return 0
    if args.draws < 1 or args.nodes < 1 or args.cpus_per_node < 1 or args.repeats < 1:
        raise ValueError("--draws, --nodes, --cpus-per-node and --repeats must be >= 1")
    import ray
    from ray.cluster_utils import Cluster

    command = shlex.join(["python", "results/ray/bench.py", *(sys.argv[1:] if argv is None else argv)])
    tasks = [(T, seed, args.phase_draws) for T in sorted(args.T, reverse=True) for seed in range(args.draws)]
    cpus = args.nodes * args.cpus_per_node
    local = Executor("local", jobs=cpus)

    began = time.perf_counter()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": args.cpus_per_node})
    for _ in range(args.nodes - 1):
        cluster.add_node(num_cpus=args.cpus_per_node)
    cluster_start_s = time.perf_counter() - began
    # Not connected here: each Ray sweep connects as its own job, so it starts fresh workers (imports,
    # DPP compiles) as the local pool starts fresh processes, and pays the connection as a user would.
    on_ray = Executor("ray", address=cluster.address)
    runs: dict[str, list[dict[str, Any]]] = {"local": [], "ray": []}
    try:
        order = [b for i in range(args.repeats) for b in (("local", "ray") if i % 2 == 0 else ("ray", "local"))]
        for backend in order:
            _wait_quiet(args.max_wait)
            # A fresh pool of workers for each Ray run, as the local pool starts fresh processes.
            if backend == "ray":
                runs["ray"].append(_sweep(on_ray, tasks))
            else:
                runs["local"].append(_sweep(local, tasks))
            r = runs[backend][-1]
            print(f"{backend}: {r['wall_s']:.1f} s (tasks {r['task_sum_s']:.1f} s, others {r['foreign_cpu_s']:.1f} s)")
        reference = [numbers(r) for r in runs["local"][0]["records"]]
        identical = all([numbers(r) for r in run["records"]] == reference for b in runs for run in runs[b])

        t = time.perf_counter()
        ray.init(address=cluster.address, log_to_driver=False)
        connect_s = time.perf_counter() - t
        map_tasks(noop, [(i,) for i in range(100)], backend="ray")  # workers up before timing
        t = time.perf_counter()
        map_tasks(noop, [(i,) for i in range(NOOP_TASKS)], backend="ray", batch_size=1)
        ray_per_task_s = (time.perf_counter() - t) / NOOP_TASKS
        t = time.perf_counter()
        map_tasks(noop, [(i,) for i in range(NOOP_TASKS)], backend="ray")
        ray_chunked_per_task_s = (time.perf_counter() - t) / NOOP_TASKS
        n_chunks = CHUNKS_PER_CPU * cpus
        t = time.perf_counter()
        map_tasks(noop, [(i,) for i in range(n_chunks)], backend="ray", batch_size=1)
        ray_per_chunk_s = (time.perf_counter() - t) / n_chunks
        # What a task adds inside a chunk (pickling its arguments and result), chunk round trips aside.
        ray_per_item_s = max(ray_chunked_per_task_s - n_chunks * ray_per_chunk_s / NOOP_TASKS, 0.0)
        t = time.perf_counter()
        map_tasks(noop, [(i,) for i in range(NOOP_TASKS)], jobs=cpus)
        local_per_task_s = (time.perf_counter() - t) / NOOP_TASKS
    finally:
        ray.shutdown()
        cluster.shutdown()

    # ABBA order: runs 2i and 2i+1 are one local and one Ray run next to each other in time.
    pairs = [
        {
            "ray_over_local": runs["ray"][i]["wall_s"] / runs["local"][i]["wall_s"],
            "foreign_cpu_s": runs["ray"][i]["foreign_cpu_s"] + runs["local"][i]["foreign_cpu_s"],
        }
        for i in range(args.repeats)
    ]
    local_wall = statistics.median(r["wall_s"] for r in runs["local"])
    ray_wall = statistics.median(r["wall_s"] for r in runs["ray"])
    task_s = [t for b in runs for r in runs[b] for t in r["task_s"]]
    warm = _warmup_s(tasks, runs["ray"][0])
    mean_task = statistics.fmean(task_s)
    # What a task costs once its worker is warm: the mean of the first Ray run without the warm-up.
    steady_task = statistics.fmean(runs["ray"][0]["task_s"]) - warm["total_extra_s"] / len(tasks)

    def predict(n_tasks: int, n_T: int, nodes: int) -> dict[str, float]:
        P = 2 * nodes
        chunks = CHUNKS_PER_CPU * P
        compute = n_tasks * steady_task / P
        warmup = warm["import_s"] + n_T * warm["compile_s"]
        overhead = chunks * ray_per_chunk_s + n_tasks * ray_per_item_s
        tail = n_tasks * steady_task / chunks
        return {
            "cpus": P,
            "compute_s": compute,
            "warmup_s": warmup,
            "overhead_s": overhead,
            "tail_s": tail,
            "connect_s": connect_s,
            "wall_s": connect_s + compute + warmup + overhead,
            "wall_upper_s": connect_s + compute + warmup + overhead + tail,
        }

    check_nodes = cpus / 2
    model_check = predict(len(tasks), len(args.T), max(1, round(check_nodes)))
    n_big = PREDICT_K * PREDICT_T * PREDICT_VARIANTS
    predictions = {n: predict(n_big, PREDICT_T * PREDICT_VARIANTS, n) for n in PREDICT_NODES}
    u = platform.uname()
    doc = {
        "meta": {
            "command": command,
            "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": {"uname": " ".join(u), "nproc": os.cpu_count(), "python": platform.python_version()},
            "ray": ray.__version__,
        },
        "sweep": {"draws": args.draws, "T": args.T, "phase_draws": args.phase_draws, "tasks": len(tasks)},
        "cluster": {"nodes": args.nodes, "cpus_per_node": args.cpus_per_node, "start_s": cluster_start_s},
        "runs": {b: [r["wall_s"] for r in runs[b]] for b in runs},
        "order": order,
        "task_sum_s": {b: [r["task_sum_s"] for r in runs[b]] for b in runs},
        "foreign_cpu_s": {b: [r["foreign_cpu_s"] for r in runs[b]] for b in runs},
        "local_wall_s": local_wall,
        "ray_wall_s": ray_wall,
        "ray_over_local": ray_wall / local_wall,
        "pairs": pairs,
        "identical_numbers": identical,
        "task_s": {"mean": mean_task, "median": statistics.median(task_s), "max": max(task_s), "steady": steady_task},
        "warmup": warm,
        "overhead": {
            "ray_per_task_unbatched_s": ray_per_task_s,
            "ray_per_task_chunked_s": ray_chunked_per_task_s,
            "ray_per_chunk_s": ray_per_chunk_s,
            "ray_per_item_in_chunk_s": ray_per_item_s,
            "local_pool_per_task_s": local_per_task_s,
            "ray_connect_s": connect_s,
        },
        "model_check": {"nodes": check_nodes, "predicted": model_check, "measured_ray_wall_s": ray_wall},
        "predictions": {str(n): p for n, p in predictions.items()},
    }
    write_text(args.out / "bench.json", json.dumps(doc, indent=1) + "\n")
    write_text(args.out / "bench.md", markdown(doc))
    print((args.out / "bench.md").read_text())
    return 0 if identical else 1


def markdown(doc: dict[str, Any]) -> str:
    m, s, c, o = doc["meta"], doc["sweep"], doc["cluster"], doc["overhead"]
    ratio = doc["ray_over_local"]
    lines = [
        "# The Fig. 3 sweep on Ray vs the local process pool",
        "",
        f"K = {s['draws']} draws x {len(s['T'])} flight times (T = {', '.join(map(str, s['T']))} s) = {s['tasks']} "
        f"tasks of `ris-uav reproduce` (`--phase-draws {s['phase_draws']}`), each through `baselines.executor`: "
        f"the local process pool with {c['nodes'] * c['cpus_per_node']} workers, and Ray on a local "
        f"`ray.cluster_utils.Cluster` of {c['nodes']} nodes x {c['cpus_per_node']} CPU (chunked, "
        f"{CHUNKS_PER_CPU} chunks per CPU). Runs in the order local, Ray, Ray, local, ...; median wall time.",
        "",
        "| backend | wall time (s), median | runs (s) | sum of task times (s) | other processes' CPU (s) |",
        "|---|---|---|---|---|",
        *(
            f"| {label} | {doc[b + '_wall_s']:.1f} | {_join(doc['runs'][b])} | {_join(doc['task_sum_s'][b])} | "
            f"{_join(doc['foreign_cpu_s'][b])} |"
            for b, label in (("local", "local process pool"), ("ray", f"Ray, {c['nodes']}-node local cluster"))
        ),
        "",
        "The sum of task times is the work measured inside the tasks; wall x CPUs minus it is what the backend "
        "leaves idle or spends itself. The last column is CPU time that processes outside this benchmark (other "
        "users of the shared machine) used during each run: runs with much of it are not comparable by wall time.",
        "",
        "Utilisation, the sum of task times / (wall x CPUs), does not depend on such load as much (other "
        "processes slow the tasks and the wall clock alike): "
        + "; ".join(
            f"{label} {_join([100 * u for u in _utilisation(doc, b)])}%"
            for b, label in (("local", "local pool"), ("ray", "Ray"))
        )
        + f". Their ratio, local / Ray = **{_load_free_ratio(doc):.3f}**, is the Ray / local wall-time ratio "
        "at equal load and equal task speed; the mean task time of each backend's quietest run: "
        + "; ".join(f"{b} {_quiet_task_mean(doc, b):.3f} s" for b in ("local", "ray"))
        + ".",
        "",
        f"- Ray / local, medians = **{ratio:.3f}** (target <= 1.2: {'met' if ratio <= 1.2 else '**missed**'}); "
        f"the cluster's start ({c['start_s']:.1f} s, once per cluster, not per sweep) is not in the Ray time.",
        "- Per pair of neighbouring runs (Ray / local, other processes' CPU in both): "
        + "; ".join(f"{p['ray_over_local']:.3f} ({p['foreign_cpu_s']:.0f} s)" for p in _pairs(doc))
        + f"; the quietest pair gives {min(_pairs(doc), key=lambda p: p['foreign_cpu_s'])['ray_over_local']:.3f}.",
        "- Identical numbers in every run (every draw's record, wall-clock timings aside): "
        f"{doc['identical_numbers']}.",
        f"- Task time where it runs: mean {doc['task_s']['mean']:.3f} s, median {doc['task_s']['median']:.3f} s, max "
        f"{doc['task_s']['max']:.3f} s. A worker's first task costs {doc['warmup']['import_s']:.2f} s more "
        + (
            f"(imports), its first at each T {doc['warmup']['compile_s']:.3f} s more (the DPP compile); "
            if doc["warmup"]["compile_s"] > 0
            else "(imports); its first at each other T is not measurably slower (the DPP compile is in the noise); "
        )
        + f"warm, a task costs {doc['task_s']['steady']:.3f} s on average.",
        "",
        "## Scheduler overhead per task",
        "",
        "| path | wall time per no-op task |",
        "|---|---|",
        f"| Ray, one Ray task per task | {1e3 * o['ray_per_task_unbatched_s']:.3f} ms |",
        f"| Ray, chunked ({CHUNKS_PER_CPU} chunks per CPU) | {1e3 * o['ray_per_task_chunked_s']:.4f} ms |",
        f"| Ray, per chunk (a chunk's round trip) | {1e3 * o['ray_per_chunk_s']:.3f} ms |",
        f"| local process pool, one future per task | {1e3 * o['local_pool_per_task_s']:.3f} ms |",
        "",
        f"Unbatched, Ray's cost per task is {100 * o['ray_per_task_unbatched_s'] / doc['task_s']['mean']:.2f}% of "
        f"a mean task; chunked, {100 * o['ray_per_task_chunked_s'] / doc['task_s']['mean']:.4f}%.",
        "",
        "The predicted wall time of the K = 1000, 8-T, 3-variant sweep on 1, 8 and 64 nodes, from these "
        "overheads and per-task CPU times: `scaling.md` (`results/ray/scaling.py`).",
        "",
        f"- Command: `{m['command']}`",
        f"- Date (UTC): {m['date_utc']}; Ray {m['ray']}.",
        f"- Machine: `{m['machine']['uname']}`, nproc = {m['machine']['nproc']}, Python {m['machine']['python']}.",
        "",
    ]
    return "\n".join(lines)


def _pairs(doc: dict[str, Any]) -> list[dict[str, float]]:
    """ABBA order: local run i and Ray run i are neighbours in time."""
    runs, foreign = doc["runs"], doc["foreign_cpu_s"]
    return [
        {"ray_over_local": r / w, "foreign_cpu_s": fr + fl}
        for r, w, fr, fl in zip(runs["ray"], runs["local"], foreign["ray"], foreign["local"], strict=True)
    ]


def _utilisation(doc: dict[str, Any], backend: str) -> list[float]:
    cpus = doc["cluster"]["nodes"] * doc["cluster"]["cpus_per_node"]
    return [t / (w * cpus) for t, w in zip(doc["task_sum_s"][backend], doc["runs"][backend], strict=True)]


def _load_free_ratio(doc: dict[str, Any]) -> float:
    return statistics.median(_utilisation(doc, "local")) / statistics.median(_utilisation(doc, "ray"))


def _quiet_task_mean(doc: dict[str, Any], backend: str) -> float:
    i = min(range(len(doc["runs"][backend])), key=lambda j: doc["foreign_cpu_s"][backend][j])
    return doc["task_sum_s"][backend][i] / doc["sweep"]["tasks"]


def _join(values: list[float]) -> str:
    return ", ".join(f"{x:.1f}" for x in values)


def _hms(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


if __name__ == "__main__":
    sys.exit(main())
