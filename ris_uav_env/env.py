"""The single-flight Gymnasium shell over a ``Variant``, for every registered id.

The shell holds one flight's state (its scenario, channels, phase states, position, slot,
path and what each user has received) and, for every step, asks the variant's action model
for the move and the served user, calls ``flight.transition`` on that user's link (its
scenario and the phase model's SNR function) and turns the rate into the reward with the
objective (``objectives.receive``). The variant (``variants.py``) says how an instance is
drawn and observed; ``RisUav-v0`` serves one user, ``RisUavMultiUser-v0`` several by TDMA.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ris_uav_env.channel import Channel
from ris_uav_env.energy import flown_energy
from ris_uav_env.flight import check_options, transition
from ris_uav_env.mobility import MovingUsers, check_motion, check_path, split_motion
from ris_uav_env.objectives import Objective, receive
from ris_uav_env.parts import acceleration, fixed_links, population
from ris_uav_env.phases import PhaseModel
from ris_uav_env.rendering import top_view
from ris_uav_env.scenario import Scenario
from ris_uav_env.variants import Variant, get_variant


def check_render_mode(render_mode: str | None, modes: list[str]) -> None:
    """Raise ``ValueError`` unless ``render_mode`` is None or one of ``modes``."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode = {render_mode!r}: expected None or one of {modes}")


def render_ready(render_mode: str | None, started: bool) -> bool:
    """Whether ``render()`` draws a frame: False (with Gymnasium's warning) without a
    render_mode; ``RuntimeError`` before the first reset."""
    if render_mode is None:
        gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array"')
        return False
    if not started:
        raise RuntimeError("call reset() before render()")
    return True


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

    A finite action outside the Box is first clipped to it, component-wise: Gymnasium's
    convention for Box actions (the effect of the action at the bound), which SB3, CleanRL's
    ``ClipAction`` and RLlib's unclipped Gaussian samples all rely on; ``info["clipped"]``
    says when. The UAV then moves ``D * a``. A vector with ``|a| > 1`` (a corner of the
    Box) is scaled back to the unit disk. When the commanded point would leave ``qF`` unreachable in the slots
    left, it is replaced by its Euclidean projection onto the points that keep ``qF``
    reachable (``disk(q[n], D) ∩ disk(qF, (N - n) D)``), so every flown trajectory meets
    constraint (1), ``|q[N] - qF| <= D`` included; ``info["projected"]`` says when.
    With ``a_max`` (m/s^2) the feasible set also bounds the change of velocity,
    ``|v[n] - v[n-1]| <= a_max delta_t`` (the first move is free; the last, to qF, counts):
    ``motion.bounded_move``, whose reach keeps qF reachable under the bound (``motion.reach_disks``);
    where no point keeps both (a start qF cannot be reached from under the bound), the bound
    yields and ``info["accel_violated"]`` says so.
    NaN/inf, a complex or non-numeric value or a wrong shape raises ``ValueError``.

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

    With ``a_max`` set (``objective="energy_efficiency"`` sets 5 m/s^2) the observation has two
    more entries, 6 and 7: the current velocity v[n-1] = (q[n] - q[n-1]) / delta_t over v_max
    (x, y; 0 in slot 1), in [-1, 1], since the next move is bounded about it.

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

    * ``phase_mode``: a name in ``ris_uav_env.phases.PHASE_MODELS``: "optimal" (eq. 12,
      default), "random" (i.i.d. uniform phases drawn once per flight: the NPB benchmarks)
      or "zero"; or a ``PhaseModel``. An unknown name raises ``ValueError``.
    * ``phase_bits`` (None: continuous, default; an int b in 1..8: a b-bit RIS; see
      ``phases.MAX_PHASE_BITS`` for the cap), ``phase_rule``
      ("optimal", the exact discrete maximiser, default; or "nearest", eq. 12 rounded),
      ``csi_error`` (NMSE eps >= 0 of the channel estimate; 0 default) and ``csi_refresh``
      ("flight", default: one estimate per flight; "slot": a fresh estimate every slot, only
      with ``csi_error``):
      refine ``phase_mode="optimal"`` through
      ``ris_uav_env.phases.make_phase_model``. Under imperfect CSI the observation's channel
      entries are those of the estimate and the reward is the true channel's rate; with
      ``phase_bits`` too, the b-bit RIS is set on the flight's estimate
      (``phases.EstimatedDiscretePhases``; not with ``csi_refresh="slot"``).
    * ``phase_mode="practical"`` with ``beta_min`` (the least amplitude in [0, 1], default 0.2; 1 is
      the ideal RIS), ``beta_phi`` (rad, default 0.43 pi) and ``beta_alpha`` (default 1.6), any of
      which also selects it: a practical RIS whose amplitude depends on its phase,
      beta(theta) = (1 - beta_min) ((sin(theta - beta_phi) + 1) / 2)^beta_alpha + beta_min
      (Abeywickrama, Zhang, Yuen 2020; ``phases.PracticalPhases``), its per-slot phases the served
      rate's maximiser under beta; with ``phase_bits`` a b-bit practical RIS, with ``csi_error``
      phases set on the estimate. NumPy only: the functional backend refuses it in one line.
    * ``variant``: the ``ris_uav_env.variants.Variant`` (or its name) the env is a shell over;
      registered ids set it. Its sampler's keyword arguments are accepted too; any other
      keyword must be a ``Scenario`` field the variant does not set itself (``ValueError``
      names it). Every registered id runs on this class (``RisUavMultiUser-v0`` too: its
      docs page tables its action, observation and reward).
    * ``objective``: a name in ``ris_uav_env.objectives.OBJECTIVES`` (or one) replacing the
      variant's: "rate" (default here: the reward is the slot's rate), "maxmin" or "sum"
      (the reward is the change of min_k or sum_k S_k[n], the return telescopes to it), or
      "energy_efficiency" (one user: the reward is the change of EE[n] = sum R delta_t /
      sum E in bit/Hz/J, the return telescopes to the flight's EE; a_max = 5 m/s^2 unless given).
    * ``user_speed`` (m/s, default 0: the paper's fixed user), ``user_motion`` ("gauss_markov"
      with ``motion_memory`` a, default 0.9 per slot; or "random_waypoint"), ``user_region``
      (((x_lo, x_hi), (y_lo, y_hi)) m, default the user ranges of ``RisUavRandom-v0``) and
      ``fading_corr`` (per-slot AR(1) correlation of h_tilde and the R-G NLoS vector, default
      1: frozen): users that move, ``ris_uav_env.mobility`` (optimal phases only). The geometry
      follows each user every slot; with ``user_speed > 0`` the observation gains 4 entries per
      user (position, velocity; ``mobility.with_users``), ``info["user_position"]`` is the served
      slot's user position(s) and ``env.unwrapped.user_path`` the flight's path (N, 2) (or
      (N, U, 2)); the reset option ``{"user_path": ...}`` installs one.
    * ``scenario``: a ``ris_uav_env.Scenario``; keyword ``fields`` override its fields,
      e.g. ``T=100``.
    * ``render_mode``: "rgb_array" (a top view), or "human" through Gymnasium's wrapper.

    Reset options: ``{"channel": Channel | {"h_tilde": complex, "h_rg": (M,) complex}}``
    and, in random mode, ``{"theta": (M,) real phases in rad}``. An installed channel must
    keep the SNR finite (``channel.check_channel_snr``); a bad option, or a key that is not
    one of these strings, raises ``ValueError`` before anything changes.

    ``info`` of every step: ``rate`` (bps/Hz), ``snr`` (linear), ``d_UG``, ``d_UR`` (m),
    ``slot`` (n), ``projected``, ``clipped``, ``energy`` (J: E[n] = P(V[n]) delta_t of the
    rotary-wing model, eq. (12) of Zeng et al. 2019, V[n] = |q[n+1] - q[n]| / delta_t with
    q[N+1] = qF; ``energy.RotaryWing.scalar_power``) and, with ``a_max``, ``accel_violated``; the last step
    adds ``trajectory`` (N, 2) in m, ``energy_total`` (J) and ``average_rate`` (bps/Hz, R-bar of
    eq. 8, whatever the objective).

    >>> import gymnasium as gym, ris_uav_env
    >>> env = gym.make("RisUav-v0", T=100)
    >>> obs, info = env.reset(seed=0)
    >>> env.observation_space.shape, env.unwrapped.scenario.N
    ((6,), 100)

    ## Version History
    * v0: initial release. Out-of-bound finite actions are clipped to the Box (they raised
      before); ``info["clipped"]`` added.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        phase_mode: str | PhaseModel | None = None,
        render_mode: str | None = None,
        scenario: Scenario | None = None,
        variant: str | Variant = "paper",
        objective: str | Objective | None = None,
        **kwargs: Any,
    ) -> None:
        self.variant = get_variant(variant)
        self.motion, kwargs = split_motion(kwargs)
        parts = self.variant.build(scenario, kwargs, phase_mode, objective)
        self.sampler, self.action_model, self.phase_model, self.objective, self._observer = parts
        check_motion(self.motion, self.sampler, self.phase_model)
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.phase_mode = self.phase_model.name
        self._population = population(self.sampler, self.phase_model, self._observer, self.objective)
        self.users = self.sampler.users
        """The (U, 2) user positions in m of a multi-user setting (the current flight's where
        they are drawn); None: the one user w_G."""
        self.U = self.sampler.U or 1
        self.user_scenarios: tuple[Scenario, ...] | None = getattr(self.sampler, "scenarios", None)
        """The single-user scenario of each user of the current flight (w_G = users[k])."""
        self._decode = self.action_model.decoder(self.U)
        self.base_scenario = self.sampler.base
        self.scenario = self.base_scenario
        self.reset_options = (*self._population.reset_options, "user_path")
        self.render_mode = render_mode
        self.action_space = self.action_model.space(self.U)
        self._accel = acceleration(self.base_scenario.a_max)
        self._users = MovingUsers(
            self.motion, self._observer, self.base_scenario, 1, self.sampler.N_max, self.U, floats=True
        )
        # The observation: the model's entries, then the velocity's and the users' (their parts').
        self.observation_space = self._users.space(self._accel.space(self._observer.space))
        self._serve: Any = None
        self._prev: tuple[float, float] | None = None
        self._E = 0.0
        self._power = self.base_scenario.rotary_wing.scalar_power
        self._delta_t = self.base_scenario.delta_t
        self.channel: Channel | None = None
        self.channels: tuple[Channel, ...] | None = None
        self.theta: Any = None
        self._n = 0
        self._path: list[tuple[float, float]] = []
        self._last_rate: float | None = None
        self._return = 0.0
        self._S: list[float] | None = None
        self._starts = np.zeros((self.U, 2))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        # Every option is validated before the generator or the flight changes.
        options = check_options(options, self.reset_options)
        plan = self._population.plan(options)
        path = options.get("user_path")
        if path is not None:
            N = self._population.path_slots(plan)
            path = check_path(path, N, self.U, self.motion, self.base_scenario.delta_t)
        super().reset(seed=seed)
        start = self._population.start(plan, self.np_random)
        self.scenario = sc = start.scenario
        self.channel, self.channels, self.theta = start.channel, start.channels, start.theta
        self.users, self.user_scenarios = start.users, start.user_scenarios
        self._S = start.S
        self._users.arm(path is not None)
        self._serve = self._users.server(fixed_links(start.links))
        # After today's draws: the users' paths and fading (``mobility``), where they move.
        self._users.start(0, sc, start.starts, start.user_channels, self.np_random, path)
        self._starts = start.starts
        self._users.bind(sc, 1, self._S)
        self._n = 1
        self._x, self._y = sc.q_0
        self._path = [sc.q_0]
        self._last_rate = None
        self._return = 0.0
        self._E = 0.0
        self._prev = None
        self._power = sc.rotary_wing.scalar_power
        self._delta_t = sc.delta_t
        info: dict[str, Any] = {"slot": 1}
        self._users.annotate(info, 1, self._population.shaped)
        return self._obs(sc.N), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        n = self._n
        sc = self.scenario
        N = sc.N
        if n == 0:
            raise RuntimeError("call reset() before step()")
        if n > N:
            raise RuntimeError(f"the flight is over (all N = {N} slots served): call reset()")
        # The action model gives the move and the served user; slot n is that user's link.
        a_x, a_y, served, clipped = self._decode(action)
        link, snr_of = self._serve(sc, served, n)
        x_n, y_n = self._x, self._y
        r, snr, d_UG, d_UR, x, y, projected, last, violated = transition(
            link, snr_of, x_n, y_n, n, N, a_x, a_y, self._prev
        )
        rate = float(r)
        # E[n] = P(V[n]) delta_t: slot n flies to q[n+1], slot N to qF (energy.py's convention).
        energy = flown_energy(self._power, x_n, y_n, x, y, last, sc.q_F, self._delta_t)
        E_before = self._E
        self._E = E_before + energy
        info: dict[str, Any] = {
            "rate": rate,
            "snr": snr,
            "d_UG": d_UG,
            "d_UR": d_UR,
            "slot": n,
            "projected": projected,
            "clipped": clipped,
            "energy": energy,
        }
        self._return += rate
        # The objective turns the served rate into the reward (``objectives.receive``).
        reward = receive(self.objective, self._S, rate, served, N, (E_before, self._E, sc.T))
        self._population.record(served, info)
        self._accel.annotate(info, violated)
        if last:
            info.update(self._summary())
        else:
            self._x = x
            self._y = y
            self._path.append((x, y))
            self._population.observe_slot(n + 1)
            self._users.bind(sc, n + 1, self._S)  # the users' slot n + 1
        self._users.annotate(info, n, self._population.shaped)
        self._n = n + 1
        self._last_rate = rate
        self._prev = None if last else (x - x_n, y - y_n)
        return self._obs(N - n), reward, last, False, info

    def _summary(self) -> dict[str, Any]:
        """The last step's info: the flown trajectory (N, 2) m and the objective's record.

        R-bar (eq. 8) is the mean of the N slot rates the steps already computed, the same
        function at the same positions as ``average_rate`` of the trajectory (as in the vector
        env); recomputing it cost a b-bit env a sweep of all N slots."""
        info: dict[str, Any] = {"trajectory": np.array(self._path), "energy_total": self._E}
        sc = self.scenario
        self._population.summary(info, self._S, self._E, sc.T, self._return / sc.N)
        return info

    def _obs(self, k: int) -> NDArray[np.float32]:
        # The model's entries, then the velocity v[n-1] / v_max and the users' (their parts').
        features = self._observer.features(self._x, self._y, k)
        velocity = self._accel.features(self._prev, self.scenario.D)
        return np.array((*features, *velocity, *self._users.observed(self._n)), dtype=np.float32)

    @property
    def user_path(self) -> NDArray[np.float64]:
        """The users' positions w[1..N] of this flight, m: (N, 2) for one user, (N, U, 2) for
        several (fixed users: their positions in every slot)."""
        if self._n == 0:
            raise RuntimeError("call reset() before reading user_path")
        return self._population.shaped(self._users.paths([0], [self.scenario.N], [self._starts])[0])

    @property
    def return_scale(self) -> int:
        """What a flight's return is divided by to give its objective in bps/Hz: N for the
        per-slot rate (R-bar, eq. 8), 1 for max-min or sum (``objectives.Objective``)."""
        return self.objective.return_scale(self.scenario.N)

    @property
    def trajectory(self) -> NDArray[np.float64]:
        """Positions q[1..n] flown so far, (n, 2) in m."""
        return np.array(self._path)

    def render(self) -> NDArray[np.uint8] | None:
        if not render_ready(self.render_mode, self._n > 0):
            return None
        slot = min(self._n, self.scenario.N)
        served = self._population.served_marker(self._path)
        return top_view(self.scenario, self.trajectory, self._last_rate, slot, users=self.users, served=served)


class RisUavRandomEnv(RisUavEnv):
    """
    ## Description
    ``RisUav-v0`` with a new instance at every reset: the flight time T (whole seconds,
    uniform in [60, 740] s), the user ``w_G`` (x uniform in [-400, 400] m, y in [-100, 150] m),
    the RIS (``x_R`` uniform in [-400, 400] m, ``y_R = 0``, ``z_R`` uniform in [20, 60] m), and
    a new channel draw. Everything else, q0, qF and z_U included, is the paper's scenario.
    Action, reward, projection and episode end are those of ``RisUav-v0``. It is the
    ``"random"`` variant: ``instances.UniformInstances`` with ``observation.InstanceObservation``.

    ## Observation Space
    ``Box(18,)`` float32, one Box for every T: see ``observation.InstanceObservation``.

    ## Arguments
    ``gym.make("RisUavRandom-v0", T_range=(60, 740), x_G_range=(-400, 400),
    y_G_range=(-100, 150), x_R_range=(-400, 400), z_R_range=(20, 60), phase_mode="optimal",
    scenario=None, **fields)``; ``fields`` change the fixed part of the scenario. ``T``,
    ``w_G``, ``w_R`` and ``z_R`` are drawn at every reset, so as keywords they raise
    ``ValueError``: set their ranges, or pin them with the ``"scenario"`` reset option.

    Reset options: ``{"scenario": {"T": s, "w_G": (x, y), "w_R": (x, 0), "z_R": m}}`` pins
    the instance (any subset of the keys; the rest is drawn) and ``{"channel": ...}`` the
    channel, as in ``RisUav-v0``. A pinned value must be valid and inside the ranges (so the
    observation stays in its Box); otherwise ``ValueError`` names the field and the env is
    left as it was. The draw order from ``np_random`` is T, x_G, y_G, x_R, z_R, then the channel.

    ## Version History
    * v0: initial release. Out-of-bound finite actions are clipped to the Box.
    """

    def __init__(self, variant: str | Variant = "random", **kwargs: Any) -> None:
        super().__init__(variant=variant, **kwargs)
