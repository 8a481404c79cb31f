"""``baselines.executor`` (local backend) and the parts of ``ris-uav sweep`` that need no Ray."""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from pathlib import Path

import pytest

from baselines.executor import (
    Executor,
    add_backend_arguments,
    backend_flags,
    chunk_indices,
    executor_from_args,
    import_ray,
    map_tasks,
)


def square_plus(x: int, y: int) -> tuple[int, int]:
    return x * x + y, x


@pytest.mark.parametrize(("n", "chunks"), [(0, 3), (1, 4), (7, 3), (12, 4), (5, 9)])
def test_chunks_cover_every_task_once(n: int, chunks: int) -> None:
    got = chunk_indices(n, chunks)
    assert sorted(i for chunk in got for i in chunk) == list(range(n))
    assert all(got) and len(got) == min(max(chunks, 1), n)
    # Dealt round-robin: sizes differ by at most one.
    assert not got or max(map(len, got)) - min(map(len, got)) <= 1


@pytest.mark.parametrize(("jobs", "batch_size"), [(1, None), (2, None), (2, 3), (3, 10)])
def test_local_results_come_in_task_order(jobs: int, batch_size: int | None) -> None:
    tasks = [(x, 100 * x) for x in range(11)]
    done: list[int] = []
    got = map_tasks(square_plus, tasks, jobs=jobs, batch_size=batch_size, progress=done.append)
    assert got == [square_plus(*t) for t in tasks]
    assert sum(done) == len(tasks)


def test_bad_executor_options_are_one_line_errors() -> None:
    with pytest.raises(ValueError, match="backend 'dask'"):
        Executor("dask")
    with pytest.raises(ValueError, match="--jobs 0"):
        Executor(jobs=0)
    with pytest.raises(ValueError, match="--batch-size 0"):
        Executor(batch_size=0)
    with pytest.raises(ValueError, match="only with --backend ray"):
        Executor("local", address="10.0.0.1:6379")


def test_backend_arguments_round_trip_to_the_command_line() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--jobs", type=int)
    add_backend_arguments(parser)
    local = executor_from_args(parser.parse_args(["--jobs", "3"]))
    assert (local.backend, local.workers, backend_flags(local)) == ("local", 3, "")
    args = parser.parse_args(["--backend", "ray", "--address", "auto", "--batch-size", "4"])
    pytest.importorskip("ray")
    ray_executor = executor_from_args(args)
    assert backend_flags(ray_executor) == " --backend ray --address auto --batch-size 4"


def test_ray_backend_without_ray_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    # None in sys.modules makes ``import ray`` fail as if it were not installed.
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r'pip install -e "\.\[ray\]"'):
        import_ray()
    parser = argparse.ArgumentParser()
    add_backend_arguments(parser)
    with pytest.raises(ImportError, match="--backend ray needs Ray"):
        executor_from_args(parser.parse_args(["--backend", "ray"]))


def test_sweep_grid_and_seeds() -> None:
    from agents.sweep import grid, parse_grid, parse_seeds

    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0-2,9") == [0, 1, 2, 9]
    for bad in ("a", "3-1", "1,1"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)
    fixed, swept = parse_grid(["learning_rate=3e-4,1e-4", "n_steps=64", "gamma=0.9,0.99"])
    assert fixed == {"n_steps": 64} and swept == {"learning_rate": [3e-4, 1e-4], "gamma": [0.9, 0.99]}
    trials = grid(fixed, swept, [0, 1])
    assert len(trials) == 8
    assert len({(t["tag"], t["seed"]) for t in trials}) == 8
    assert all(t["params"]["n_steps"] == 64 for t in trials)
    with pytest.raises(ValueError, match="given twice"):
        parse_grid(["gamma=0.9", "gamma=0.99"])


def test_incomplete_checkpoints_are_dropped(tmp_path: Path) -> None:
    from agents.sweep import drop_incomplete_checkpoints

    folder = tmp_path / "checkpoints"
    folder.mkdir()
    for steps in (100, 200, 300):
        with zipfile.ZipFile(folder / f"rl_model_{steps}_steps.zip", "w") as archive:
            archive.writestr("data", json.dumps({"steps": steps}))
        if steps != 300:  # the newest lost its statistics: the worker died between the two files
            (folder / f"rl_model_vecnormalize_{steps}_steps.json").write_text(json.dumps({"steps": steps}))
    # The middle one's zip is cut short, as a kill in the middle of the write leaves it.
    whole = (folder / "rl_model_200_steps.zip").read_bytes()
    (folder / "rl_model_200_steps.zip").write_bytes(whole[: len(whole) // 2])
    assert drop_incomplete_checkpoints(tmp_path, {"model", "vecnormalize"}) == [300, 200]
    assert sorted(p.name for p in folder.glob("*_steps.*")) == [
        "rl_model_100_steps.zip",
        "rl_model_vecnormalize_100_steps.json",
    ]
    assert len(list((folder / "incomplete").iterdir())) == 3
    # Nothing left to drop: the newest is whole.
    assert drop_incomplete_checkpoints(tmp_path, {"model", "vecnormalize"}) == []
