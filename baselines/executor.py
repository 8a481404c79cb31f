"""The one executor seam of the sweeps: independent tasks run in a local process pool or on Ray.

``map_tasks(fn, tasks)`` calls ``fn(*task)`` for every task and returns the results in task
order. Every task carries its own seeds, so the results are bit-identical whichever backend
runs them and in whatever order the workers finish. Backends:

- ``local`` (default, needs nothing installed): a ``ProcessPoolExecutor`` of ``jobs``
  processes (``process_pool``: workers started by a fork server, never forked from this
  process); ``jobs=1`` runs in this process.
- ``ray``: Ray tasks on the cluster at ``address``, or at ``RAY_ADDRESS`` when that is set, or
  on a private Ray started here (``connect_ray``: never a cluster that happens to run on this
  machine). Ray is imported only then.
  Tasks go in chunks (``batch_size`` tasks each; by default about four chunks per CPU of the
  cluster) so the scheduler's cost per task stays small, and a chunk whose worker dies is run
  again (``max_retries``), so a sweep survives the loss of a worker or a node.

The nodes of a Ray cluster must have this package installed (``pip install -e ".[ray]"``):
the tasks are pickled by reference to their module.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import socket
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

BACKENDS: tuple[str, ...] = ("local", "ray")
RAY_INSTALL_HINT = 'pip install -e ".[ray]" (or pip install "ray[default,tune,rllib]==2.60.1")'
CHUNKS_PER_CPU = 4
"""Default chunks per cluster CPU: enough to balance uneven tasks, few enough to batch."""
MAX_RETRIES = 3
"""Times Ray reruns a chunk whose worker died (Ray's default for tasks)."""
PROBE_TIMEOUT_S = 5.0
"""How long a Ray address may take to accept a TCP connection: ``ray.init`` itself retries a
dead address for minutes."""
POOL_START_METHOD = "forkserver"
"""How a local pool starts its workers. Not ``fork``: a fork copies a parent that has loaded JAX
(or torch) with its threads, and may deadlock; a fork server is a fresh process that forks the
workers (Python 3.14's default on Linux). So a worker sees what it imports, not what the parent
registered at run time, as on Ray."""


def process_pool(workers: int, **kwargs: Any) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` processes started by ``POOL_START_METHOD``."""
    context = multiprocessing.get_context(POOL_START_METHOD)
    return ProcessPoolExecutor(max_workers=workers, mp_context=context, **kwargs)


Progress = Callable[[int], Any]
"""Called with the number of tasks that just finished (``tqdm.update`` fits)."""


def import_ray() -> Any:
    """``ray``, or an ``ImportError`` that says how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"--backend ray needs Ray, which is not installed: {RAY_INSTALL_HINT}") from exc
    return ray


def probe_ray_address(address: str, source: str = "--address") -> None:
    """Fail within ``PROBE_TIMEOUT_S`` unless something listens at ``address`` (``HOST:PORT`` or
    ``ray://HOST:PORT``; ``auto`` and ``local`` are Ray's own and not probed).

    Raises:
        ValueError: one line naming ``source`` (the flag or variable that gave the address).
    """
    if address in ("auto", "local"):
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{source} {address}: expected HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise ValueError(f"{source} {address}: no Ray cluster answers there ({exc.strerror or exc})") from exc


def connect_ray(address: str | None, num_cpus: int | None) -> bool:
    """Connect this process to Ray unless it is connected already; True when connected here (the
    caller then calls ``ray.shutdown()``). With ``address`` (or else ``RAY_ADDRESS``): that cluster,
    probed first (``probe_ray_address``) and with its own CPUs. Without either: a private Ray of
    ``num_cpus`` CPUs (all cores when None), ``address="local"``, as a plain ``ray.init()`` would
    instead join a cluster already running on this machine and refuse ``num_cpus``.

    Raises:
        ValueError: one line, when the address is wrong or no cluster is found there.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    source = "--address"
    if address is None and os.environ.get("RAY_ADDRESS"):
        address, source = os.environ["RAY_ADDRESS"], "RAY_ADDRESS"
    if address is None:
        options: dict[str, Any] = {"address": "local", "num_cpus": num_cpus}
    else:
        probe_ray_address(address, source)
        options = {"address": address}
    try:
        ray.init(**options, include_dashboard=False, log_to_driver=False)
    except ConnectionError as exc:  # "auto" with no cluster on this machine, say
        raise ValueError(f"{source} {address}: {str(exc).splitlines()[0]}") from exc
    return True


def chunk_indices(n_tasks: int, n_chunks: int) -> list[list[int]]:
    """Task indices 0..n_tasks-1 dealt round-robin into at most ``n_chunks`` non-empty chunks.

    Dealing (rather than cutting contiguous runs) mixes the long and the short tasks of a sweep
    ordered by size into every chunk, so the chunks take about the same time.
    """
    n_chunks = max(1, min(n_chunks, n_tasks))
    return [list(range(j, n_tasks, n_chunks)) for j in range(n_chunks)] if n_tasks else []


def _run_chunk(fn: Callable[..., Any], tasks: list[tuple[Any, ...]]) -> list[Any]:
    return [fn(*task) for task in tasks]


@dataclass(frozen=True)
class Executor:
    """Where the tasks of a sweep run. ``jobs``: local worker processes (default: all cores), or
    the CPUs of a Ray started here; ``address``: a running Ray cluster (``ray`` backend only);
    ``batch_size``: tasks per chunk (default 1 locally, about four chunks per CPU on Ray)."""

    backend: str = "local"
    jobs: int | None = None
    address: str | None = None
    batch_size: int | None = None
    max_retries: int = MAX_RETRIES

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend {self.backend!r}: expected one of {BACKENDS}")
        if self.jobs is not None and self.jobs < 1:
            raise ValueError(f"--jobs {self.jobs}: must be >= 1")
        if self.batch_size is not None and self.batch_size < 1:
            raise ValueError(f"--batch-size {self.batch_size}: must be >= 1")
        if self.address is not None and self.backend != "ray":
            raise ValueError(f"--address {self.address}: only with --backend ray")
        if self.max_retries < 0:
            raise ValueError(f"max_retries {self.max_retries}: must be >= 0")

    @property
    def workers(self) -> int:
        """Local worker processes (the ``local`` backend)."""
        return self.jobs if self.jobs is not None else (os.cpu_count() or 1)

    def describe(self) -> str:
        """A few words for the provenance of a result file."""
        if self.backend == "local":
            return f"local process pool, {self.workers} worker(s)"
        address = self.address or os.environ.get("RAY_ADDRESS")
        return f"Ray at {address}" if address else "Ray (started locally)"

    def map(
        self, fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], progress: Progress | None = None
    ) -> list[Any]:
        """``[fn(*task) for task in tasks]``, run by this backend; ``fn`` must be importable
        (a module-level function) and every task picklable."""
        tasks = [tuple(task) for task in tasks]
        if not tasks:
            return []
        if self.backend == "ray":
            return self._map_ray(fn, tasks, progress)
        return self._map_local(fn, tasks, progress)

    def _map_local(self, fn: Callable[..., Any], tasks: list[tuple[Any, ...]], progress: Progress | None) -> list[Any]:
        results: list[Any] = [None] * len(tasks)
        if self.workers == 1:
            for i, task in enumerate(tasks):
                results[i] = fn(*task)
                if progress is not None:
                    progress(1)
            return results
        size = self.batch_size or 1
        chunks = chunk_indices(len(tasks), math.ceil(len(tasks) / size))
        with process_pool(self.workers) as pool:
            futures = {pool.submit(_run_chunk, fn, [tasks[i] for i in chunk]): chunk for chunk in chunks}
            for future in as_completed(futures):
                chunk = futures[future]
                for i, value in zip(chunk, future.result(), strict=True):
                    results[i] = value
                if progress is not None:
                    progress(len(chunk))
        return results

    def _map_ray(self, fn: Callable[..., Any], tasks: list[tuple[Any, ...]], progress: Progress | None) -> list[Any]:
        ray = import_ray()
        # A Ray started here gets ``jobs`` CPUs, as the local pool gets ``jobs`` processes.
        started = connect_ray(self.address, self.jobs)
        try:
            if self.batch_size is not None:
                n_chunks = math.ceil(len(tasks) / self.batch_size)
            else:
                n_chunks = CHUNKS_PER_CPU * max(1, int(ray.cluster_resources().get("CPU", 1)))
            chunks = chunk_indices(len(tasks), n_chunks)
            # Only a dead worker is retried: an exception in fn is a bug to report, not to rerun.
            remote = ray.remote(max_retries=self.max_retries, retry_exceptions=False)(_run_chunk)
            fn_ref = ray.put(fn)
            refs = [remote.remote(fn_ref, [tasks[i] for i in chunk]) for chunk in chunks]
            which = {ref: chunk for ref, chunk in zip(refs, chunks, strict=True)}
            results: list[Any] = [None] * len(tasks)
            pending = list(refs)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    chunk = which[ref]
                    for i, value in zip(chunk, ray.get(ref), strict=True):
                        results[i] = value
                    if progress is not None:
                        progress(len(chunk))
            return results
        finally:
            if started:
                ray.shutdown()


def map_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[tuple[Any, ...]],
    *,
    backend: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    batch_size: int | None = None,
    progress: Progress | None = None,
) -> list[Any]:
    """``[fn(*task) for task in tasks]`` on ``backend``, in task order (see ``Executor``)."""
    return Executor(backend, jobs, address, batch_size).map(fn, tasks, progress)


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend {local,ray}``, ``--address ADDR`` and ``--batch-size N`` (``--jobs`` is the command's own)."""
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="where the tasks run: a local process pool (default) or Ray (needs the ray extra)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster (e.g. 10.0.0.1:6379 or auto), with --backend ray; "
        "without it Ray starts on this machine",
    )
    parser.add_argument(
        "--batch-size", type=int, default=None, help="tasks per chunk (default: 1 locally, ~4 chunks per CPU on Ray)"
    )


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The ``Executor`` of parsed ``add_backend_arguments`` options (and ``--jobs`` if the command has it)."""
    executor = Executor(
        backend=getattr(args, "backend", "local"),
        jobs=getattr(args, "jobs", None),
        address=getattr(args, "address", None),
        batch_size=getattr(args, "batch_size", None),
    )
    if executor.backend == "ray":
        import_ray()  # fail now, with the install hint, not after the first minutes of work
        if executor.address is not None:
            probe_ray_address(executor.address)
    return executor


def backend_flags(executor: Executor) -> str:
    """The command-line flags that select ``executor``'s backend (empty for the default)."""
    flags = ""
    if executor.backend != "local":
        flags += f" --backend {executor.backend}"
    if executor.address is not None:
        flags += f" --address {executor.address}"
    if executor.batch_size is not None:
        flags += f" --batch-size {executor.batch_size}"
    return flags
