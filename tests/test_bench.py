"""Smoke test of ``ris-uav bench``: it runs and writes its report (no timing is asserted)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
from agents.bench import main

ROOT = Path(__file__).resolve().parents[1]


def test_quick_bench_writes_json_markdown_and_profile(tmp_path):
    args = ["--quick", "--out", str(tmp_path), "--sizes", "1", "8", "--seconds", "0.01", "--ppo-n-envs", "2"]
    assert main([*args, "--sca-N"]) == 0
    report = json.loads((tmp_path / "bench_quick.json").read_text())
    assert [row["num_envs"] for row in report["vector"]["rows"]] == [1, 8]
    for row in report["vector"]["rows"]:
        assert set(row["results"]) == {"native", "CartPoleVectorEnv", "sync"}
        assert all(r["steps_per_s"] > 0 for r in row["results"].values())
    assert report["ppo"]["rows"][0]["n_envs"] == 2
    assert "sca" not in report
    assert report["command"] == "python -m agents.bench " + " ".join([*args, "--sca-N"])
    markdown = (tmp_path / "bench_quick.md").read_text()
    assert "| 8 |" in markdown and "CartPoleVectorEnv" in markdown
    assert "tottime" in (tmp_path / "bench_quick_profile.txt").read_text()
    rows = {row["setup"]: row for row in report["phase_models"]["rows"]}
    assert rows["practical"]["phase_mode"] == "practical" and rows["2-bit practical"]["single_us_per_step"] > 0
    assert "## Phase models" in markdown and "| practical | practical |" in markdown


def test_bad_arguments_give_one_line_and_status_2(capsys):
    assert main(["--quick", "--sizes", "0"]) == 2
    assert capsys.readouterr().err.strip() == "ris-uav bench: error: --sizes: values must be >= 1, got [0]"


@pytest.mark.slow
def test_functional_bench_splits_the_envs_over_the_cpu_devices(tmp_path):
    """``--cpu-devices 2`` gives JAX two host devices, and the functional rows carry the
    ``lax.scan`` with the envs split over them beside the one-device run."""
    out = tmp_path / "b"
    command = [sys.executable, "-m", "agents.bench", "--out", str(out), "--sizes", "1", "--ppo-n-envs", "--sca-N"]
    command += ["--functional-sizes", "64", "--functional-T", "41", "41", "--phase-models", "off"]
    command += ["--repeats", "1", "--seconds", "0.05", "--cpu-devices", "2"]
    subprocess.run(command, check=True, capture_output=True, cwd=ROOT, env={**os.environ, "XLA_FLAGS": ""})
    functional = json.loads((out / "bench.json").read_text())["functional"]
    assert functional["devices"] == 2
    for row in functional["rows"]:
        assert row["devices"] == 2
        assert row["results"]["lax.scan, 2 devices"]["steps_per_s"] > 0
        assert row["sharded_scan_vs_numpy"] > 0
    assert "lax.scan, 2 devices" in (out / "bench.md").read_text()
