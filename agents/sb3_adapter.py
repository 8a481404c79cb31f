"""Stable-Baselines3 ``VecEnv`` over the native ``RisUavVectorEnv``: one NumPy step for all sub-envs.

SB3 does not accept a ``gymnasium.vector.VectorEnv``. This adapter gives SB3 what its
``DummyVecEnv`` of ``RisUavEnv`` gives, transition for transition: the vector env runs in
SAME_STEP autoreset, so a finished flight's last observation goes into
``infos[i]["terminal_observation"]`` and the returned observation is the next flight's
first. ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated``, always
False here (flights end by termination). Importing this module needs stable-baselines3;
``import ris_uav_env`` does not.

>>> from agents.sb3_adapter import make_sb3_vec_env
>>> venv = make_sb3_vec_env(num_envs=8, seed=0, T=100)
>>> venv.reset().shape
(8, 6)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from ris_uav_env.vector import RisUavVectorEnv

try:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn
except ImportError as exc:
    raise ImportError('agents.sb3_adapter needs stable-baselines3: pip install "ris-uav-env[agents]"') from exc


def _split_info(info: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """Per-sub-env dicts from a vector info (arrays plus ``_key`` masks), with Python scalars
    where the single env's info has them."""
    keys: list[str] = []
    columns: list[list[Any]] = []
    partial: list[tuple[str, list[Any], list[int]]] = []
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        entries = value.tolist() if isinstance(value, np.ndarray) and value.ndim == 1 else list(value)
        mask = info.get(f"_{key}")
        if mask is None or mask.all():
            keys.append(key)
            columns.append(entries)
        else:
            partial.append((key, entries, np.flatnonzero(mask).tolist()))
    infos: list[dict[str, Any]] = (
        [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
        if keys
        else [{} for _ in range(num_envs)]
    )
    for key, entries, indices in partial:
        for i in indices:
            infos[i][key] = entries[i]
    return infos


class RisUavSB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` whose K sub-envs are the K flights of one ``RisUavVectorEnv``.

    ``env`` must use ``AutoresetMode.SAME_STEP`` (SB3's convention). Seeds set with
    ``seed(s)`` reach sub-env i as ``s + i`` at the next ``reset()``, as with
    ``DummyVecEnv``; ``set_options`` passes per-sub-env ``channel``/``theta`` options.
    The sub-envs share their attributes, so ``get_attr`` returns the vector env's
    attribute once per index and ``set_attr``/``env_method`` act on all sub-envs at once.
    """

    def __init__(self, env: RisUavVectorEnv) -> None:
        if not isinstance(env, RisUavVectorEnv):
            raise ValueError(f"env must be a RisUavVectorEnv, got {type(env).__name__}")
        if env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"env.autoreset_mode = {env.autoreset_mode}: the SB3 adapter needs AutoresetMode.SAME_STEP "
                "(the terminal observation goes into the info)"
            )
        self.venv = env
        self._actions: NDArray[Any] | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    def reset(self) -> VecEnvObs:
        """Reset every sub-env with the seeds and options queued by ``seed()`` and
        ``set_options()``, which apply to this reset only: they are dropped whether it
        succeeds or raises (the vector env validates them before changing anything), so a
        refused seed or option leaves the adapter and its flights as they were."""
        try:
            obs, info = self.venv.reset(seed=self._reset_seed(), options=self._reset_options_dict())
        finally:
            self._reset_seeds()
            self._reset_options()
        self.reset_infos = _split_info(info, self.num_envs)
        return obs

    def _reset_seed(self) -> int | list[int | None] | None:
        """The vector env's seed argument for the seeds queued by ``seed()``."""
        seeds = self._seeds
        if all(s is None for s in seeds):
            return None
        first = seeds[0]
        if first is not None and all(s == first + i for i, s in enumerate(seeds)):
            return first
        return list(seeds)

    def _reset_options_dict(self) -> dict[str, Any] | None:
        """Per-sub-env options as the vector env takes them: each key a list of K entries."""
        keys = sorted({key for options in self._options for key in options})
        if not keys:
            return None
        return {key: [options.get(key) for options in self._options] for key in keys}

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        if not dones.any():
            infos = _split_info(info, self.num_envs)
        else:
            # SAME_STEP: the finished flights' step info and last observation sit under final_*.
            infos = _split_info(info["final_info"], self.num_envs)
            reset_infos = _split_info(info, self.num_envs)
            for i in np.flatnonzero(dones).tolist():
                infos[i]["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = reset_infos[i]
        time_limit = (truncated & ~terminated).tolist()
        for i, entry in enumerate(infos):
            entry["TimeLimit.truncated"] = time_limit[i]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        chosen = list(self._get_indices(indices))
        for i in chosen:
            if not 0 <= i < self.num_envs:
                raise ValueError(f"sub-env index {i} outside 0..{self.num_envs - 1}")
        return chosen

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def _check_all(self, indices: VecEnvIndices, what: str) -> None:
        if sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"{what} acts on all sub-envs of the vector env at once; pass indices=None")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._check_all(indices, "set_attr")
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        self._check_all(indices, "env_method")
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in range(self.num_envs)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        frames = self.venv.render()
        return [None for _ in range(self.num_envs)] if frames is None else list(frames)


def make_sb3_vec_env(num_envs: int = 1, seed: int | None = None, monitor: bool = True, **env_kwargs: Any) -> VecEnv:
    """``RisUavSB3VecEnv`` over ``RisUavVectorEnv(num_envs, autoreset_mode=SAME_STEP, **env_kwargs)``.

    ``seed`` seeds sub-env i with ``seed + i`` at the first ``reset()`` (as
    ``make_vec_env(..., seed=seed)`` does). ``monitor`` wraps it in SB3's ``VecMonitor``,
    which adds the ``info["episode"]`` statistics that SB3 logs (``Monitor`` does that
    per env in the ``make_vec_env`` route).
    """
    env = RisUavVectorEnv(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
    venv: VecEnv = RisUavSB3VecEnv(env)
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv) if monitor else venv
