"""Loading a model never runs code from it (``agents.policy.read_model``).

A copy of a shipped zip gets a pickle payload, an object whose ``__reduce__`` creates a marker
file when unpickled, in every pickled part: the ``:serialized:`` fields of SB3's ``data`` JSON
and the ``policy.optimizer.pth`` / ``pytorch_variables.pth`` members (and, for the refusals,
``policy.pth``). SB3's own ``load`` runs it (checked first, so the test can fail); every
``--model`` path and the Python API must not.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from conftest import T_SMALL

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.cli import main
from agents.policy import build_model, load_policy, read_model, save_packed

PRETRAINED = Path(__file__).resolve().parent.parent / "agents" / "pretrained"
SHIPPED = sorted(PRETRAINED.glob("*.zip"))


class Payload:
    """Unpickling it creates ``marker`` (``open(marker, "w")``): code from the file, run."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (self.marker, "w"))


def inject(source: Path, target: Path, marker: Path, members: tuple[str, ...]) -> Path:
    """``source`` with the payload in every ``:serialized:`` field of ``data`` and as each of ``members``."""
    payload = pickle.dumps(Payload(marker))
    with zipfile.ZipFile(source) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(contents["data"])
    for entry in data.values():
        if isinstance(entry, dict) and ":serialized:" in entry:
            entry[":serialized:"] = base64.b64encode(payload).decode()
    contents["data"] = json.dumps(data).encode()
    for name in members:
        contents[name] = payload
    with zipfile.ZipFile(target, "w") as archive:
        for name, raw in contents.items():
            archive.writestr(name, raw)
    return target


def tiny_model(path: Path, activation_fn: object = None, **policy_kwargs: object) -> Path:
    """An untrained PPO of ``ris-uav train``'s shape on RisUav-v0 at T = 60 s, packed with its
    observation statistics: a zip that `evaluate` and `train --init-from` use in seconds."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RisUav-v0", T=T_SMALL)]))
    kwargs = {"log_std_init": -1.0, "net_arch": {"pi": [64, 64], "vf": [64, 64]}, **policy_kwargs}
    if activation_fn is not None:
        kwargs["activation_fn"] = activation_fn
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=kwargs)
    metadata = {"algo": "ppo", "env_id": "RisUav-v0", "env_kwargs": {"T": T_SMALL}, "seed": 0}
    return save_packed(model, path, venv, metadata)


@pytest.fixture
def marker(tmp_path: Path) -> Path:
    return tmp_path / "payload-ran"


def test_the_payload_runs_under_sb3_load(tmp_path: Path, marker: Path) -> None:
    # Without this the other tests could pass with a dead payload.
    from stable_baselines3 import PPO

    evil = inject(PRETRAINED / "ppo-RisUav-v0.zip", tmp_path / "evil.zip", marker, ())
    try:
        PPO.load(evil, device="cpu")
    except Exception:  # the payload returns a file object where SB3 expects a space or a class
        pass
    assert marker.exists()


@pytest.mark.parametrize("source", SHIPPED, ids=lambda p: p.stem)
def test_shipped_zips_read_safely_as_sb3_loads_them(source: Path) -> None:
    import torch
    from stable_baselines3 import PPO, SAC

    model_zip = read_model(source, training=True)
    reference = {"ppo": PPO, "sac": SAC}[model_zip.algo].load(source, device="cpu")
    assert model_zip.policy_kwargs == reference.policy_kwargs
    assert model_zip.observation_space.shape == reference.observation_space.shape
    np.testing.assert_array_equal(model_zip.action_space.low, reference.action_space.low)
    np.testing.assert_array_equal(model_zip.action_space.high, reference.action_space.high)
    expected = reference.policy.state_dict()
    assert model_zip.state_dict.keys() == expected.keys()
    assert all(torch.equal(model_zip.state_dict[k], expected[k]) for k in expected)
    # The rebuilt model acts as the loaded one, and as the NumPy actor.
    policy = load_policy(source)
    obs = np.random.default_rng(0).normal(size=(16, *policy.observation_shape)).astype(np.float32)
    np.testing.assert_array_equal(
        policy.model.predict(obs, deterministic=True)[0], reference.predict(obs, deterministic=True)[0]
    )
    expected_action = reference.predict(policy.normalise(obs), deterministic=True)[0]
    np.testing.assert_allclose(policy.predict(obs)[0], expected_action, atol=1e-5)


def test_python_api_never_runs_the_payload(tmp_path: Path, marker: Path) -> None:
    source = PRETRAINED / "ppo-RisUav-v0.zip"
    evil = inject(source, tmp_path / "evil.zip", marker, ("policy.optimizer.pth", "pytorch_variables.pth"))
    policy = load_policy(evil)
    obs = np.random.default_rng(1).normal(size=(8, 6)).astype(np.float32)
    np.testing.assert_array_equal(policy.predict(obs)[0], load_policy(source).predict(obs)[0])
    policy.predict(obs, deterministic=False)  # through the rebuilt SB3 model
    # Continuing training needs the optimiser state: refused, naming the member.
    with pytest.raises(
        ValueError, match=r"evil\.zip: (policy\.optimizer|pytorch_variables)\.pth is not a weights-only torch file"
    ):
        read_model(evil, training=True)
    assert not marker.exists()


# Each --model path of the CLI, on a zip whose every pickled part (policy.pth too) is the payload.
SWEEP_JSON = PRETRAINED.parents[1] / "results" / "variants" / "variants.json"  # a whole committed sweep record
COMMANDS = {
    "evaluate": ["evaluate", "--episodes", "2", "--json", "{tmp}/e/evaluation.json", "--model", "{zip}"],
    "evaluate b-bit": ["evaluate", "--env-kwargs", "phase_bits=1", "--json", "{tmp}/v/e.json", "--model", "{zip}"],
    "figures": ["figures", "--sweep", "{tmp}/sweep.json", "--name", "p", "--out", "{tmp}/f", "--model", "{zip}"],
    "evaluate instances": ["evaluate", "--episodes", "1", "--json", "{tmp}/g/e.json", "--model", "{zip}"],
    "imitate": ["imitate", "--env", "RisUav-v0", "--out", "{tmp}/i", "--from-model", "{zip}"],
    "imitate designs": [
        "imitate", "--env", "RisUavMultiUser-v0", "--env-kwargs", "T=200", "--out", "{tmp}/m", "--init-from", "{zip}"
    ],
    "train": ["train", "--algo", "ppo", "--out", "{tmp}/t", "--init-from", "{zip}"],
    "reproduce": ["reproduce", "--quick", "--out", "{tmp}/r", "--policy", "{zip}"],
    "benchmark": ["benchmark", "--quick", "--out", "{tmp}/b", "--policy", "paper-T100={zip}"],
}  # fmt: skip
SOURCES = {"imitate designs": "ppo-RisUavMultiUser-v0-T200.zip", "evaluate instances": "ppo-RisUavRandom-v0.zip"}


@pytest.mark.parametrize("case", sorted(COMMANDS))
def test_every_model_path_refuses_a_zip_of_pickles_without_running_it(
    case: str, tmp_path: Path, marker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    command = COMMANDS[case][0]
    source = PRETRAINED / SOURCES.get(case, "ppo-RisUav-v0.zip")
    with zipfile.ZipFile(source) as archive:
        pickled = tuple(name for name in archive.namelist() if name.endswith(".pth"))
    evil = inject(source, tmp_path / "evil.zip", marker, pickled)
    (tmp_path / "sweep.json").write_text(SWEEP_JSON.read_text())
    argv = [a.format(tmp=tmp_path, zip=evil) for a in COMMANDS[case]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"ris-uav {command}: error: ")
    assert "policy.pth is not a weights-only torch file" in err
    assert not marker.exists()
    assert not (tmp_path / "t").exists()  # train refuses before it claims its folder


@pytest.mark.slow
def test_evaluate_and_warm_start_use_a_zip_with_payloads_in_what_they_do_not_need(tmp_path: Path, marker: Path) -> None:
    clean = tiny_model(tmp_path / "clean.zip")
    evil = inject(clean, tmp_path / "evil.zip", marker, ("policy.optimizer.pth", "pytorch_variables.pth"))
    out = tmp_path / "evaluation.json"
    assert main(["evaluate", "--model", str(evil), "--episodes", "2", "--json", str(out), "--no-progress"]) == 0
    assert json.loads(out.read_text())["env_kwargs"] == {"T": T_SMALL}
    argv = ["train", "--algo", "ppo", "--env-kwargs", f"T={T_SMALL}", "--n-envs", "1", "--timesteps", "64"]
    argv += ["--params", "n_steps=64", "batch_size=64", "n_epochs=1", "--eval-freq", "64", "--eval-episodes", "1"]
    argv += ["--init-from", str(evil), "--out", str(tmp_path / "run"), "--no-progress"]
    assert main(argv) == 0
    assert not marker.exists()


def test_corrupt_or_misshapen_weights_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import torch

    source = tiny_model(tmp_path / "clean.zip")
    with zipfile.ZipFile(source) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    state = torch.load(io.BytesIO(contents["policy.pth"]), weights_only=True)
    del state["action_net.bias"]
    cases = {"garbage": b"\x00not a torch file", "truncated": contents["policy.pth"][:200]}
    buffer = io.BytesIO()
    torch.save(state, buffer)
    cases["misshapen"] = buffer.getvalue()
    for name, raw in cases.items():
        broken = tmp_path / f"{name}.zip"
        with zipfile.ZipFile(broken, "w") as archive:
            for member, value in contents.items():
                archive.writestr(member, raw if member == "policy.pth" else value)
        out = tmp_path / f"{name}.json"
        assert main(["evaluate", "--model", str(broken), "--episodes", "2", "--json", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{broken}: policy.pth" in err, err
        assert not out.exists()


def test_imitate_from_a_foreign_zip_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain = tmp_path / "plain.zip"
    load_policy(PRETRAINED / "ppo-RisUav-v0.zip").model.save(plain)  # SB3's own save: no packed record
    expected = {
        plain: "no ris_uav_normalisation.json inside",
        PRETRAINED / "sac-RisUav-v0.zip": "not a PPO clone of `ris-uav imitate`",
        PRETRAINED / "ppo-RisUav-v0.zip": "not a PPO clone of `ris-uav imitate`",
        PRETRAINED / "ppo-RisUavRandom-v0.zip": "cloned on 'RisUavRandom-v0', not --env RisUav-v0",
    }
    for path, message in expected.items():
        out = tmp_path / path.stem
        assert main(["imitate", "--env", "RisUav-v0", "--from-model", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
        assert not out.exists() or not any(out.iterdir())


def test_activation_read_from_its_text_and_pickled_kwargs_refused(tmp_path: Path) -> None:
    import torch

    relu = tiny_model(tmp_path / "relu.zip", activation_fn=torch.nn.ReLU)
    assert read_model(relu).activation == "ReLU"
    policy = load_policy(relu)
    obs = np.random.default_rng(2).normal(scale=3.0, size=(32, 6)).astype(np.float32)
    rebuilt = build_model(read_model(relu))
    assert type(rebuilt.policy.mlp_extractor.policy_net[1]).__name__ == "ReLU"
    expected = rebuilt.predict(policy.normalise(obs), deterministic=True)[0]
    np.testing.assert_allclose(policy.predict(obs)[0], expected, atol=1e-5)
    sgd = tiny_model(tmp_path / "sgd.zip", optimizer_class=torch.optim.SGD)
    with pytest.raises(ValueError, match=r"sgd\.zip: data's policy_kwargs optimizer_class="):
        load_policy(sgd)


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("observation_space", "data's observation_space has no plain shape, dtype and bounds"),
        ("action_space", "data's action_space has no plain shape, dtype and bounds"),
        ("policy_class", "data's policy_class is no readable name"),
        ("policy_kwargs", "data holds policy_kwargs only as a pickled <class 'collections.OrderedDict'>"),
    ],
)
def test_a_needed_part_held_only_as_a_pickle_is_refused(tmp_path: Path, marker: Path, key: str, message: str) -> None:
    evil = inject(PRETRAINED / "ppo-RisUav-v0.zip", tmp_path / "evil.zip", marker, ())
    with zipfile.ZipFile(evil) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(contents["data"])
    payload = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    # Only the pickle, none of the plain text SB3 writes beside it.
    data[key] = {":type:": data[key][":type:"] if key != "policy_kwargs" else "<class 'collections.OrderedDict'>"}
    data[key][":serialized:"] = payload
    contents["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(evil, "w") as archive:
        for name, raw in contents.items():
            archive.writestr(name, raw)
    with pytest.raises(ValueError, match=f"evil.zip: {re.escape(message)}"):
        load_policy(evil)
    assert not marker.exists()
