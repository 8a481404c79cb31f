"""The PettingZoo ``ParallelEnv`` of several UAVs sharing one RIS (``ris_uav_env.multi_uav``).

The one module of the package that imports PettingZoo (the ``pettingzoo`` extra: ``pip install
"ris-uav-env[pettingzoo]"``); make it with ``parallel_env(**kwargs)``, whose keyword arguments are
``RisUavMultiUav-v0``'s. Its step is ``multi_uav.MultiUavFlight``'s, the single-agent env's.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from ris_uav_env.flight import clip_action
from ris_uav_env.multi_uav import (
    MultiUavFlight,
    MultiUavObservation,
    action_size,
    build,
    decode,
    slot_info,
    start,
)


class MultiUavParallelEnv(ParallelEnv[str, NDArray[np.float32], NDArray[np.float32]]):
    """K UAVs as K agents ``uav_0`` .. ``uav_{K-1}``, acting together in every slot.

    ## Action Space (each agent)
    ``Box(-1, 1, (3 + U,), float32)``: the UAV's move (x, y) in units of D, one score per user
    (the argmax is served, the lowest index on a tie) and its bid for the RIS: the RIS is aligned
    by eq. (12) to the link of the highest bidder (the lowest index on a tie). A bid rather than
    one designated agent, so that the agents are alike and any of them can claim the RIS. A
    finite action outside the Box is clipped to it (``info["clipped"]``); the moves are then
    projected as ``RisUavMultiUav-v0``'s (constraint 1 per UAV, then the separation d_min).

    ## Observation Space (each agent)
    ``MultiUavObservation.agent_space``: its own position, slack and aligned rates, the time
    left, the other UAVs' positions, the users and the rates they have received.
    ``state()`` is the single-agent env's observation (``state_space``).

    ## Rewards
    One team reward for every agent: f(S[n]) - f(S[n-1]) of the objective (max-min by default),
    so every agent's return is the objective f(Rbar), bps/Hz.

    ## Episode End
    Every agent is terminated after slot N (and leaves ``agents``); the last infos carry the
    flight's ``trajectory``, ``schedule``, ``ris_links``, ``user_rates`` and ``objective``.

    ``reset(options=...)``: this env takes no reset options yet, and ignores the mapping it is
    given (``pettingzoo.test.parallel_api_test`` passes one to every env).
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "ris_uav_multi_uav_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: the multi-UAV env does not render yet")
        self.render_mode = render_mode
        self.fleet, self.objective = build(**kwargs)
        self.observer = MultiUavObservation(self.fleet)
        K, U = self.fleet.K, self.fleet.U
        self.possible_agents = [f"uav_{k}" for k in range(K)]
        self.agents: list[str] = []
        # One space object per agent, so that seeding one agent's space leaves the others' alone.
        space = self.observer.agent_space
        self.observation_spaces = {a: spaces.Box(space.low, space.high, dtype=np.float32) for a in self.possible_agents}
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, shape=(action_size(U),), dtype=np.float32) for a in self.possible_agents
        }
        self.state_space = self.observer.global_space
        self._rng: np.random.Generator | None = None
        self.flight: MultiUavFlight | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """A new flight, its links drawn from the env's generator (seeded by ``seed``)."""
        if seed is not None or self._rng is None:
            self._rng, _ = seeding.np_random(seed)
        self.agents = list(self.possible_agents)
        self.flight = start(self.fleet, self.objective, self._rng)
        obs = dict(zip(self.agents, self.observer.agent_obs(self.flight), strict=True))
        return obs, {a: {"slot": 1} for a in self.agents}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        """Slot n with every live agent's action: ``ValueError`` (one line, naming the agent) for a
        missing or unknown agent, or an action that is not finite numbers of shape (3 + U,)."""
        flight = self.flight
        if flight is None or not self.agents:
            raise RuntimeError("call reset() before step() (and after the last slot)")
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict of agent -> action, got {type(actions).__name__}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: no action for {', '.join(missing)}; every agent acts in every slot")
        unknown = [str(a) for a in actions if a not in self.agents]
        if unknown:
            raise ValueError(
                f"actions: {', '.join(unknown)} is not a live agent; the agents are {', '.join(self.agents)}"
            )
        size = action_size(self.fleet.U)
        rows, clipped = [], []
        for agent in self.agents:
            try:
                row, hit = clip_action(actions[agent], size=size)
            except ValueError as exc:
                raise ValueError(f"actions[{agent!r}]: {exc}") from None
            rows.append(row)
            clipped.append(bool(hit))
        a = np.stack(rows)
        result = flight.step(*decode(a, self.fleet.U))
        info = slot_info(result)
        done = flight.done
        if done:
            info.update(flight.summary())
        agents = self.agents
        infos = {agent: {**info, "clipped": clipped[k]} for k, agent in enumerate(agents)}
        obs = dict(zip(agents, self.observer.agent_obs(flight), strict=True))
        rewards = dict.fromkeys(agents, result.reward)
        terminations = dict.fromkeys(agents, done)
        truncations = dict.fromkeys(agents, False)
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def state(self) -> NDArray[np.float32]:
        """The global observation (``RisUavMultiUav-v0``'s)."""
        if self.flight is None:
            raise RuntimeError("call reset() before state()")
        return self.observer.global_obs(self.flight)

    def render(self) -> None:
        """Nothing: the env does not render yet (``render_mode`` must be None)."""

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> MultiUavParallelEnv:
    """The PettingZoo ``ParallelEnv`` of several UAVs, made with ``RisUavMultiUav-v0``'s keyword
    arguments (PettingZoo's ``parallel_env()`` factory convention)."""
    return MultiUavParallelEnv(**kwargs)
