"""The sweeps on a real multi-node Ray cluster (a head and one more node on this machine).

Skipped when Ray is not installed (the ``ray`` extra; ``.ci/run`` installs it through ``all``).
One cluster (``ray.cluster_utils.Cluster``, 1 CPU per node) serves the whole module. Small on
purpose: a few draws at T = 60-100 s, a few hundred training steps. How the sweeps connect
(``baselines.executor.connect_ray``) is tested in fresh processes, beside a cluster started by
``ray start`` as a user's would be, so that this module's connection plays no part.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.tune")
pytest.importorskip("stable_baselines3")

from conftest import SAME_PATH_RTOL, assert_records_close  # noqa: E402
from ray.cluster_utils import Cluster  # noqa: E402

from baselines.executor import Executor, map_tasks  # noqa: E402
from baselines.reproduce import _task  # noqa: E402

# Real clusters: the slow tier. Ray starts its node processes with subprocess and a preexec_fn, a fork that execs
# at once; JAX (loaded by the suite's other modules) warns of any fork. The local pools use a fork server.
pytestmark = [
    pytest.mark.ray,
    pytest.mark.slow,
    pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning:subprocess"),
]

SWEEP_T = (100, 60)
DRAWS = 6
PHASE_DRAWS = 4
TASKS = [(T, seed, PHASE_DRAWS, None) for T in SWEEP_T for seed in range(DRAWS)]


def numbers(record: Any) -> Any:
    """A record without its wall-clock timings (measurements of the machine, not results)."""
    if isinstance(record, dict):
        return {k: numbers(v) for k, v in record.items() if k != "wall_time_s"}
    return record


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    ray.init(address=c.address, log_to_driver=False)
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()


@pytest.fixture(scope="module")
def local_records() -> list[dict[str, Any]]:
    return map_tasks(_task, TASKS, jobs=2)


def test_cluster_has_two_nodes(cluster: Cluster) -> None:
    alive = [n for n in ray.nodes() if n["Alive"]]
    assert len(alive) == 2
    assert ray.cluster_resources()["CPU"] == 2


def test_sweep_on_ray_equals_the_local_pool(cluster: Cluster, local_records: list[dict[str, Any]]) -> None:
    records = map_tasks(_task, TASKS, backend="ray")
    assert [(r["T"], r["seed"]) for r in records] == [(T, seed) for T, seed, *_ in TASKS]
    # The same code in other processes: equal to SAME_PATH_RTOL.
    assert_records_close([numbers(r) for r in records], [numbers(r) for r in local_records], SAME_PATH_RTOL)
    # The in-process path (jobs=1) and another chunking give the same numbers too.
    in_process = map_tasks(_task, TASKS[:3], jobs=1)
    assert_records_close([numbers(r) for r in in_process], [numbers(r) for r in local_records[:3]], SAME_PATH_RTOL)
    rechunked = map_tasks(_task, TASKS, backend="ray", batch_size=5)
    assert_records_close([numbers(r) for r in rechunked], [numbers(r) for r in local_records], SAME_PATH_RTOL)


def _chunk_workers() -> list[int]:
    """PIDs of the Ray workers executing a chunk now: a worker's process title is ``ray::`` and the
    task it runs (``ray::IDLE`` between tasks). Read from /proc, as the whole cluster is on this
    machine; unlike Ray's state API this needs no dashboard and has no reporting delay."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                title = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")[0]
            except OSError:
                continue
            if title == b"ray::_run_chunk":
                pids.append(int(entry))
    return pids


def _kill_a_running_chunk(killed: list[int], stop: threading.Event) -> None:
    while not stop.is_set() and not killed:
        pids = _chunk_workers()
        if pids:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])
            return
        time.sleep(0.02)


def test_sweep_survives_a_killed_worker(cluster: Cluster) -> None:
    # Two chunks of 4 draws at T = 740 s: seconds each, so the killer finds one in flight.
    tasks = [(740, seed, PHASE_DRAWS, None) for seed in range(8)]
    reference = map_tasks(_task, tasks, jobs=2)
    killed: list[int] = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_a_running_chunk, args=(killed, stop))
    killer.start()
    try:
        records = Executor("ray", batch_size=4).map(_task, tasks)
    finally:
        stop.set()
        killer.join()
    assert len(killed) == 1, "no chunk was seen running: nothing was killed"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert len(records) == len(tasks)
    assert [(r["T"], r["seed"]) for r in records] == [(T, seed) for T, seed, *_ in tasks]
    assert_records_close([numbers(r) for r in records], [numbers(r) for r in reference], SAME_PATH_RTOL)
    # The worker was killed while executing a chunk, so those results can only come from Ray's rerun.


def test_rllib_ppo_example_trains_on_the_native_vector_env(cluster: Cluster) -> None:
    pytest.importorskip("ray.rllib")
    from agents.rllib import env_creator, train_ppo_example

    vec = env_creator({"T": 60, "num_envs": 3})
    assert type(vec.unwrapped).__name__ == "RisUavVectorEnv"
    assert vec.metadata["autoreset_mode"].value == "NextStep"
    rows = train_ppo_example(iterations=2, T=60, num_env_runners=1, num_envs_per_env_runner=4)
    assert [r["iteration"] for r in rows] == [1, 2]
    assert rows[0]["env_classes"] == ["RisUavVectorEnv"]
    assert rows[-1]["env_steps"] >= 2 * 60 * 4
    # R-bar of a real flight: positive and below the rate of the best slot of the paper scenario.
    assert all(r["average_rate"] is not None and 0 < r["average_rate"] < 10 for r in rows)


def _kill_after_second_checkpoint(run_dir: Path, killed: list[int], stop: threading.Event) -> None:
    # Once the second checkpoint's zip appears, the first is whole: the restart must resume from it
    # or later (a half-written second one is dropped by agents.sweep.drop_incomplete_checkpoints).
    attempts = run_dir / "attempts.json"
    while not stop.is_set():
        if attempts.is_file() and len(list((run_dir / "checkpoints").glob("rl_model_*_steps.zip"))) >= 2:
            os.kill(json.loads(attempts.read_text())[0]["pid"], signal.SIGKILL)
            killed.append(1)
            return
        time.sleep(0.02)


def test_tune_sweep_of_two_trials_resumes_a_killed_trial(cluster: Cluster, tmp_path: Path) -> None:
    from agents.cli import main
    from agents.sweep import _run_dir, grid, parse_grid

    out = tmp_path / "sweep"
    steps = 2048
    argv = ["sweep", "--algo", "ppo", "--seeds", "0", "--params", "learning_rate=3e-4,1e-3", "n_steps=64"]
    argv += ["batch_size=64", "n_epochs=2", "--timesteps", str(steps), "--n-envs", "2", "--env-kwargs", "T=60"]
    argv += ["--eval-freq", "512", "--eval-episodes", "2", "--checkpoint-freq", "256", "--out", str(out)]
    argv += ["--backend", "ray", "--max-failures", "2"]
    trials = grid(*parse_grid(["learning_rate=3e-4,1e-3", "n_steps=64", "batch_size=64", "n_epochs=2"]), [0])
    victim = _run_dir(out.resolve() / "runs", trials[0])
    killed: list[int] = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_after_second_checkpoint, args=(victim, killed, stop))
    killer.start()
    try:
        assert main(argv) == 0
    finally:
        stop.set()
        killer.join()
    assert killed, "the trial finished before its worker could be killed"
    attempts = json.loads((victim / "attempts.json").read_text())
    assert len(attempts) == 2 and attempts[1]["started_from_steps"] > 0
    assert attempts[1]["pid"] != attempts[0]["pid"]
    doc = json.loads((out / "sweep.json").read_text())
    assert [r["tag"] for r in doc["configurations"]] == ["learning_rate=0.0003", "learning_rate=0.001"]
    for row in doc["configurations"]:
        assert row["final_timesteps"] == [steps]
        assert 0 < row["final_ratio_mean"] <= 1.0001
    for trial in trials:
        assert json.loads((_run_dir(out.resolve() / "runs", trial) / "run.json").read_text())["timesteps"] == steps
    assert "| configuration |" in (out / "sweep.md").read_text()
    assert (out / "learning_curves.png").stat().st_size > 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
    except OSError:
        return False
    return True


@pytest.fixture
def running_cluster(tmp_path: Path) -> Iterator[str]:
    """A cluster of `ray start --head` (1 CPU) on free ports, whose address file makes it the one a
    plain ``ray.init()`` on this machine joins; without token authentication (``RAY_AUTH_MODE``),
    which Ray 2.60 turns on for a local `ray start` and a driver without the token cannot pass.
    Stopped afterwards, also on failure, by ending the process group of its `ray start --block`
    (the processes it started: `ray stop` would stop every Ray on the machine, others' too)."""
    port, client_port = _free_port(), _free_port()
    address = f"127.0.0.1:{port}"
    command = [str(Path(sys.executable).with_name("ray")), "start", "--head", "--port", str(port)]
    command += ["--ray-client-server-port", str(client_port), "--node-ip-address", "127.0.0.1", "--num-cpus", "1"]
    command += ["--include-dashboard=false", "--disable-usage-stats", "--block"]
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"} | {"RAY_AUTH_MODE": "disabled"}
    log = open(tmp_path / "ray-start.log", "w")  # closed in the finally below
    head = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not _listening(port):
            assert head.poll() is None, (tmp_path / "ray-start.log").read_text()[-2000:]
            assert time.monotonic() < deadline, "ray start did not listen within 120 s"
            time.sleep(0.5)
        yield address
    finally:
        # `ray start --block` outlives SIGTERM for minutes: SIGKILL the group after a short grace.
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:
                break
            try:
                head.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        log.close()
        current = Path("/tmp/ray/ray_current_cluster")
        if current.is_file() and current.read_text().strip().endswith(f":{port}"):
            current.unlink()


CONNECT = """
import json, sys
import ray
from baselines.executor import Executor, connect_ray
started = connect_ray(None, 2)
records = Executor("ray").map(pow, [(2, 3), (3, 2)])
context = {"gcs": ray.get_runtime_context().gcs_address, "cpus": ray.cluster_resources().get("CPU")}
print(json.dumps({"started": started, "records": records, **context}))
ray.shutdown()
"""


def _python(code: str, env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess[str]:
    root = str(Path(__file__).resolve().parent.parent)
    env = {**env, "PYTHONPATH": os.pathsep.join([root, env.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout)


def test_without_an_address_a_private_ray_starts_beside_a_running_cluster(running_cluster: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    done = _python(CONNECT, env)
    assert done.returncode == 0, done.stderr[-2000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert seen["started"] and seen["records"] == [8, 9]
    # Its own Ray of the CPUs asked for, not the running cluster (1 CPU). Ray names the node by
    # this machine's IP rather than 127.0.0.1, so the port tells the clusters apart.
    port = running_cluster.rpartition(":")[2]
    assert seen["gcs"].rpartition(":")[2] != port and seen["cpus"] == 2
    # With RAY_ADDRESS, that cluster, with its own CPUs (no num_cpus).
    done = _python(CONNECT, {**env, "RAY_ADDRESS": running_cluster})
    assert done.returncode == 0, done.stderr[-2000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert seen["gcs"].rpartition(":")[2] == port and seen["cpus"] == 1 and seen["records"] == [8, 9]


WRONG = "127.0.0.1:1"


def test_a_wrong_address_fails_within_30_s_with_one_line(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    sweep = ["sweep", "--algo", "ppo", "--seeds", "0", "--timesteps", "64", "--eval-freq", "64"]
    commands = {
        "sweep": [*sweep, "--backend", "ray", "--address", WRONG, "--out", str(tmp_path / "s")],
        "reproduce": ["reproduce", "--quick", "--backend", "ray", "--address", WRONG, "--out", str(tmp_path / "r")],
    }
    for name, argv in commands.items():
        began = time.monotonic()
        done = _python(f"import sys; from agents.cli import main; sys.exit(main({argv!r}))", env, timeout=60)
        assert time.monotonic() - began < 30, name
        assert done.returncode == 2, done.stderr[-2000:]
        assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"ris-uav {name}: error: --address {WRONG}")
        assert not (tmp_path / "s").exists() and not (tmp_path / "r").exists()
    # The connection itself (the executor's and the sweep's), and RAY_ADDRESS naming a dead cluster.
    code = "from baselines.executor import connect_ray\ntry:\n    connect_ray({!r}, 1)\nexcept ValueError as e:\n"
    code += "    print(e)"
    cases = ((WRONG, env, "--address"), (None, {**env, "RAY_ADDRESS": WRONG}, "RAY_ADDRESS"))
    for address, environment, source in cases:
        began = time.monotonic()
        done = _python(code.format(address), environment, timeout=60)
        assert time.monotonic() - began < 30
        assert done.stdout.startswith(f"{source} {WRONG}: no Ray cluster answers there"), done.stdout + done.stderr
