"""``ris-uav train`` loses nothing and leaves nothing half-done: each test pins a case a user met.

A finished ``--resume`` keeps its model, another configuration is refused naming the field,
broken checkpoints are passed over (or refused), every input is checked before the folder is
claimed, a failing run leaves no trace, and bad input is one line on stderr with exit status 2.
The runs are tiny (T = 60 s, a few hundred steps), shared through a module-scoped fixture.
"""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents.cli import main
from agents.hyperparams import HYPERPARAMS_DIR
from agents.policy import read_record

PARAMS = ["n_steps=64", "batch_size=64", "n_epochs=1"]


def train_argv(out: Path | None, *extra: str, timesteps: int = 300, params: tuple[str, ...] = ()) -> list[str]:
    argv = ["train", "--algo", "ppo", "--n-envs", "2", "--env-kwargs", "T=60", "--no-progress"]
    argv += ["--eval-freq", "128", "--eval-episodes", "2", "--checkpoint-freq", "128"]
    argv += ["--timesteps", str(timesteps), "--params", *PARAMS, *params]
    return [*argv, *(["--out", str(out)] if out is not None else []), *extra]


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """(a finished run folder, what its training printed): 300 steps asked, 384 trained."""
    out = tmp_path_factory.mktemp("runs") / "run"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(train_argv(out)) == 0
    return out, printed.getvalue()


def copy_of(finished: tuple[Path, str], tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(finished[0], out)
    return out


def state(out: Path) -> dict[str, bytes]:
    """Every file under ``out`` with its bytes: what a refused or finished command must not change."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def one_error(capsys: pytest.CaptureFixture[str], command: str = "train") -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ris-uav {command}: error:"), err
    return err[0]


@pytest.mark.slow
def test_timesteps_rounded_up_to_whole_rollouts_are_said(finished: tuple[Path, str]) -> None:
    out, printed = finished
    assert "--timesteps 300 rounded up to 384 = 3 rollouts of n_steps x n_envs = 64 x 2" in printed
    assert read_record(out / "model.zip")["metadata"]["num_timesteps"] == 384
    # The final model has its checkpoint, so a --resume goes on from where model.zip is.
    assert (out / "checkpoints" / "rl_model_384_steps.zip").is_file()


@pytest.mark.slow
def test_resume_of_a_finished_run_without_checkpoints_keeps_its_files(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = copy_of(finished, tmp_path)
    shutil.rmtree(out / "checkpoints")
    before = state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume")) == 0
    assert "is finished: its model.zip has 384 steps" in capsys.readouterr().out
    assert state(out) == before
    # Longer: there is nothing to continue from but the finished model, which stays.
    assert main(train_argv(out, "--resume", timesteps=1000)) == 2
    assert "model.zip has 384 steps but there is no checkpoint" in one_error(capsys)
    assert state(out) == before


@pytest.mark.slow
def test_resume_never_replaces_model_zip_by_an_older_checkpoint(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = copy_of(finished, tmp_path)
    before = state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=128)) == 0
    assert "is finished: its model.zip has 384 steps (--timesteps 128)" in capsys.readouterr().out
    assert state(out) == before
    # Without the final checkpoint, the newest (256 steps) is older than model.zip: refused.
    for path in (out / "checkpoints").glob("*_384_steps.*"):
        path.unlink()
    before = state(out)
    assert main(train_argv(out, "--resume", timesteps=1000)) == 2
    assert "model.zip has 384 steps but the newest whole checkpoint has 256" in one_error(capsys)
    assert state(out) == before


@pytest.mark.slow
@pytest.mark.parametrize(
    ("extra", "params", "field"),
    [
        (["--n-envs", "4"], (), "n_envs: 2 there, 4 here"),
        ([], ("learning_rate=0.001",), "learning_rate: 0.0003 there, 0.001 here"),
        (["--hyperparams", "{yml}"], (), "learning_rate: 0.0003 there, 0.0001 here"),
        ([], ("normalize=False",), "normalize: {'norm_obs': True, 'norm_reward': True, 'gamma': 0.99} there, None"),
    ],
)
def test_resume_refuses_another_configuration_naming_the_field(
    finished: tuple[Path, str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    params: tuple[str, ...],
    field: str,
) -> None:
    out = copy_of(finished, tmp_path)
    yml = tmp_path / "ppo.yml"
    yml.write_text(
        (HYPERPARAMS_DIR / "ppo.yml").read_text().replace("learning_rate: !!float 3e-4", "learning_rate: !!float 1e-4")
    )
    before = state(out)
    capsys.readouterr()
    extra = [word.format(yml=yml) for word in extra]
    assert main(train_argv(out, "--resume", *extra, timesteps=1000, params=params)) == 2
    message = one_error(capsys)
    assert f"--resume: {out} is another run" in message and field in message
    assert state(out) == before


@pytest.mark.slow
def test_resume_passes_over_a_truncated_checkpoint_and_refuses_when_none_is_whole(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = copy_of(finished, tmp_path)
    # A run killed while training: no model.zip yet, and its newest checkpoint cut short.
    (out / "model.zip").unlink()
    newest = out / "checkpoints" / "rl_model_384_steps.zip"
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    broken = state(out)
    for path in (out / "checkpoints").glob("rl_model_*_steps.zip"):
        if path != newest:
            path.write_bytes(path.read_bytes()[:1000])
    before = state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=512)) == 2
    message = one_error(capsys)
    assert "--resume: no whole checkpoint in" in message and "rl_model_384_steps.zip does not load" in message
    assert state(out) == before
    # With the earlier checkpoints whole again, the run continues from the newest of them.
    for name, data in broken.items():
        (out / name).write_bytes(data)
    assert main(train_argv(out, "--resume", timesteps=512)) == 0
    printed = capsys.readouterr().out
    assert "passed over a newer checkpoint: rl_model_384_steps.zip does not load" in printed
    assert f"resuming from {out / 'checkpoints' / 'rl_model_256_steps.zip'} at 256 steps" in printed
    assert read_record(out / "model.zip")["metadata"]["num_timesteps"] == 512


@pytest.mark.slow
def test_resume_refuses_checkpoints_without_their_vecnormalize_statistics(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = copy_of(finished, tmp_path)
    (out / "model.zip").unlink()
    for path in (out / "checkpoints").glob("rl_model_vecnormalize_*_steps.json"):
        path.unlink()
    before = state(out)
    capsys.readouterr()
    assert main(train_argv(out, "--resume", timesteps=512)) == 2
    assert "rl_model_384_steps.zip has no VecNormalize statistics" in one_error(capsys)
    assert state(out) == before


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (
            "learning_rat=1e-4",
            "--params learning_rat: not a parameter of PPO or of the run (did you mean learning_rate?)",
        ),
        ("learning_rate=fast", "--params learning_rate='fast': expected a finite number"),
        ("n_steps=0", "--params n_steps=0: must be >= 1"),
        ("batch_size=1", "PPO refuses these hyperparameters: `batch_size` must be greater than 1"),
        ("seed=3", "--params seed: set by ris-uav train through --seed"),
    ],
)
def test_bad_params_are_one_line_before_the_folder_is_claimed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], params: str, message: str
) -> None:
    out = tmp_path / "run"
    assert main(train_argv(out, timesteps=128, params=(params,))) == 2
    assert message in one_error(capsys)
    assert not out.exists()


@pytest.mark.slow
def test_the_corrected_rerun_of_a_refused_run_trains(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(train_argv(out, timesteps=128, params=("learning_rat=1e-4",))) == 2
    one_error(capsys)
    assert main(train_argv(out, timesteps=128, params=("learning_rate=1e-4",))) == 0
    assert (out / "model.zip").is_file()


@pytest.mark.slow
def test_a_run_failing_after_its_claim_leaves_no_trace(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The warm start (after the claim) meets another net_arch: the run fails before its first checkpoint.
    init = finished[0] / "model.zip"
    narrow = ("policy_kwargs=dict(net_arch=[8])",)
    out = tmp_path / "run"
    assert main(train_argv(out, "--init-from", str(init), timesteps=128, params=narrow)) == 2
    assert "another policy shape than this run's" in one_error(capsys)
    assert not out.exists()
    # In a folder that held something before (a sweep's attempts.json), only that stays.
    out.mkdir()
    (out / "attempts.json").write_text("[]")
    assert main(train_argv(out, "--resume", "--init-from", str(init), timesteps=128, params=narrow)) == 2
    one_error(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["attempts.json"]


@pytest.mark.slow
def test_temporary_files_of_cut_off_saves_are_removed(
    finished: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = copy_of(finished, tmp_path)
    temps = [
        out / ".best_model.k3j_x9.zip",
        out / ".model.a1b2c3.zip",
        out / ".evaluations.json.q8w7e6.tmp",
        out / ".vecnormalize.pkl.tmp",
        out / "checkpoints" / ".rl_model_512_steps.z9y8.zip",
        out / "checkpoints" / ".rl_model_vecnormalize_512_steps.pkl.tmp",
        out / "checkpoints" / ".rl_model_vecnormalize_512_steps.json.u7i8o9.tmp",
        out / "checkpoints" / ".rl_model_replay_buffer_512_steps.npz.p0o9i8.tmp",
    ]
    for path in temps:
        path.write_bytes(b"cut off")
    (out / ".notes").write_text("the user's own")
    assert main(train_argv(out, "--resume")) == 0  # finished: nothing trains, the temp files still go
    assert not [p for p in temps if p.exists()]
    assert (out / ".notes").read_text() == "the user's own"


def test_bad_hyperparameter_files_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yml"
    bad.write_text("RisUav-v0: [1, 2\n")
    listed = tmp_path / "list.yml"
    listed.write_text("- RisUav-v0\n")
    out = tmp_path / "run"
    for path, message in (
        (tmp_path, "a folder, not a hyperparameter file"),
        (bad, "not a valid YAML file"),
        (listed, "expected entries keyed by env id"),
        (tmp_path / "none.yml", "no such hyperparameter file"),
    ):
        assert main(train_argv(out, "--hyperparams", str(path))) == 2
        assert message in one_error(capsys)
    assert not out.exists()


def test_an_unknown_env_id_is_named_with_the_registered_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(train_argv(out, "--env", "RisUav-v9")) == 2
    message = one_error(capsys)
    assert "--env RisUav-v9: unknown env id (did you mean 'RisUav-v0'?); registered: " in message
    assert not out.exists()


@pytest.mark.slow
def test_the_default_folder_is_new_for_every_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(train_argv(None, timesteps=128)) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(name.startswith("train-") for name in runs)
    assert all((tmp_path / "runs" / name / "model.zip").is_file() for name in runs)
    capsys.readouterr()
    assert main(train_argv(None, "--resume")) == 2
    assert "--resume needs --out" in one_error(capsys)
