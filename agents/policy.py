"""A trained SB3 model with its observation normalisation, acting on raw observations."""

from __future__ import annotations

import functools
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

# The member of the SB3 zip that carries the VecNormalize observation statistics.
NORMALISATION_MEMBER = "ris_uav_normalisation.json"


def normalisation_record(vec_normalize: Any, metadata: dict[str, Any]) -> dict[str, Any]:
    """The observation statistics of a ``VecNormalize`` (or None) as a JSON-able dict."""
    record: dict[str, Any] = {"metadata": metadata, "norm_obs": False}
    if vec_normalize is not None and vec_normalize.norm_obs:
        record.update(
            norm_obs=True,
            mean=vec_normalize.obs_rms.mean.tolist(),
            var=vec_normalize.obs_rms.var.tolist(),
            count=float(vec_normalize.obs_rms.count),
            clip_obs=float(vec_normalize.clip_obs),
            epsilon=float(vec_normalize.epsilon),
        )
    return record


def save_packed(model: Any, path: str | Path, vec_normalize: Any, metadata: dict[str, Any]) -> Path:
    """``model.save`` plus the normalisation record inside the same zip (SB3's loader ignores
    members it does not know), written atomically: the zip is completed and fsynced under a
    temporary name in the same folder, then renamed over ``path``, so a kill at any moment
    leaves either the previous model or the new one, never a truncated file."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".zip", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        model.save(tmp)
        with zipfile.ZipFile(tmp, "a") as archive:
            archive.writestr(NORMALISATION_MEMBER, json.dumps(normalisation_record(vec_normalize, metadata), indent=1))
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_record(path: str | Path) -> dict[str, Any]:
    """The normalisation record packed in the zip at ``path``.

    Raises:
        ValueError: naming ``path``, when it is not a zip of ``save_packed`` (empty, corrupt,
            or a plain SB3 save).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            if NORMALISATION_MEMBER not in archive.namelist():
                raise ValueError(
                    f"{path}: no {NORMALISATION_MEMBER} inside; save models with agents.policy.save_packed"
                )
            return json.loads(archive.read(NORMALISATION_MEMBER))
    except (zipfile.BadZipFile, json.JSONDecodeError, EOFError) as exc:
        raise ValueError(f"{path}: not a model zip of ris-uav train ({type(exc).__name__}: {exc})") from exc


_ACTIVATIONS = {"Tanh": np.tanh, "ReLU": lambda z: np.maximum(z, 0.0)}


class NumpyActor:
    """The deterministic actor of an SB3 ``MlpPolicy`` (PPO: clipped Gaussian mean; SAC:
    tanh-squashed mean) as NumPy matrix products. One slot's action costs microseconds,
    against ~100 us of ``model.predict``'s tensor set-up, which would dominate the time of a
    740-slot trajectory. ``tests/test_agents.py`` checks it against ``model.predict``."""

    def __init__(self, layers: list[tuple[Any, ...]], squash: bool, low: NDArray, high: NDArray) -> None:
        self.layers = layers
        self.squash = squash
        self.low = low
        self.high = high

    @classmethod
    def from_model(cls, model: Any) -> NumpyActor:
        """Extract the actor of ``model``; ``ValueError`` for a policy of another shape."""
        import torch.nn as nn

        policy = model.policy
        if hasattr(policy, "actor"):  # SAC
            modules = [*policy.actor.latent_pi, policy.actor.mu]
            extractor, squash = policy.actor.features_extractor, True
        elif hasattr(policy, "mlp_extractor") and not policy.squash_output:  # PPO
            modules = [*policy.mlp_extractor.policy_net, policy.action_net]
            extractor, squash = policy.pi_features_extractor, False
        else:
            raise ValueError(f"no NumPy actor for {type(policy).__name__}")
        if type(extractor).__name__ != "FlattenExtractor":
            raise ValueError(f"no NumPy actor for features extractor {type(extractor).__name__}")
        layers: list[tuple[Any, ...]] = []
        for module in modules:
            if isinstance(module, nn.Linear):
                weight = module.weight.detach().numpy().T.astype(np.float32)
                layers.append(("linear", weight, module.bias.detach().numpy().astype(np.float32)))
            elif type(module).__name__ in _ACTIVATIONS:
                layers.append(("activation", _ACTIVATIONS[type(module).__name__]))
            else:
                raise ValueError(f"no NumPy actor for layer {module!r}")
        space = model.action_space
        return cls(layers, squash, space.low.astype(np.float32), space.high.astype(np.float32))

    def __call__(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        z = obs
        for layer in self.layers:
            z = z @ layer[1] + layer[2] if layer[0] == "linear" else layer[1](z)
        if self.squash:
            # SB3 maps tanh's [-1, 1] linearly onto the Box.
            return self.low + np.float32(0.5) * (np.tanh(z) + np.float32(1.0)) * (self.high - self.low)
        return np.minimum(np.maximum(z, self.low), self.high)


class Policy:
    """``predict(obs, deterministic=True) -> (action, None)`` on raw ``RisUav-v0`` observations,
    one ``(6,)`` or a batch ``(n, 6)``, as SB3's ``predict``. ``model`` is the SB3 model.

    Deterministic actions come from ``NumpyActor`` when the policy is a plain MLP; stochastic
    ones (and other policies) from ``model.predict``."""

    def __init__(self, model: Any, record: dict[str, Any]) -> None:
        self.model = model
        try:
            self.actor: NumpyActor | None = NumpyActor.from_model(model)
        except ValueError:
            self.actor = None
        self.metadata: dict[str, Any] = record.get("metadata", {})
        self.norm_obs = bool(record["norm_obs"])
        if self.norm_obs:
            self._mean = np.array(record["mean"], dtype=np.float32)
            self._inv_scale = (1.0 / np.sqrt(np.array(record["var"]) + record["epsilon"])).astype(np.float32)
            self._clip = np.float32(record["clip_obs"])

    def normalise(self, obs: Any) -> NDArray[np.float32]:
        """The observation the network sees: VecNormalize's ``clip((obs - mean) / sqrt(var + eps))``."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.norm_obs:
            # np.minimum/np.maximum rather than np.clip: same result, a fifth of the call overhead.
            return np.minimum(np.maximum((obs - self._mean) * self._inv_scale, -self._clip), self._clip)
        return obs

    def predict(
        self,
        obs: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        shape = self.model.observation_space.shape
        if np.shape(obs)[-len(shape) :] != shape:
            raise ValueError(
                f"this policy was trained on {self.metadata.get('env_id', 'an env')} with observations of shape "
                f"{shape}; got {np.shape(obs)}: fly it on the env it was trained on"
            )
        obs = self.normalise(obs)
        if deterministic and self.actor is not None:
            return self.actor(obs), None
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return action, None


def load_policy(path: str | Path, device: str = "cpu") -> Policy:
    """Load a model saved by ``ris-uav train`` (PPO or SAC, read from the packed metadata)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no model file at {path}")
    record = read_record(path)
    algo = record.get("metadata", {}).get("algo")
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if algo not in classes:
        raise ValueError(f"{path}: unknown algo {algo!r} in the packed metadata; expected ppo or sac")
    return Policy(classes[algo].load(path, device=device), record)


@functools.cache
def _cached_policy(path: str) -> Policy:
    return load_policy(path)


def generalist_method(path: str, name: str) -> Any:
    """A ``baselines.compare.PolicyMethod`` flying the ``RisUavRandom-v0`` policy at ``path``
    (loaded once per process) on pinned instances: a picklable factory for sweeps."""
    from baselines.compare import PolicyMethod

    policy = _cached_policy(path)
    env_kwargs = policy.metadata.get("env_kwargs", {})
    return PolicyMethod(policy, name, env_id="RisUavRandom-v0", env_kwargs=env_kwargs)
