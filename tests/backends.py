"""The options and states that put the functional backend on a NumPy env's flight: its draws
installed as reset options, and its position, slot and running sums forced into a state (shared
by ``test_functional`` and ``test_conformance``)."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from ris_uav_env.channel import _cn, draw_channel
from ris_uav_env.functional import EnvState
from ris_uav_env.mobility import draw_paths
from ris_uav_env.phases import (
    EstimatedCsiPhases,
    EstimatedDiscretePhases,
    PracticalPhases,
    RandomPhases,
    draw_estimation_error,
)


def install(env: Any, seed: int) -> dict[str, Any]:
    """The functional reset options that reproduce the NumPy env's flight of ``reset(seed=seed)``."""
    ne = env.unwrapped
    options: dict[str, Any] = {}
    if ne.users is None:
        options["channel"] = {"h_tilde": np.asarray(ne.channel.h_tilde), "h_rg": ne.channel.h_rg}
    else:
        channels = ne.channels
        options["channel"] = {
            "h_tilde": np.array([c.h_tilde for c in channels]),
            "h_rg": np.stack([c.h_rg for c in channels]),
        }
    if ne.sampler.varying:
        sc = ne.scenario
        options["scenario"] = {"T": sc.T, "w_G": np.asarray(sc.w_G), "w_R": np.asarray(sc.w_R), "z_R": sc.z_R}
        if ne.users is not None:
            options["scenario"]["users"] = np.asarray(ne.users)  # a layout drawn per flight
    model = ne.phase_model
    if isinstance(model, RandomPhases):
        # One phase vector for the flight, shared by every user.
        options["theta"] = np.asarray(ne.theta if ne.users is None else ne.theta[0])
    if isinstance(model, EstimatedDiscretePhases) or (isinstance(model, PracticalPhases) and model.needs_state):
        # The flight's estimate (each user's): the state of ``EstimatedCsiPhases``.
        options["csi_errors"] = np.asarray(ne.theta) if ne.users is None else np.stack(ne.theta)
    if isinstance(model, EstimatedCsiPhases):
        if ne.users is not None:
            # One estimate per user, drawn after the layout and channels (``multiuser.start_user_flight``).
            rng = np.random.default_rng(seed)
            scenarios = ne.sampler.layout(rng).scenarios
            for sc in scenarios:
                draw_channel(sc, rng)
            slots = ne.scenario.N if model.slotwise else None
            errors = [draw_estimation_error(sc, model.csi_error, rng, slots=slots) for sc in scenarios]
            options["csi_errors"] = np.stack(errors)
        elif not model.slotwise:
            options["csi_errors"] = np.asarray(ne.theta)
        else:
            # The per-slot errors, drawn again from the env's stream (``start_flight``'s order).
            rng = np.random.default_rng(seed)
            ne.sampler.sample(rng)
            draw_channel(ne.scenario, rng)
            errors = draw_estimation_error(ne.scenario, model.csi_error, rng, slots=ne.scenario.N)
            options["csi_errors"] = np.pad(errors, ((0, ne.sampler.N_max - ne.scenario.N), (0, 0)))
    if ne.motion.active:
        # The users' path (N, U, 2) and the fading's innovations, drawn after everything else
        # (``mobility.MovingUsers.start``), padded to N_max slots.
        rng = np.random.default_rng(seed)
        if ne.users is None:
            ne.sampler.sample(rng)
            draw_channel(ne.scenario, rng)
            starts = np.array([ne.scenario.w_G])
        else:
            for sc in ne.sampler.scenarios:
                draw_channel(sc, rng)
            starts = np.asarray(ne.users)
        N, N_max, M = ne.scenario.N, ne.sampler.N_max, ne.scenario.M
        path = draw_paths(ne.motion, starts, N, ne.scenario.delta_t, rng)
        np.testing.assert_array_equal(path.reshape(ne.user_path.shape), ne.user_path)
        options["user_path"] = np.pad(path, ((0, N_max - N), (0, 0), (0, 0)), mode="edge")
        if ne.motion.fading_corr < 1.0:
            U = len(starts)
            pad = N_max - N
            options["fading"] = {
                "h_tilde": np.pad(_cn(rng, (N - 1, U)), ((0, pad), (0, 0))),
                "h_nlos": np.pad(_cn(rng, (N - 1, U, M)), ((0, pad), (0, 0), (0, 0))),
            }
    return options


def forced(state: EnvState, ne: Any, dtype: Any) -> EnvState:
    """``state`` with the NumPy single env's position, slot and running sums."""
    dx, dy = (0.0, 0.0) if ne._prev is None else ne._prev
    S = np.zeros(ne.U) if ne._S is None else np.asarray(ne._S)
    return state._replace(
        x=jnp.asarray(ne._x, dtype),
        y=jnp.asarray(ne._y, dtype),
        n=jnp.asarray(ne._n, jnp.int32),
        dx=jnp.asarray(dx, dtype),
        dy=jnp.asarray(dy, dtype),
        E=jnp.asarray(ne._E, dtype),
        total_rate=jnp.asarray(ne._return, dtype),
        S=jnp.asarray(S, dtype),
    )
