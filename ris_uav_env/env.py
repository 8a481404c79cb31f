"""``RisUav-v0``: the paper's RIS-assisted UAV downlink as a Gymnasium environment."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ris_uav_env import observation as obs_lib
from ris_uav_env.channel import (
    PHASE_MODES,
    Channel,
    PhaseMode,
    average_rate,
    distances,
    draw_channel,
    draw_random_phases,
    gains,
    rate,
    slot_snr,
    snr_aligned,
)
from ris_uav_env.motion import move
from ris_uav_env.scenario import Scenario, check_field_names

RESET_OPTIONS = ("channel", "theta")


def check_phase_mode(phase_mode: str) -> None:
    """Raise ``ValueError`` unless ``phase_mode`` is one of ``PHASE_MODES``."""
    if phase_mode not in PHASE_MODES:
        raise ValueError(f"phase_mode = {phase_mode!r}: expected one of {', '.join(PHASE_MODES)}")


def make_scenario(scenario: Scenario | None, overrides: dict[str, Any]) -> Scenario:
    """``scenario`` (default: the paper's) with ``overrides`` applied to its fields."""
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a ris_uav_env.Scenario, got {type(scenario).__name__}")
    check_field_names(overrides)
    base = scenario if scenario is not None else Scenario()
    return base.replace(**overrides) if overrides else base


def channel_from_option(scenario: Scenario, value: Any) -> Channel:
    """A ``Channel`` from ``reset(options={"channel": ...})``: a Channel or a mapping."""
    if isinstance(value, Channel):
        channel = value
    elif isinstance(value, dict) and set(value) == {"h_tilde", "h_rg"}:
        channel = Channel(h_tilde=value["h_tilde"], h_rg=value["h_rg"])
    else:
        raise ValueError('options["channel"] must be a Channel or a dict with exactly the keys "h_tilde" and "h_rg"')
    channel.check(scenario)
    return channel


def theta_from_option(scenario: Scenario, value: Any) -> NDArray[np.float64]:
    """The random-mode phase vector from ``reset(options={"theta": ...})``, rad."""
    theta = np.array(value, dtype=float)
    if theta.shape != (scenario.M,) or not np.all(np.isfinite(theta)):
        raise ValueError(f'options["theta"] must be a finite vector of shape ({scenario.M},), got shape {theta.shape}')
    return theta


def check_reset_options(
    options: dict[str, Any] | None, phase_mode: str, known: tuple[str, ...] = RESET_OPTIONS
) -> dict[str, Any]:
    """The reset options as a dict; unknown keys, or ``theta`` outside random mode, raise."""
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"unknown reset option(s): {', '.join(unknown)}; known: {', '.join(known)}")
    if "theta" in options and phase_mode != "random":
        raise ValueError(f'options["theta"] applies only with phase_mode="random", not {phase_mode!r}')
    return options


def action_components(action: Any) -> tuple[float, float]:
    """The two components of one action as floats, checked as ``check_action`` does."""
    if type(action) is np.ndarray and action.shape == (2,):
        a_x = float(action[0])
        a_y = float(action[1])
        # A NaN fails both comparisons, so this also screens non-finite values.
        if -1.0 <= a_x <= 1.0 and -1.0 <= a_y <= 1.0:
            return a_x, a_y
    a = check_action(action)
    return float(a[0]), float(a[1])


def check_action(action: Any, batch_shape: tuple[int, ...] = ()) -> NDArray[np.float64]:
    """``action`` as float64 of shape ``batch_shape + (2,)``; NaN/inf, a wrong shape or a
    value outside ``[-1, 1]`` raise ``ValueError``."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action must be numeric with shape {(*batch_shape, 2)}, got {action!r}") from exc
    if a.shape != (*batch_shape, 2):
        raise ValueError(f"action must have shape {(*batch_shape, 2)}, got {a.shape}")
    # One pass in the common case: NaN fails ``<=`` as well as values outside [-1, 1].
    if not np.all(np.abs(a) <= 1.0):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        raise ValueError(f"action {action!r} lies outside the action space Box(-1, 1, (2,))")
    return a


class RisUavEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """
    ## Description
    A rotary-wing UAV at altitude ``z_U`` flies from ``q0`` to ``qF`` in ``N = T / delta_t``
    slots and serves one ground user at ``w_G``. A RIS of ``M`` elements at ``w_R``,
    height ``z_R``, reflects its signal (Li, Duo, Yuan, Liang, Di Renzo, IEEE WCL 2020).
    The agent steers the UAV one slot at a time; the RIS phases are set inside ``step`` in
    closed form (eq. 12). The links are U-G Rayleigh (eq. 2), U-R LoS through the ULA
    response (eq. 3) and R-G Rician (eq. 4). The channel is drawn once per flight.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the move of the next slot, in units of ``D = v_max delta_t``.

    | Num | Action         | Min | Max | Unit |
    |-----|----------------|-----|-----|------|
    | 0   | x-move / D     | -1  | 1   | -    |
    | 1   | y-move / D     | -1  | 1   | -    |

    The UAV moves ``D * a``. A vector with ``|a| > 1`` (a corner of the Box) is scaled back
    to the unit disk. When the commanded point would leave ``qF`` unreachable in the slots
    left, it is replaced by its Euclidean projection onto the points that keep ``qF``
    reachable (``disk(q[n], D) ∩ disk(qF, (N - n) D)``), so every flown trajectory meets
    constraint (1), ``|q[N] - qF| <= D`` included; ``info["projected"]`` says when.
    An action outside the Box, NaN/inf or of the wrong shape raises ``ValueError``.

    ## Observation Space
    ``Box(6,)`` float32. ``L = |qF - q0| / 2`` (500 m), ``c = (q0 + qF) / 2``, ``k`` = slots
    left including the current one (``N`` at reset, 1 in slot N, 0 in the terminal observation).

    | Num | Observation                                   | Min      | Max    | Unit |
    |-----|-----------------------------------------------|----------|--------|------|
    | 0   | (x[n] - c_x) / L                              | -(ND/2+D)/L | (ND/2+D)/L | - |
    | 1   | (y[n] - c_y) / L                              | -(ND/2+D)/L | (ND/2+D)/L | - |
    | 2   | k / N, time left                              | 0        | 1      | -    |
    | 3   | (k D - \\|q[n] - qF\\|) / L, slack to qF        | -2D/L    | ND/L   | -    |
    | 4   | c_A / (1 + c_A), c_A = \\|h_tilde\\| = A / sqrt(rho) | 0   | 1      | -    |
    | 5   | c_B / (1 + c_B), c_B = mean_i \\|h_RG,i\\| / sqrt(rho d_RG^-alpha) | 0 | 1 | - |

    With the optimal phases the rate depends on the channel only through A and B of
    eq. (13), which entries 4-5 fix; so the observation is Markov and the best action is
    a function of it. (The "random"/"zero" benchmark modes depend on the full phase
    vector, which the observation does not carry.)

    ## Rewards
    Step n returns the rate of slot n at q[n], ``R_UG[n] = log2(1 + gamma_UG[n])`` in bps/Hz
    (eqs. 5-7); the action then sets q[n+1]. An episode has exactly N steps, so
    ``return / N`` is R-bar of eq. (8). The reward is not shaped.

    ## Starting State
    ``q[1] = q0``. The channel (``h_tilde``, the NLoS part of ``h_RG``) is drawn from
    ``self.np_random`` at every reset, or installed with ``options={"channel": ...}``.

    ## Episode End
    ``terminated=True`` after step N (slot N served): time is part of the state and there is
    no reward after T. ``truncated`` is always False; no ``TimeLimit`` is registered.
    Stepping again before ``reset`` raises ``RuntimeError``.

    ## Arguments
    ``gym.make("RisUav-v0", phase_mode="optimal", render_mode=None, scenario=None, **fields)``

    * ``phase_mode``: "optimal" (eq. 12, default), "random" (i.i.d. uniform phases drawn
      once per flight: the NPB benchmarks) or "zero".
    * ``scenario``: a ``ris_uav_env.Scenario``; keyword ``fields`` override its fields,
      e.g. ``T=100``.
    * ``render_mode``: "rgb_array" (a top view), or "human" through Gymnasium's wrapper.

    Reset options: ``{"channel": Channel | {"h_tilde": complex, "h_rg": (M,) complex}}``
    and, in random mode, ``{"theta": (M,) phases in rad}``.

    ``info`` of every step: ``rate`` (bps/Hz), ``snr`` (linear), ``d_UG``, ``d_UR`` (m),
    ``slot`` (n), ``projected``; the last step adds ``trajectory`` (N, 2) in m and
    ``average_rate`` (bps/Hz).

    >>> import gymnasium as gym, ris_uav_env
    >>> env = gym.make("RisUav-v0", T=100)
    >>> obs, info = env.reset(seed=0)
    >>> env.observation_space.shape, env.unwrapped.scenario.N
    ((6,), 100)

    ## Version History
    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}
    reset_options: ClassVar[tuple[str, ...]] = RESET_OPTIONS

    def __init__(
        self,
        phase_mode: PhaseMode = "optimal",
        render_mode: str | None = None,
        scenario: Scenario | None = None,
        **fields: Any,
    ) -> None:
        check_phase_mode(phase_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: expected None or one of {self.metadata['render_modes']}")
        self.scenario = make_scenario(scenario, fields)
        self.phase_mode = phase_mode
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = obs_lib.observation_space(self.scenario)
        self._observer = obs_lib.ObservationModel(self.scenario)
        self.channel: Channel | None = None
        self.theta: NDArray[np.float64] | None = None
        self._n = 0
        self._path: list[tuple[float, float]] = []
        self._last_rate: float | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = check_reset_options(options, self.phase_mode, self.reset_options)
        self._next_instance(options)
        sc = self.scenario
        # Same draw order as channel.draw_flight: the channel, then the random phases.
        if "channel" in options:
            self.channel = channel_from_option(sc, options["channel"])
        else:
            self.channel = draw_channel(sc, self.np_random)
        if self.phase_mode == "random":
            self.theta = (
                theta_from_option(sc, options["theta"])
                if "theta" in options
                else draw_random_phases(sc.M, self.np_random)
            )
        else:
            self.theta = None
        self._A, self._B = gains(sc, self.channel)
        self._h_abs, self._g_mean = obs_lib.channel_observation(sc, self.channel)
        self._n = 1
        self._x, self._y = sc.q_0
        self._path = [sc.q_0]
        self._last_rate = None
        return self._obs(sc.N), {"slot": 1}

    def _next_instance(self, options: dict[str, Any]) -> None:
        """Hook for variants that draw a new scenario at each reset; the paper's is fixed."""

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        n = self._n
        sc = self.scenario
        if n == 0:
            raise RuntimeError("call reset() before step()")
        if n > sc.N:
            raise RuntimeError(f"the flight is over (all N = {sc.N} slots served): call reset()")
        a_x, a_y = action_components(action)
        x, y = self._x, self._y
        d_UG, d_UR = distances(sc, x, y)
        snr = self._snr(x, y, d_UG, d_UR)
        reward = float(rate(snr))
        info: dict[str, Any] = {"rate": reward, "snr": snr, "d_UG": d_UG, "d_UR": d_UR, "slot": n}
        terminated = n == sc.N
        if terminated:
            info["projected"] = False
            trajectory = np.array(self._path)
            info["trajectory"] = trajectory
            info["average_rate"] = average_rate(sc, self.channel, trajectory, self.phase_mode, self.theta)
        else:
            x_F, y_F = sc.q_F
            self._x, self._y, info["projected"] = move(x, y, a_x, a_y, sc.D, x_F, y_F, (sc.N - n) * sc.D)
            self._path.append((self._x, self._y))
        self._n = n + 1
        self._last_rate = reward
        return self._obs(sc.N - n), reward, terminated, False, info

    def _snr(self, x: float, y: float, d_UG: float, d_UR: float) -> float:
        """SNR of the slot at (x, y); closed form (eq. 13) with the optimal phases."""
        if self.phase_mode == "optimal":
            return snr_aligned(self.scenario, self._A, self._B, d_UG, d_UR)
        return float(slot_snr(self.scenario, self.channel, x, y, self.phase_mode, self.theta))

    def _obs(self, k: int) -> NDArray[np.float32]:
        return np.array(self._observer.features(self._x, self._y, k, self._h_abs, self._g_mean), dtype=np.float32)

    @property
    def trajectory(self) -> NDArray[np.float64]:
        """Positions q[1..n] flown so far, (n, 2) in m."""
        return np.array(self._path)

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array"')
            return None
        if self._n == 0:
            raise RuntimeError("call reset() before render()")
        from ris_uav_env.rendering import top_view

        return top_view(self.scenario, self.trajectory, self._last_rate, min(self._n, self.scenario.N))
