"""The checkpoints of ``ris-uav train`` as safe files, and ``--resume`` from them without unpickling.

A checkpoint at ``S`` steps is ``rl_model_S_steps.zip`` (``agents.policy.save_packed``: the
weights and optimiser states as torch tensors, read by ``torch.load(weights_only=True)``), with
beside it ``rl_model_vecnormalize_S_steps.json`` (a normalised run: the ``VecNormalize``
running statistics as JSON) and ``rl_model_replay_buffer_S_steps.npz`` (SAC: the replay
buffer's arrays, read with ``allow_pickle=False``). ``restore`` rebuilds the run's model from
its own hyperparameters and loads those files into it; SB3's ``load``, ``VecNormalize.load``
and ``load_replay_buffer``, which unpickle, are never called on them.

Checkpoints of older versions hold the statistics and the buffer as pickles (``.pkl``). They
are refused; a trusted one is converted in place by ``python -m agents.checkpoints RUN``, which
unpickles them (so only on a folder one trusts) and writes the safe files beside them.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy import load_parameters, read_model
from agents.safe_io import load_npz, read_json
from ris_uav_env.records import write_bytes, write_json

CHECKPOINT_PREFIX = "rl_model"
STATS_FORMAT = "ris-uav vecnormalize 1"
BUFFER_FORMAT = "ris-uav replay buffer 1"
BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
"""The arrays of an SB3 ``ReplayBuffer`` a checkpoint keeps (``next_observations`` is None with
``optimize_memory_usage``, and then not kept)."""
CONVERT = "python -m agents.checkpoints"


def stats_path(folder: Path, steps: int) -> Path:
    return folder / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.json"


def buffer_path(folder: Path, steps: int) -> Path:
    return folder / f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.npz"


def pickled_paths(folder: Path, steps: int) -> list[Path]:
    """The pickles an older checkpoint at ``steps`` kept its statistics and buffer in, where they are."""
    names = (
        f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl",
        f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl",
    )
    return [folder / name for name in names if (folder / name).is_file()]


def _rms(rms: Any) -> dict[str, Any]:
    return {"mean": np.asarray(rms.mean).tolist(), "var": np.asarray(rms.var).tolist(), "count": float(rms.count)}


def stats_record(vec_normalize: Any) -> dict[str, Any]:
    """The running statistics of a ``VecNormalize`` (and its settings, for the record) as JSON."""
    return {
        "format": STATS_FORMAT,
        "obs_rms": _rms(vec_normalize.obs_rms),
        "ret_rms": _rms(vec_normalize.ret_rms),
        **{k: getattr(vec_normalize, k) for k in ("norm_obs", "norm_reward")},
        **{k: float(getattr(vec_normalize, k)) for k in ("clip_obs", "clip_reward", "gamma", "epsilon")},
    }


def save_stats(path: Path, vec_normalize: Any) -> None:
    """The ``VecNormalize`` statistics to ``path`` as JSON, atomically."""
    write_json(path, stats_record(vec_normalize))


def load_stats(path: Path, vec_normalize: Any) -> None:
    """Set the running statistics of ``vec_normalize`` (built with the run's settings) from the
    JSON at ``path``, once they are checked: finite means, variances >= 0, counts > 0, of the
    shapes of ``vec_normalize``'s own.

    Raises:
        ValueError: one line naming ``path``, when the file is not such statistics.
    """
    record = read_json(path)
    if not isinstance(record, dict) or record.get("format") != STATS_FORMAT:
        raise ValueError(f"{path}: not VecNormalize statistics of ris-uav train (format {STATS_FORMAT!r})")
    loaded = {}
    for key in ("obs_rms", "ret_rms"):
        own = getattr(vec_normalize, key)
        entry = record.get(key)
        try:
            mean = np.asarray(entry["mean"], dtype=np.float64)
            var = np.asarray(entry["var"], dtype=np.float64)
            count = float(entry["count"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {key} has no numeric mean, var and count ({exc})") from None
        if mean.shape != np.shape(own.mean) or var.shape != np.shape(own.var):
            raise ValueError(
                f"{path}: {key} of shape {mean.shape}, where this run's statistics have {np.shape(own.mean)}"
            )
        if not (np.isfinite(mean).all() and np.isfinite(var).all() and np.isfinite(count)):
            raise ValueError(f"{path}: {key} holds NaN or infinite statistics, refused")
        if (var < 0).any() or count <= 0:
            raise ValueError(f"{path}: {key} has a negative variance or a count <= 0, refused")
        loaded[key] = (mean, var, count)
    for key, (mean, var, count) in loaded.items():
        rms = getattr(vec_normalize, key)
        rms.mean, rms.var, rms.count = mean, var, count


def save_buffer(path: Path, buffer: Any) -> None:
    """The filled part of an SB3 ``ReplayBuffer`` to ``path`` as an ``.npz`` of plain arrays, atomically."""
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {k: getattr(buffer, k)[:filled] for k in BUFFER_ARRAYS if getattr(buffer, k, None) is not None}
    header = {"format": BUFFER_FORMAT, "pos": int(buffer.pos), "full": bool(buffer.full)}
    raw = io.BytesIO()
    np.savez(raw, header=np.array(json.dumps(header)), **arrays)
    write_bytes(path, raw.getvalue())


def load_buffer(path: Path, buffer: Any) -> None:
    """Fill ``buffer`` (the run's own, built with its ``buffer_size``) from the ``.npz`` at ``path``:
    every array of the shape and dtype of the buffer's own filled part, finite.

    Raises:
        ValueError: one line naming ``path``, when the file is not such a buffer.
    """
    expected = {k: getattr(buffer, k) for k in BUFFER_ARRAYS if getattr(buffer, k, None) is not None}
    # Each member no larger than the buffer's own array (plus the .npy header): checked before any is read.
    try:
        with zipfile.ZipFile(path) as archive:
            sizes = {info.filename.removesuffix(".npy"): info.file_size for info in archive.infolist()}
    except (OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not an .npz of arrays ({type(exc).__name__}: {exc})") from None
    over = [k for k, size in sizes.items() if size > (expected[k].nbytes if k in expected else 0) + 4096]
    if over:
        raise ValueError(f"{path}: {', '.join(over)} larger than this run's replay buffer holds, refused")
    arrays = load_npz(path)
    try:
        header = json.loads(str(arrays.pop("header")))
        pos, full = header["pos"], header["full"]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{path}: no replay-buffer header ({exc})") from None
    if header.get("format") != BUFFER_FORMAT or type(pos) is not int or type(full) is not bool:
        raise ValueError(f"{path}: not a replay buffer of ris-uav train (format {BUFFER_FORMAT!r})")
    if not 0 <= pos < buffer.buffer_size:
        raise ValueError(f"{path}: position {pos} outside this run's buffer of {buffer.buffer_size}")
    filled = buffer.buffer_size if full else pos
    if set(arrays) != set(expected):
        raise ValueError(f"{path}: arrays {sorted(arrays)}, where this run's buffer has {sorted(expected)}")
    for key, array in arrays.items():
        shape = (filled, *expected[key].shape[1:])
        if array.shape != shape or array.dtype != expected[key].dtype:
            raise ValueError(
                f"{path}: {key} of {array.dtype} {array.shape}, where this run's buffer takes "
                f"{expected[key].dtype} {shape}"
            )
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise ValueError(f"{path}: {key} holds NaN or infinite values, refused")
    for key, array in arrays.items():
        expected[key][:filled] = array
    buffer.pos, buffer.full = pos, full


def restore(model: Any, path: Path, steps: int) -> None:
    """Load the checkpoint zip at ``path`` into ``model``, the run's model built afresh from its
    own hyperparameters on its env: weights, optimiser states, SB3's torch variables and
    counters (``agents.policy.read_model`` with ``training``: nothing unpickled).

    Raises:
        ValueError: one line naming ``path``, when the zip is refused or is not of ``steps`` steps.
    """

    model_zip = read_model(path, training=True)
    recorded = model_zip.record.get("metadata", {}).get("num_timesteps")
    counters = model_zip.counters or {}
    if recorded != steps or counters.get("num_timesteps", steps) != steps:
        raise ValueError(f"{path}: records {recorded} steps, its name {steps}")
    spaces = (model.observation_space.shape, model.action_space.shape)
    if spaces != (model_zip.observation_space.shape, model_zip.action_space.shape):
        raise ValueError(f"{path}: a model of other observations or actions than this run's {spaces}")
    load_parameters(model, model_zip, device="cpu")
    model.num_timesteps = steps
    for key, value in counters.items():
        if key != "num_timesteps":
            setattr(model, key, value)


def convert(run_dir: Path) -> list[Path]:
    """Write the safe files beside the pickled statistics and buffers of the older checkpoints in
    ``run_dir/checkpoints``, unpickling them with SB3's own loaders: for a run folder one trusts
    only. Returns the files written; the pickles stay.

    Raises:
        ValueError: one line, when ``run_dir`` has no checkpoints folder.
    """
    from stable_baselines3.common.save_util import load_from_pkl

    folder = run_dir / "checkpoints"
    if not folder.is_dir():
        raise ValueError(f"{run_dir}: no checkpoints folder, nothing to convert")
    written = []
    for pickled in sorted(folder.glob(f"{CHECKPOINT_PREFIX}_*_steps.pkl")):
        steps = int(pickled.stem.split("_")[-2])
        loaded = load_from_pkl(pickled)
        if "_vecnormalize_" in pickled.name:
            target = stats_path(folder, steps)
            save_stats(target, loaded)
        else:
            target = buffer_path(folder, steps)
            save_buffer(target, loaded)
        written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.checkpoints RUN``: convert the older, pickled checkpoints of a trusted run folder."""
    parser = argparse.ArgumentParser(
        prog=CONVERT,
        description="Convert the pickled checkpoint files of an older ris-uav train run, which --resume refuses, "
        "into the safe files it reads. This unpickles them: only for a run folder you trust.",
    )
    parser.add_argument("run", type=Path, help="the run folder (--out of ris-uav train)")
    args = parser.parse_args(argv)
    try:
        written = convert(args.run)
    except ValueError as exc:
        print(f"{CONVERT}: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {len(written)} files; continue with ris-uav train --resume --out {args.run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
