"""The ``ris-uav`` commands lose nothing and fail in one line (issue 20 items 3-4, issue 21 items 2, 6).

Every command refuses a used output before any work unless ``--overwrite``; a failing command
leaves no file; files get the umask's mode; bad input is one line and exit status 2, never a
traceback or a silent guess; a core-only install (gymnasium + numpy) runs ``ris-uav --help``
and names the extra a command needs.
"""

import json
import os
import stat
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from agents.cli import COMMANDS, build_parser, main, package_extras
from baselines.reproduce import ordering_note
from baselines.variants import checks_table
from ris_uav_env.records import claim_outputs, write_json, write_text

ROOT = Path(__file__).resolve().parents[1]
PRETRAINED = ROOT / "agents" / "pretrained"
PPO = PRETRAINED / "ppo-RisUav-v0.zip"
BITS1 = str(PRETRAINED / "ppo-RisUav-v0-bits1.zip")
GENERALIST = str(PRETRAINED / "ppo-RisUavRandom-v0.zip")
SWEEP = ROOT / "results" / "variants" / "variants.json"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}


def _status(argv: list[str]) -> int:
    """``ris-uav ARGV``'s exit status: what ``main`` returns, or what argparse exits with."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def _one_line(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error: "), err
    return err[0]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------------------ nothing lost
# (command line with OUT for the output folder, the output an earlier run left there)
USED = {
    "compare": (["compare", "--draws", "2", "--out", "OUT"], "variants.json"),
    "compare bench": (["compare", "--draws", "2", "--parts", "bench", "--out", "OUT"], "bench.md"),
    "compare multi-user": (
        ["compare", "--env", "RisUavMultiUser-v0", "--draws", "2", "--out", "OUT"],
        "baselines.json",
    ),
    "figures multi-user": (
        ["figures", "--env", "RisUavMultiUser-v0", "--baselines", "none.json", "--out", "OUT"],
        "min_rate_vs_T.md",
    ),
    "reproduce": (["reproduce", "--draws", "2", "--T", "60", "--out", "OUT"], "fig3.json"),
    "evaluate --json": (["evaluate", "--model", str(PPO), "--episodes", "2", "--json", "OUT/e.json"], "e.md"),
    "evaluate --plot": (
        ["evaluate", "--model", str(PPO), "--episodes", "2", "--json", "OUT/e.json", "--plot", "OUT/q.png"],
        "q.png",
    ),
    "sca-scaling": (["sca-scaling", "--draws", "1", "--N", "40", "--out", "OUT"], "sca_scaling.md"),
    "bench": (["bench", "--quick", "--out", "OUT"], "bench_quick.json"),
    "evaluate b-bit": (
        ["evaluate", "--model", BITS1, "--env-kwargs", "phase_bits=1", "--episodes", "2", "--json", "OUT/b.json"],
        "b.md",
    ),
    "figures": (
        ["figures", "--sweep", str(SWEEP), "--model", str(PPO), "--name", "PPO", "--out", "OUT"],
        "csi_agents.png",
    ),
    "evaluate instances": (
        ["evaluate", "--model", GENERALIST, "--episodes", "1", "--paper-draws", "0", "--json", "OUT/evaluation.json"],
        "worst_trajectories.png",
    ),
}


@pytest.mark.parametrize("case", sorted(USED))
def test_a_used_output_is_refused_in_one_line_before_any_work(case, tmp_path, capsys):
    argv, earlier = USED[case]
    (tmp_path / earlier).write_text("an earlier run's result\n")
    before = _tree(tmp_path)
    assert _status([a.replace("OUT", str(tmp_path)) for a in argv]) == 2
    line = _one_line(capsys, argv[0])
    assert f"{tmp_path / earlier} exists" in line and "--overwrite" in line, line
    assert _tree(tmp_path) == before


def test_overwrite_replaces_the_earlier_run_and_files_follow_the_umask(tmp_path, capsys):
    (tmp_path / "fig3.json").write_text("{}")
    old = os.umask(0o027)
    try:
        argv = ["reproduce", "--draws", "2", "--T", "60", "--jobs", "1", "--phase-draws", "2", "--no-progress"]
        assert main([*argv, "--out", str(tmp_path), "--overwrite"]) == 0
    finally:
        os.umask(old)
    assert json.loads((tmp_path / "fig3.json").read_text())["meta"]["draws"] == 2
    for name in ("fig2.png", "fig3.png", "fig3.csv", "fig3.json", "reproduce.md"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640, name
    out = capsys.readouterr().out
    assert "Ordering of the means" in out and "not met" not in out


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_atomic_writes_take_their_mode_from_the_umask(umask, tmp_path):
    old = os.umask(umask)
    try:
        write_text(tmp_path / "a.md", "x")
        write_json(tmp_path / "b.json", {"x": 1})
    finally:
        os.umask(old)
    for name in ("a.md", "b.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.md", "b.json"]  # no temporary file left


def test_claim_outputs_checks_everything_and_creates_nothing(tmp_path):
    target = tmp_path / "new" / "deeper" / "r.json"
    assert claim_outputs([target]) == [target]
    assert not (tmp_path / "new").exists()
    with pytest.raises(ValueError, match="the same file"):
        claim_outputs([tmp_path / "a.json", tmp_path / "." / "a.json"])
    with pytest.raises(IsADirectoryError, match="is a folder"):
        claim_outputs([tmp_path], option="--json")
    (tmp_path / "a.json").write_text("1")
    with pytest.raises(FileExistsError, match="--overwrite"):
        claim_outputs([tmp_path / "a.json", tmp_path / "b.json"])
    claim_outputs([tmp_path / "a.json"], overwrite=True)
    assert (tmp_path / "a.json").read_text() == "1"


def test_variants_report_rewrites_its_own_report_in_place(tmp_path, capsys):
    """``--parts report`` is asked to redo OUT's tables and figures from OUT/variants.json."""
    sweep = json.loads(SWEEP.read_text())  # its first two draws: a small record of the same form
    for key in ("bits_draws", "csi_draws"):
        sweep[key] = [r for r in sweep[key] if r["seed"] < sweep["seed"] + 2]
    write_json(tmp_path / "variants.json", sweep)
    (tmp_path / "variants.md").write_text("old\n")
    assert main(["compare", "--parts", "report", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "variants.md").read_text().startswith("# Realistic RIS: b-bit phases and imperfect CSI")
    assert json.loads((tmp_path / "variants.json").read_text())["bits_draws"] == sweep["bits_draws"]
    assert capsys.readouterr().out.splitlines()[-1].startswith("smallest_optimal_minus_nearest_per_slot ")


# ------------------------------------------------------------------------------ half-done
def test_evaluate_checks_plot_and_json_before_writing_anything(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    base = ["evaluate", "--model", str(PPO), "--episodes", "2"]
    assert _status([*base, "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "folder")]) == 2
    assert "is a folder" in _one_line(capsys, "evaluate")
    assert _status([*base, "--json", str(tmp_path / "folder")]) == 2
    assert "is a folder" in _one_line(capsys, "evaluate")
    assert _status([*base, "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.md")]) == 2
    assert "the same file" in _one_line(capsys, "evaluate")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


# ------------------------------------------------------------------------------ one line, exit 2
def test_foreign_records_and_env_ids_are_one_line(tmp_path, capsys):
    (tmp_path / "variants.json").write_text("{}")
    before = _tree(tmp_path)
    assert _status(["compare", "--parts", "report", "--out", str(tmp_path)]) == 2
    assert "not a record of `ris-uav compare`" in _one_line(capsys, "compare")
    (tmp_path / "bad.json").write_text(json.dumps({"bits_draws": [{"T": 1}], "csi_draws": [], "draws": 2, "seed": 0}))
    argv = ["figures", "--model", str(PPO), "--name", "P", "--out", str(tmp_path / "f")]
    assert _status([*argv, "--sweep", str(tmp_path / "variants.json")]) == 2
    assert "not a record of `ris-uav compare`" in _one_line(capsys, "figures")
    assert _status([*argv, "--sweep", str(tmp_path / "bad.json")]) == 2
    assert "its draws are not those of `ris-uav compare`" in _one_line(capsys, "figures")
    assert _status(["bench", "--env", "Bogus-v0", "--out", str(tmp_path / "b")]) == 2
    assert "--env Bogus-v0: unknown env id; registered: RisUav-v0" in _one_line(capsys, "bench")
    assert _tree(tmp_path) == {**before, "bad.json": (tmp_path / "bad.json").read_bytes()}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate", "--model", str(PPO), "--paper-draws", "2"], "--paper-draws does not apply to RisUav-v0 (paper)"),
        (["evaluate", "--model", GENERALIST, "--plot-draws", "1"], "--plot-draws does not apply to RisUavRandom-v0"),
        (["evaluate", "--model", str(PPO), "--env", "Bogus-v0"], "--env Bogus-v0: unknown env id; registered:"),
        (["evaluate", "--model", str(PPO), "--env-kwargs", "{1"], "--env-kwargs '{1': not a JSON object"),
        (["evaluate", "--model", str(PPO), "--env-kwargs", "T"], "--env-kwargs 'T': expected KEY=VALUE"),
        (["compare", "--env", "RisUavMultiUser-v0", "--bits", "1"], "--bits does not apply to RisUavMultiUser-v0"),
        (["compare", "--env", "RisUavRandom-v0"], "RisUavRandom-v0 (random instances) needs --out"),
        (["figures", "--env", "RisUavRandom-v0"], "RisUavRandom-v0 (random instances): no figures registered"),
        (["compare", "--env-kwargs", "phase_bits=1"], "sweeps its settings itself"),
        (["figures", "--env", "RisUavMultiUser-v0", "--out", "x"], "RisUavMultiUser-v0 (multi-user) needs --baselines"),
        (["imitate", "--env", "RisUavMultiUser-v0", "--n-envs", "4"], "--n-envs does not apply to RisUavMultiUser-v0"),
        (["imitate", "--env", "RisUav-v0", "--env-kwargs", "phase_bits=0"], "phase_bits = 0"),
    ],
)
def test_every_setting_takes_its_own_options_and_refuses_others_in_one_line(argv, message, tmp_path, capsys):
    """The generic commands read the setting from ``baselines.settings`` and its family's options;
    an option of another family, an unknown id or bad ``--env-kwargs`` is one line, exit 2."""
    assert _status([*argv, *(["--json", str(tmp_path / "e.json")] if argv[0] == "evaluate" else [])]) == 2
    assert message in _one_line(capsys, argv[0])
    assert not any(tmp_path.iterdir())


def test_no_abbreviated_options_and_no_negative_bench_time(tmp_path, capsys):
    assert _status(["train", "--algo", "ppo", "--timestep", "5", "--out", str(tmp_path / "r")]) == 2
    assert "unrecognized arguments: --timestep 5" in _one_line(capsys, "train")
    assert _status(["compare", "--bench-seconds", "-1", "--out", str(tmp_path / "v")]) == 2
    assert "--bench-seconds -1.0: expected a finite time > 0" in _one_line(capsys, "compare")
    parser = build_parser()
    assert parser.allow_abbrev is False
    subparsers = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert sorted(subparsers) == sorted(COMMANDS)
    assert all(sub.allow_abbrev is False and "_unavailable" not in sub._defaults for sub in subparsers.values())
    assert not any(tmp_path.iterdir())


# ------------------------------------------------------------------------------ core-only install
BLOCKER = """
import sys
for name in {names!r}:
    sys.modules[name] = None  # "import name" raises ModuleNotFoundError, as if not installed
"""
HEAVY = ("torch", "stable_baselines3", "cvxpy", "clarabel", "scipy", "matplotlib", "joblib", "tqdm", "yaml")


def _core_only(tmp_path: Path, *argv: str) -> subprocess.CompletedProcess[str]:
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(BLOCKER.format(names=HEAVY))
    env = {**ENV, "PYTHONPATH": f"{site}{os.pathsep}{ROOT}"}
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *argv], capture_output=True, text=True, env=env, cwd=tmp_path
    )


def test_a_core_only_install_runs_help_and_names_the_missing_extra(tmp_path):
    done = _core_only(tmp_path, "--help")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert "train PPO or SAC" in done.stdout and "(needs the agents extra)" in done.stdout
    agents = "needs the agents extra (no module 'stable_baselines3'): pip install \"ris-uav-env[agents]\""
    cases = [
        (["train", "--algo", "ppo"], agents),
        (["train", "--help"], agents),
        (["sca-scaling", "--draws", "1", "--out", "new/out"], "needs the baselines extra (no module 'cvxpy')"),
        # Its families' options are the baselines extra's modules.
        (["compare", "--env", "RisUavMultiUser-v0", "--out", "new/c"], 'pip install "ris-uav-env[baselines]"'),
        (["evaluate", "--model", str(PPO), "--json", "e/e.json"], 'pip install "ris-uav-env[agents,baselines]"'),
    ]
    for argv, message in cases:
        done = _core_only(tmp_path, *argv)
        err = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(err) == 1 and err[0].startswith(f"ris-uav {argv[0]}: error: "), err
        assert message in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]


def test_the_extras_named_are_those_of_pyproject():
    """Read from the installed metadata, which is pyproject.toml's (an install older than a new
    dependency lacks it, hence the one direction)."""
    optional = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    extras = package_extras()
    for module, named in extras.items():
        install = {"yaml": "pyyaml"}.get(module, module.replace("_", "-"))
        for extra in named:
            assert any(r.lower().startswith(install) for r in optional[extra]), (module, extra)
    assert extras["torch"] == extras["stable_baselines3"] == extras["yaml"] == ["agents"]
    assert extras["cvxpy"] == extras["clarabel"] == ["baselines"]
    assert extras["matplotlib"] == ["render", "baselines", "agents"]


# ------------------------------------------------------------------------------ papercuts
def test_help_is_for_users(capsys):
    assert _status(["--help"]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[2].startswith("ris-uav: the RIS-assisted UAV downlink of Li et al.")
    for words in ("ris-uav reproduce --quick", "ris-uav train", "ris-uav evaluate", "runs/", "--overwrite"):
        assert words in text
    assert "lives in ``agents``" not in text


def _pairs(difference: float, ci95: float) -> dict[str, list[dict[str, object]]]:
    met = {"higher": "JT&PB", "relation": ">", "lower": "HT/PB", "met": True, "difference": 0.1, "ci95": 0.01}
    odd = {"higher": "T/NPB", "relation": ">=", "lower": "HT/NPB", "met": False}
    return {"ordering_pairs": {"200": [met, {**odd, "difference": difference, "ci95": ci95}]}}


def test_reproduce_words_an_unordered_pair_as_a_tie_or_a_reversal():
    tie = ordering_note(_pairs(-0.00024, 0.00096), 3)
    assert tie == (
        "Ordering of the means JT&PB > HT/PB > T/NPB >= HT/NPB: holds, except that T/NPB and HT/NPB tie "
        "within the 95% CI at T = 200 s (paired difference -0.00024 ± 0.00096 bps/Hz, K = 3 draws)"
    )
    assert "HT/NPB exceeds T/NPB beyond the 95% CI at T = 200 s" in ordering_note(_pairs(-0.01, 0.001), 50)
    assert ordering_note({"ordering_pairs": {"60": []}}, 3).endswith("holds at every T (K = 3 draws)")


def test_variants_ends_with_a_table_not_a_dict():
    text = checks_table({"bound_holds_for_every_method_and_draw": True, "rates_checked_against_bound": 12})
    assert text == textwrap.dedent(
        """\
        check                                  value
        -------------------------------------  -----
        bound_holds_for_every_method_and_draw  True
        rates_checked_against_bound            12"""
    )
