"""A trained SB3 model with its observation normalisation, acting on raw observations.

A model zip is read without running anything from it (``read_model``): SB3's own ``load``
unpickles parts of the zip, so a zip with a pickle payload in them would run it. It is called
on no file a user points at (``ris-uav train --resume`` reads its checkpoints through
``read_model`` too: ``agents.checkpoints``). Every member is read through the bounded readers of
``agents.safe_io``, and its content checked: finite weights and statistics, variances >= 0, an
actor of the declared ``net_arch``."""

from __future__ import annotations

import functools
import io
import json
import math
import os
import re
import tempfile
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.safe_io import check_nested_zip, loads_json, zip_member
from baselines.compare import PolicyMethod

# The member of the SB3 zip that carries the VecNormalize observation statistics.
NORMALISATION_MEMBER = "ris_uav_normalisation.json"


def normalisation_record(vec_normalize: Any, metadata: dict[str, Any]) -> dict[str, Any]:
    """The observation statistics of a ``VecNormalize`` (or None) as a JSON-able dict."""
    if vec_normalize is None or not vec_normalize.norm_obs:
        return {"metadata": metadata, "norm_obs": False}
    rms = vec_normalize.obs_rms
    return statistics_record(metadata, rms.mean, rms.var, rms.count, vec_normalize.clip_obs, vec_normalize.epsilon)


def statistics_record(
    metadata: dict[str, Any], mean: Any, var: Any, count: float, clip_obs: float, epsilon: float
) -> dict[str, Any]:
    """The normalisation record of observation statistics: the network sees
    ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``, as ``VecNormalize`` gives it."""
    return {
        "metadata": metadata,
        "norm_obs": True,
        "mean": np.asarray(mean, dtype=np.float64).tolist(),
        "var": np.asarray(var, dtype=np.float64).tolist(),
        "count": float(count),
        "clip_obs": float(clip_obs),
        "epsilon": float(epsilon),
    }


def save_packed(
    model: Any, path: str | Path, vec_normalize: Any, metadata: dict[str, Any], record: dict[str, Any] | None = None
) -> Path:
    """``model.save`` plus the normalisation record (``record``, else that of ``vec_normalize``)
    inside the same zip (SB3's loader ignores members it does not know), written atomically:
    the zip is completed and fsynced under a temporary name in the same folder, then renamed
    over ``path``, so a kill at any moment leaves either the previous model or the new one,
    never a truncated file."""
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
            packed = record if record is not None else normalisation_record(vec_normalize, metadata)
            archive.writestr(NORMALISATION_MEMBER, json.dumps(packed, indent=1))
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
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"{path}: not a model zip of ris-uav train ({type(exc).__name__}: {exc})") from exc
    return loads_json(zip_member(path, NORMALISATION_MEMBER), f"{path}: {NORMALISATION_MEMBER}")


# What the safe loader reads of SB3's members (``read_model``): the ``data`` JSON, plain fields
# only (SB3 stores what JSON cannot hold as ``{":type:": ..., ":serialized:": base64 cloudpickle}``,
# and decoding that runs whatever code it names, so it is never decoded), and the weights, a state
# dict of tensors read by ``torch.load(weights_only=True)``, whose unpickler builds tensors and
# containers only.
DATA_MEMBER = "data"
POLICY_MEMBER = "policy.pth"
SB3_VARIABLES_MEMBER = "pytorch_variables.pth"
SERIALIZED = ":serialized:"
POLICY_CLASSES = {"ppo": "ActorCriticPolicy", "sac": "SACPolicy"}
"""The class of each algo's ``MlpPolicy``, named in the text SB3 writes beside the pickled class."""
DEFAULT_ACTIVATION = {"ppo": "Tanh", "sac": "ReLU"}
"""The hidden layers' activation of each policy class when ``policy_kwargs`` names none."""
_ACTIVATIONS = {"Tanh": np.tanh, "ReLU": lambda z: np.maximum(z, 0.0)}
ACTIVATION_TEXT = re.compile(r"<class 'torch\.nn\.modules\.activation\.(\w+)'>")
"""How SB3 writes an ``activation_fn`` beside the pickled ``policy_kwargs``."""
ACTOR_PREFIXES = {"ppo": ("mlp_extractor.policy_net.", "action_net."), "sac": ("actor.latent_pi.", "actor.mu.")}
"""The state-dict names of the deterministic action's hidden layers and head."""
TRAINING_COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")
"""The plain counts of SB3's ``data`` that a continued run restores (the learning-rate schedule's
progress follows from ``num_timesteps``; the rest SB3 pickles is logging or rebuilt by ``learn``)."""


MAX_LAYERS = 16
"""The most hidden layers a model's ``net_arch`` may name (the project's have 2)."""
MAX_LAYER_WIDTH = 4096
"""The widest hidden layer a model's ``net_arch`` may name (the project's are 64 to 256 wide)."""
DEFAULT_NET_ARCH = {"ppo": [64, 64], "sac": [256, 256]}
"""The actor's hidden widths of each algo's ``MlpPolicy`` when ``policy_kwargs`` names no ``net_arch``."""


def _is_net_arch(value: Any) -> bool:
    def layers(v: Any) -> bool:
        widths = isinstance(v, list) and all(type(n) is int and 1 <= n <= MAX_LAYER_WIDTH for n in v)
        return widths and len(v) <= MAX_LAYERS

    return layers(value) or (
        isinstance(value, dict) and all(isinstance(k, str) and layers(v) for k, v in value.items())
    )


POLICY_KWARGS: dict[str, Callable[[Any], bool]] = {
    "net_arch": _is_net_arch,
    "log_std_init": lambda v: type(v) in (int, float) and math.isfinite(v),
    "ortho_init": lambda v: type(v) is bool,
    "use_sde": lambda v: type(v) is bool,
    "n_critics": lambda v: type(v) is int and 1 <= v <= 10,
    "share_features_extractor": lambda v: type(v) is bool,
}
"""The ``policy_kwargs`` a model is rebuilt with, and the plain values each may take."""


def _non_finite(value: Any, name: str = "") -> str | None:
    """The name of the first tensor in ``value`` (a tensor or nested containers of them) with a NaN or an infinity."""
    import torch

    if isinstance(value, torch.Tensor):
        return name if value.is_floating_point() and not bool(torch.isfinite(value).all()) else None
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list | tuple) else ()
    for key, item in items:
        found = _non_finite(item, f"{name}.{key}" if name else str(key))
        if found is not None:
            return found
    return None


def read_state_dict(path: str | Path, member: str = POLICY_MEMBER) -> Any:
    """The torch object in ``member`` (default the policy's weights) of the zip at ``path``, read
    by ``torch.load(weights_only=True)``: tensors and plain containers, never a pickled object.

    Raises:
        ValueError: one line naming ``path`` and ``member``, when the member holds anything else.
    """
    import torch

    raw = zip_member(Path(path), member)
    # torch's format is itself a zip, whose records torch inflates: each within the caps too.
    check_nested_zip(path, member, raw)
    try:
        with warnings.catch_warnings():
            # torch warns of a pickle protocol it did not write before refusing: the refusal says it.
            warnings.simplefilter("ignore", UserWarning)
            value = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError, ... on bad input
        # The first sentence: torch's message goes on about when weights_only=False would do.
        detail = str(exc).strip().splitlines()[0].split(". ")[0] if str(exc).strip() else ""
        raise ValueError(
            f"{path}: {member} is not a weights-only torch file, refused ({type(exc).__name__}: {detail})"
        ) from exc
    if not isinstance(value, dict):
        raise ValueError(f"{path}: {member} holds a {type(value).__name__}, not a state dict")
    bad = _non_finite(value)
    if bad is not None:
        raise ValueError(f"{path}: {member}: {bad} holds NaN or infinite values, refused")
    return value


def _refuse_serialized(path: Path, key: str, entry: Any) -> None:
    if isinstance(entry, dict) and SERIALIZED in entry:
        raise ValueError(
            f"{path}: {DATA_MEMBER} holds {key} only as a pickled {entry.get(':type:', 'object')}, "
            "which the loader never unpickles"
        )


def _policy_class(path: Path, data: dict[str, Any], algo: str) -> None:
    entry = data.get("policy_class")
    text = entry.get("__init__", "") if isinstance(entry, dict) else ""
    match = re.match(r"<function (\w+)\.__init__ at ", text if isinstance(text, str) else "")
    module = entry.get("__module__", "") if isinstance(entry, dict) else ""
    if match is None or match[1] != POLICY_CLASSES[algo] or not str(module).startswith("stable_baselines3."):
        name = match[1] if match else "no readable name"
        raise ValueError(
            f"{path}: {DATA_MEMBER}'s policy_class is {name}; a {algo} model must be SB3's MlpPolicy "
            f"({POLICY_CLASSES[algo]})"
        )


def _box(path: Path, data: dict[str, Any], key: str) -> Any:
    """The ``Box`` of ``data[key]`` from the shape, dtype and bounds SB3 writes as text beside the pickled space."""
    entry = data.get(key)
    if not isinstance(entry, dict) or entry.get(":type:") != "<class 'gymnasium.spaces.box.Box'>":
        raise ValueError(f"{path}: {DATA_MEMBER}'s {key} is no gymnasium Box")
    try:
        shape = tuple(entry["_shape"])
        if (
            not shape
            or not all(type(n) is int and n >= 1 for n in shape)
            or entry["dtype"] not in ("float32", "float64")
        ):
            raise ValueError(f"shape {entry['_shape']}, dtype {entry['dtype']}")
        bounds = []
        for side in ("low", "high"):
            # numpy's str() of the array: numbers between brackets, "..." when it summarised them.
            words = str(entry[side]).replace("[", " ").replace("]", " ").split()
            if len(words) != math.prod(shape):
                raise ValueError(f"{side} has {len(words)} numbers for shape {shape}")
            bounds.append(np.array([float(w) for w in words], dtype=entry["dtype"]).reshape(shape))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {DATA_MEMBER}'s {key} has no plain shape, dtype and bounds ({exc})") from exc
    return gym.spaces.Box(bounds[0], bounds[1], shape, entry["dtype"])


def _policy_kwargs(path: Path, data: dict[str, Any], algo: str) -> tuple[dict[str, Any], str]:
    """The plain ``policy_kwargs`` and the hidden activation's name. A ``policy_kwargs`` holding a
    class (``activation_fn``) is pickled whole by SB3, with each item beside it as JSON or text:
    those are read, the activation from its text."""
    entry = data.get("policy_kwargs", {})
    if isinstance(entry, dict) and SERIALIZED in entry:
        if entry.get(":type:") != "<class 'dict'>":
            _refuse_serialized(path, "policy_kwargs", entry)
        entry = {k: v for k, v in entry.items() if k not in (":type:", SERIALIZED)}
    if not isinstance(entry, dict):
        raise ValueError(f"{path}: {DATA_MEMBER}'s policy_kwargs is no dict")
    kwargs = dict(entry)
    activation = DEFAULT_ACTIVATION[algo]
    if "activation_fn" in kwargs:
        match = ACTIVATION_TEXT.fullmatch(str(kwargs.pop("activation_fn")))
        if match is None or match[1] not in _ACTIVATIONS:
            raise ValueError(f"{path}: {DATA_MEMBER}'s activation_fn is none of {', '.join(_ACTIVATIONS)}")
        activation = match[1]
    bad = [k for k, v in kwargs.items() if k not in POLICY_KWARGS or not POLICY_KWARGS[k](v)]
    if bad:
        raise ValueError(
            f"{path}: {DATA_MEMBER}'s policy_kwargs {', '.join(f'{k}={kwargs[k]!r}' for k in bad)}: the loader "
            f"rebuilds MlpPolicy from plain {', '.join(POLICY_KWARGS)} and activation_fn only"
        )
    return kwargs, activation


def _check_record(path: Path, record: dict[str, Any], n_obs: int) -> None:
    """The packed normalisation is usable: finite statistics of the observation's length."""
    if not isinstance(record.get("metadata", {}), dict) or type(record.get("norm_obs")) is not bool:
        raise ValueError(f"{path}: {NORMALISATION_MEMBER} has no metadata dict and norm_obs flag")
    if record["norm_obs"]:
        try:
            mean, var = np.asarray(record["mean"], dtype=float), np.asarray(record["var"], dtype=float)
            scalars = np.array([record["epsilon"], record["clip_obs"], record["count"]], dtype=float)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {NORMALISATION_MEMBER}: unreadable statistics ({exc})") from exc
        if mean.shape != (n_obs,) or var.shape != (n_obs,):
            raise ValueError(f"{path}: {NORMALISATION_MEMBER}: statistics of {mean.shape}, observations of ({n_obs},)")
        if not (np.isfinite(mean).all() and np.isfinite(var).all() and np.isfinite(scalars).all()):
            raise ValueError(f"{path}: {NORMALISATION_MEMBER}: non-finite statistics")
        if (var < 0).any() or not (scalars > 0).all():
            raise ValueError(
                f"{path}: {NORMALISATION_MEMBER}: a negative variance or a non-positive epsilon, clip_obs or "
                "count, refused"
            )


@dataclass(frozen=True)
class ModelZip:
    """A model zip of ``save_packed``, read by ``read_model`` without running anything from it."""

    path: Path
    record: dict[str, Any]
    """The packed normalisation record (``NORMALISATION_MEMBER``)."""
    algo: str
    policy_kwargs: dict[str, Any]
    """Plain JSON, without ``activation_fn``."""
    activation: str
    observation_space: Any
    action_space: Any
    seed: int | None
    state_dict: dict[str, Any]
    """``policy.pth``: parameter name -> tensor."""
    training_state: dict[str, Any] | None = None
    """The other ``*.pth`` members by name (optimiser states, ``pytorch_variables``), when read."""
    counters: dict[str, int] | None = None
    """SB3's plain counters of ``data`` (``TRAINING_COUNTERS``) that are there, when read for training."""


def read_model(path: str | Path, training: bool = False) -> ModelZip:
    """The model zip at ``path``, read without unpickling anything: the algo from the packed
    metadata, the policy class, ``policy_kwargs``, spaces and seed from the plain fields of
    SB3's ``data``, the weights weights-only (``read_state_dict``). The optimiser states
    (``*.optimizer.pth``) and ``pytorch_variables.pth`` are read (weights-only too) only with
    ``training``, to continue training; nothing else SB3 pickled into ``data`` (schedules,
    buffers' classes, the last observation) is needed.

    Raises:
        ValueError: one line naming ``path`` and the member, when the zip is not one of
            ``save_packed``, a needed part exists only as a pickled object, a member is over the
            caps of ``agents.safe_io``, or its content is poisoned: non-finite weights or
            statistics, a negative variance, weights of another shape than the declared net_arch.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no model file at {path}")
    record = read_record(path)
    if not isinstance(record, dict):
        raise ValueError(f"{path}: {NORMALISATION_MEMBER} is no JSON object")
    algo = record.get("metadata", {}).get("algo") if isinstance(record.get("metadata", {}), dict) else None
    if algo not in POLICY_CLASSES:
        raise ValueError(f"{path}: unknown algo {algo!r} in the packed metadata; expected ppo or sac")
    data = loads_json(zip_member(path, DATA_MEMBER), f"{path}: {DATA_MEMBER}")
    if not isinstance(data, dict):
        raise ValueError(f"{path}: {DATA_MEMBER} is no JSON object")
    _policy_class(path, data, algo)
    observation_space = _box(path, data, "observation_space")
    action_space = _box(path, data, "action_space")
    policy_kwargs, activation = _policy_kwargs(path, data, algo)
    seed = data.get("seed")
    _refuse_serialized(path, "seed", seed)
    if seed is not None and type(seed) is not int:
        raise ValueError(f"{path}: {DATA_MEMBER}'s seed {seed!r} is no integer")
    _check_record(path, record, observation_space.shape[0])
    state_dict = read_state_dict(path)
    training_state = counters = None
    if training:
        with zipfile.ZipFile(path) as archive:
            members = [m for m in archive.namelist() if m.endswith(".pth") and m != POLICY_MEMBER]
        training_state = {m.removesuffix(".pth"): read_state_dict(path, m) for m in members}
        counters = {k: data[k] for k in TRAINING_COUNTERS if k in data}
        bad = [f"{k}={v!r}" for k, v in counters.items() if type(v) is not int or v < 0]
        if bad:
            raise ValueError(f"{path}: {DATA_MEMBER}'s {', '.join(bad)}: expected counts >= 0")
    model_zip = ModelZip(
        path,
        record,
        algo,
        policy_kwargs,
        activation,
        observation_space,
        action_space,
        seed,
        state_dict,
        training_state,
        counters,
    )
    # The actor's layers chain from the observation to the action in the declared net_arch's
    # widths, or the zip is refused here, whichever path reads it (a warm start, a fine-tune).
    NumpyActor.from_state_dict(model_zip)
    return model_zip


def build_model(model_zip: ModelZip, env: Any = None, device: str = "cpu") -> Any:
    """A fresh SB3 PPO or SAC ``MlpPolicy`` of the zip's plain ``policy_kwargs`` and seed (its
    other hyperparameters SB3's defaults, as ``ris-uav imitate`` and ``imitate-multiuser`` build
    theirs) with the zip's weights loaded, never ``PPO.load``: on ``env`` (a VecEnv of the zip's
    spaces) to train on, or, without one, on the zip's spaces to predict with. A zip read with
    ``training`` also gives its optimiser states and SB3's torch variables (SAC's entropy
    coefficient), as ``load`` would restore them.

    Raises:
        ValueError: one line, when a member does not fit the model (another shape), or ``env``
            has other spaces.
    """
    import torch
    from stable_baselines3 import PPO, SAC

    path = model_zip.path
    # The zip's seed, as SB3's load reseeds with it: a continuation draws what it drew under PPO.load.
    kwargs: dict[str, Any] = {"policy_kwargs": dict(model_zip.policy_kwargs), "device": device, "seed": model_zip.seed}
    if model_zip.activation != DEFAULT_ACTIVATION[model_zip.algo]:
        kwargs["policy_kwargs"]["activation_fn"] = getattr(torch.nn, model_zip.activation)
    algo_cls = {"ppo": PPO, "sac": SAC}[model_zip.algo]
    if env is None:
        if model_zip.algo == "sac":
            # Predictions only: no replay buffer, and the entropy target given (SB3's "auto"
            # reads -dim(action) from an env; it plays no part in acting).
            kwargs.update(buffer_size=1, target_entropy=-float(math.prod(model_zip.action_space.shape)))
        model = algo_cls("MlpPolicy", None, _init_setup_model=False, **kwargs)
        model.observation_space, model.action_space = model_zip.observation_space, model_zip.action_space
        model.n_envs = 1
        model._setup_model()
    else:
        spaces = (env.observation_space.shape, env.action_space.shape)
        if spaces != (model_zip.observation_space.shape, model_zip.action_space.shape):
            raise ValueError(
                f"{path}: a model of observations {model_zip.observation_space.shape} and actions "
                f"{model_zip.action_space.shape}; this env has {spaces[0]} and {spaces[1]}"
            )
        model = algo_cls("MlpPolicy", env, **kwargs)
    load_parameters(model, model_zip, device)
    return model


def load_parameters(model: Any, model_zip: ModelZip, device: str = "cpu") -> None:
    """Load the zip's weights into ``model`` (an SB3 model of the zip's policy), and, for a zip
    read with ``training``, its optimiser states and SB3's torch variables too, as SB3's
    ``load`` restores them; nothing of the zip is unpickled.

    Raises:
        ValueError: one line naming the member, when it does not fit the model.
    """
    from stable_baselines3.common.save_util import recursive_setattr

    path = model_zip.path
    names, variables = model._get_torch_save_params()
    saved = model_zip.training_state
    member = POLICY_MEMBER
    try:
        if saved is None:
            model.policy.load_state_dict(model_zip.state_dict)
        else:
            member = ", ".join(f"{name}.pth" for name in names)
            missing = [f"{name}.pth" for name in names[1:] if name not in saved]
            if missing:
                raise KeyError(f"no {', '.join(missing)}")
            params = {"policy": model_zip.state_dict, **{name: saved[name] for name in names[1:]}}
            model.set_parameters(params, exact_match=True, device=device)
            member = SB3_VARIABLES_MEMBER
            for name in variables:
                value = saved.get(SB3_VARIABLES_MEMBER.removesuffix(".pth"), {}).get(name)
                if value is not None:
                    recursive_setattr(model, f"{name}.data", value.data)
    except (RuntimeError, KeyError, TypeError, AttributeError, ValueError) as exc:
        detail = next((line.strip() for line in str(exc).splitlines()[1:] if line.strip()), str(exc))
        raise ValueError(f"{path}: {member} does not fit a {model_zip.algo} MlpPolicy ({detail})") from exc
    if model.use_sde:
        model.policy.reset_noise()


def actor_widths(model_zip: ModelZip) -> list[int]:
    """The actor's hidden widths that the zip's ``policy_kwargs`` declare (SB3's default without a ``net_arch``)."""
    arch = model_zip.policy_kwargs.get("net_arch", DEFAULT_NET_ARCH[model_zip.algo])
    return list(arch.get("pi", []) if isinstance(arch, dict) else arch)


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
    def from_state_dict(cls, model_zip: ModelZip) -> NumpyActor:
        """The actor of the zip's weights: each hidden Linear followed by the activation, then the head.

        Raises:
            ValueError: naming ``policy.pth``, when its tensors are not such a chain from the
                observation to the action.
        """
        state_dict = model_zip.state_dict
        hidden, head = ACTOR_PREFIXES[model_zip.algo]
        indices = sorted({int(k[len(hidden) :].split(".")[0]) for k in state_dict if k.startswith(hidden)})
        layers: list[tuple[Any, ...]] = []
        width = model_zip.observation_space.shape[0]
        for prefix in [f"{hidden}{i}." for i in indices] + [head]:
            weight, bias = state_dict.get(f"{prefix}weight"), state_dict.get(f"{prefix}bias")
            shapes = [tuple(getattr(t, "shape", ())) for t in (weight, bias)]
            if len(shapes[0]) != 2 or shapes[0][1] != width or shapes[1] != shapes[0][:1]:
                raise ValueError(
                    f"{model_zip.path}: {POLICY_MEMBER}: {prefix}weight/bias of shapes {shapes[0]}, {shapes[1]} "
                    f"after a layer of {width}: not the {model_zip.algo} MlpPolicy's actor"
                )
            layers.append(("linear", weight.numpy().T.astype(np.float32), bias.numpy().astype(np.float32)))
            layers.append(("activation", _ACTIVATIONS[model_zip.activation]))
            width = shapes[0][0]
        layers.pop()  # the head has no activation
        widths = [layer[1].shape[1] for layer in layers[:-1:2]]
        declared = actor_widths(model_zip)
        if widths != declared:
            raise ValueError(
                f"{model_zip.path}: {POLICY_MEMBER}: hidden layers of {widths}, where the declared net_arch gives "
                f"the actor {declared}"
            )
        space = model_zip.action_space
        if width != space.shape[0]:
            raise ValueError(f"{model_zip.path}: {POLICY_MEMBER}: {width} outputs for actions of {space.shape}")
        return cls(layers, model_zip.algo == "sac", space.low.astype(np.float32), space.high.astype(np.float32))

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
    one ``(6,)`` or a batch ``(n, 6)``, as SB3's ``predict``, from a zip read by ``read_model``.

    Deterministic actions come from ``NumpyActor``; stochastic ones from ``model``, the SB3
    model rebuilt from the zip's weights (``build_model``) when first asked for."""

    def __init__(self, model_zip: ModelZip, device: str = "cpu") -> None:
        self.model_zip = model_zip
        self.device = device
        self.actor = NumpyActor.from_state_dict(model_zip)
        record = model_zip.record
        self.metadata: dict[str, Any] = record.get("metadata", {})
        self.observation_shape: tuple[int, ...] = model_zip.observation_space.shape
        self.norm_obs = bool(record["norm_obs"])
        if self.norm_obs:
            self._mean = np.array(record["mean"], dtype=np.float32)
            self._inv_scale = (1.0 / np.sqrt(np.array(record["var"]) + record["epsilon"])).astype(np.float32)
            self._clip = np.float32(record["clip_obs"])

    @functools.cached_property
    def model(self) -> Any:
        """The SB3 model of these weights, built afresh (``build_model``): stochastic actions, saving."""
        return build_model(self.model_zip, device=self.device)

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
        shape = self.observation_shape
        if np.shape(obs)[-len(shape) :] != shape:
            raise ValueError(
                f"this policy was trained on {self.metadata.get('env_id', 'an env')} with observations of shape "
                f"{shape}; got {np.shape(obs)}: fly it on the env it was trained on"
            )
        obs = self.normalise(obs)
        if deterministic:
            return self.actor(obs), None
        action, _ = self.model.predict(obs, deterministic=False)
        return action, None


def load_policy(path: str | Path, device: str = "cpu") -> Policy:
    """Load a model saved by ``ris-uav train`` or ``imitate`` (PPO or SAC, read from the packed
    metadata) without running anything from the zip (``read_model``)."""
    return Policy(read_model(path), device)


@functools.cache
def _cached_policy(path: str) -> Policy:
    return load_policy(path)


def generalist_method(path: str, name: str) -> Any:
    """A ``baselines.compare.PolicyMethod`` flying the ``RisUavRandom-v0`` policy at ``path``
    (loaded once per process) on pinned instances: a picklable factory for sweeps."""
    policy = _cached_policy(path)
    env_kwargs = policy.metadata.get("env_kwargs", {})
    return PolicyMethod(policy, name, env_id="RisUavRandom-v0", env_kwargs=env_kwargs)
