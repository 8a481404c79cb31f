"""Several ground users served by TDMA: the physics, objectives and observation of
``RisUavMultiUser-v0``, shared by its single env, its vector env and the baselines.

The UAV, the RIS and the channel model are the paper's (Li et al., IEEE WCL 2020); there are
U users at ``users[k] = (x_k, y_k)`` m on the ground. User k has its own U-G fading
``h_tilde_k`` (eq. 2) and its own R-G channel ``h_RG,k`` (eq. 4, with w_G = users[k]); the
U-R link (eq. 3) is common. In each slot the UAV serves one user (TDMA) and the RIS aligns
its phases to that user in closed form (eq. 12), so the served user's SNR is eq. (13) with
its own gains and distances:

    gamma_k[n] = gamma0 (A_k d_UG,k[n]^(-kappa/2) + B_k / d_UR[n])^2,
    A_k = sqrt(rho) |h_tilde_k|,  B_k = sqrt(rho) sum_i |h_RG,k,i|.

The schedule a_k[n] in {0, 1}, sum_k a_k[n] = 1, gives user k the average rate
``Rbar_k = (1/N) sum_n a_k[n] log2(1 + gamma_k[n])`` (bps/Hz). The objective is max-min
fairness, ``min_k Rbar_k`` (Wu, Zeng and Zhang, "Joint trajectory and communication design
for multi-UAV enabled wireless networks", IEEE TWC 2018), or the sum ``sum_k Rbar_k``.

Functions broadcast: positions ``x, y`` of shape (...) and per-user arrays of shape (..., U).
"""

from __future__ import annotations

import functools
from abc import abstractmethod
from collections.abc import Mapping, Sequence
from math import log1p, sqrt
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env._xp import namespace
from ris_uav_env.channel import (
    _LN2,
    Channel,
    ChannelBatch,
    check_channel_snr,
    distances,
    draw_channel,
    gains_of,
    optimal_phases,
    rate,
)
from ris_uav_env.instances import InstanceRanges, InstanceSampler, register_sampler
from ris_uav_env.observation import (
    ObservationModel,
    _Kinematics,
    centre,
    channel_features,
    register_observation,
)
from ris_uav_env.registry import BACKENDS
from ris_uav_env.scenario import Scenario, ScenarioBatch

DEFAULT_USERS: tuple[tuple[float, float], ...] = ((0.0, 70.0), (-150.0, 50.0), (150.0, 50.0), (0.0, -100.0))
"""The default layout (m): the paper's user w_G = (0, 70) first, then three users around the
RIS at (0, 0): 150 m to its west and east at y = 50 m, and 100 m to its south. All lie
within 160 m of the RIS and between q0 = (-500, 20) and qF = (500, 20)."""


def check_users(users: Any) -> NDArray[np.float64]:
    """``users`` as a finite float (U, 2) array in m, U >= 1; ``ValueError`` names the argument."""
    try:
        array = np.array(users, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"users must be a (U, 2) array of positions in m, got {users!r}") from exc
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"users must have shape (U, 2), got {array.shape}")
    if array.shape[0] < 1:
        raise ValueError("users must hold at least one user, got U = 0")
    if not np.all(np.isfinite(array)):
        raise ValueError("users must be finite positions in m")
    array.setflags(write=False)
    return array


def user_scenarios(scenario: Scenario, users: NDArray[np.float64]) -> tuple[Scenario, ...]:
    """The single-user scenario of each user: ``scenario`` with w_G = users[k]."""
    return tuple(scenario.replace(w_G=(float(x), float(y))) for x, y in users)


def draw_user_channels(scenarios: Sequence[Scenario], rng: np.random.Generator) -> tuple[Channel, ...]:
    """One flight's channels, user after user (each ``channel.draw_channel``'s order)."""
    return tuple(draw_channel(sc, rng) for sc in scenarios)


def check_channels(scenarios: Sequence[Scenario], channels: Any, z_R: float | None = None) -> tuple[Channel, ...]:
    """``channels`` (one ``Channel`` or ``{"h_tilde", "h_rg"}`` dict per user) as Channels,
    each keeping the SNR finite (``channel.check_channel_snr``; ``z_R`` the highest RIS the
    flight may have, m)."""
    if not isinstance(channels, (list, tuple)) or len(channels) != len(scenarios):
        raise ValueError(f'options["channels"] must be a list of U = {len(scenarios)} channels, one per user')
    out = []
    for k, (sc, value) in enumerate(zip(scenarios, channels, strict=True)):
        if isinstance(value, dict) and set(value) == {"h_tilde", "h_rg"}:
            value = Channel(h_tilde=value["h_tilde"], h_rg=value["h_rg"])
        if not isinstance(value, Channel):
            raise ValueError('options["channels"]: each entry must be a Channel or a dict with keys "h_tilde", "h_rg"')
        value.check(sc)
        check_channel_snr(sc, value, f'options["channels"][{k}]', z_R)
        out.append(value)
    return tuple(out)


def start_user_flight(
    installed: Sequence[Channel] | None, layout: UserLayout, model: Any, rng: np.random.Generator
) -> tuple[tuple[Channel, ...], list[Any]]:
    """The channels and phase states of a new flight in ``layout`` (drawn from ``rng`` before
    them): the ``installed`` channels (or drawn user after user, ``draw_user_channels``), then
    each user's phase state in user order (one state for every user where it is the RIS's
    own, ``PhaseModel.state_per_user``)."""
    scenarios = layout.scenarios
    channels = tuple(installed) if installed is not None else draw_user_channels(scenarios, rng)
    if not model.state_per_user:
        return channels, [model.draw(scenarios[0], rng, channels[0])] * len(channels)
    states = [model.draw(sc, rng, channel) for sc, channel in zip(scenarios, channels, strict=True)]
    return channels, states


def user_gains(scenario: Scenario, channels: Sequence[Channel]) -> tuple[NDArray, NDArray]:
    """A_k and B_k of eq. (13) for each user, (U,) amplitudes."""
    h_tilde = np.array([c.h_tilde for c in channels])
    h_rg = np.stack([c.h_rg for c in channels])
    return gains_of(scenario, h_tilde, h_rg)


def user_snr(scenario: Scenario, users: Any, A: Any, B: Any, x: Any, y: Any) -> Any:
    """SNR of each user at q = (x, y) m with the RIS aligned to that user (eq. 13), linear.

    Arrays in (``x`` (...), ``A``, ``B`` (U,) or (..., U); ``users`` (U, 2), or (K, U, 2) with
    ``x`` (K,) and a ``ScenarioBatch`` of K RIS placements): an array of shape (..., U) out.
    Floats in (one UAV; ``users``, ``A``, ``B`` as lists): a list of U floats, computed
    with Python floats (NumPy on four entries costs more than the arithmetic)."""
    x_R, y_R = scenario.w_R
    if isinstance(x, float):
        d_UR = ((scenario.z_U - scenario.z_R) ** 2 + (x - x_R) ** 2 + (y - y_R) ** 2) ** 0.5  # eq. (3)
        return [
            _aligned(scenario, x_k, y_k, A_k, B_k, x, y, d_UR) for (x_k, y_k), A_k, B_k in zip(users, A, B, strict=True)
        ]
    xp = namespace(x, A)
    users = xp.asarray(users)
    x = xp.asarray(x)[..., None]
    y = xp.asarray(y)[..., None]
    # K flights each with its own RIS (a ``ScenarioBatch``): one per row, across the users.
    z_R = _per_row(scenario.z_R)
    d_UR = ((scenario.z_U - z_R) ** 2 + (x - _per_row(x_R)) ** 2 + (y - _per_row(y_R)) ** 2) ** 0.5
    return _aligned(scenario, users[..., 0], users[..., 1], A, B, x, y, d_UR)


def _per_row(value: Any) -> Any:
    """A scenario field over K flights, (K,), as a (K, 1) column against (K, U) users; a
    shared one as it is."""
    return value[..., None] if isinstance(value, np.ndarray) else value


def _aligned(scenario: Scenario, x_k: Any, y_k: Any, A: Any, B: Any, x: Any, y: Any, d_UR: Any) -> Any:
    """Eq. (13) for the user at (x_k, y_k): gamma0 (A d_UG^(-kappa/2) + B / d_UR)^2."""
    d_UG_squared = scenario.z_U**2 + (x - x_k) ** 2 + (y - y_k) ** 2  # eq. (2)
    amplitude = A * d_UG_squared ** (-0.25 * scenario.kappa) + B / d_UR
    return scenario.gamma0 * amplitude * amplitude


def user_rates(scenario: Scenario, users: Any, A: Any, B: Any, x: Any, y: Any) -> Any:
    """Rate of each user if served at q = (x, y), bps/Hz (eqs. 6, 13): (..., U) for arrays,
    a list of U floats for floats (``user_snr``)."""
    snr = user_snr(scenario, users, A, B, x, y)
    return [rate(g) for g in snr] if isinstance(snr, list) else rate(snr)


def served_phases(scenario: Scenario, channel: Channel, x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
    """The RIS phases (rad) while serving the user of ``scenario``/``channel``: eq. (12)."""
    return optimal_phases(scenario, channel, x, y)


def schedule_rates(
    scenario: Scenario, users: NDArray, channels: Sequence[Channel], trajectory: ArrayLike, schedule: ArrayLike
) -> NDArray[np.float64]:
    """Each user's average rate Rbar_k (bps/Hz) of a TDMA flight: ``trajectory`` (N, 2) m,
    ``schedule`` (N,) served-user indices; (U,)."""
    q = np.asarray(trajectory, dtype=float)
    s = np.asarray(schedule)
    A, B = user_gains(scenario, channels)
    r = user_rates(scenario, users, A, B, q[:, 0], q[:, 1])
    received = np.zeros(len(users))
    np.add.at(received, s, r[np.arange(len(s)), s])
    return received / scenario.N


class UserLayout(NamedTuple):
    """Where one flight's users and RIS are (or K flights', stacked).

    Attributes:
        scenario: the flight's scenario (its RIS placement; its w_G is not used), or a
            ``ScenarioBatch`` over K flights.
        users: the users' positions, (U, 2) m, or (K, U, 2) when the K flights differ.
        scenarios: the single-user scenario of each user (w_G = users[k]; ``user_scenarios``),
            a ``ScenarioBatch`` over K flights each where they differ.
        flights: the K flights' own layouts where they differ; None for one flight, or K
            flights in one layout.
    """

    scenario: Any
    users: NDArray[np.float64]
    scenarios: tuple[Any, ...]
    flights: tuple[UserLayout, ...] | None = None


def make_layout(scenario: Scenario, users: NDArray[np.float64]) -> UserLayout:
    """The layout of one flight: ``scenario`` (its RIS) and ``users`` (``check_users``, m)."""
    return UserLayout(scenario, users, user_scenarios(scenario, users))


def stack_layouts(base: Scenario, layouts: Sequence[UserLayout]) -> UserLayout:
    """K flights' layouts as one: their scenarios as ``ScenarioBatch`` es around ``base``
    (the RIS placement varying; each user's w_G too) and their users (K, U, 2)."""
    K = len(layouts)
    varying = ("w_R", "z_R")
    scenario = ScenarioBatch(base, K, varying)
    scenarios = tuple(ScenarioBatch(base, K, ("w_G", *varying)) for _ in layouts[0].scenarios)
    for i, layout in enumerate(layouts):
        scenario.set(i, layout.scenario.replace(w_G=base.w_G))
        for batch, sc in zip(scenarios, layout.scenarios, strict=True):
            batch.set(i, sc)
    users = np.stack([layout.users for layout in layouts])
    return UserLayout(scenario, users, scenarios, tuple(layouts))


class UserSampler(InstanceSampler):
    """Draws the layout of each flight that serves ``U`` users by TDMA (``layout``)."""

    U: int

    @abstractmethod
    def layout(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> UserLayout:
        """The users and RIS of the next flight, drawn from ``rng`` with ``pinned`` fields fixed."""

    @abstractmethod
    def check_installed(self, channels: Any) -> tuple[Channel, ...]:
        """The ``"channels"`` reset option (one channel per user) validated for any layout."""

    def sample(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> Scenario:
        return self.layout(rng, pinned).scenario


class UsersInstance(UserSampler):
    """The fixed scenario of ``RisUavMultiUser-v0`` and its users (``check_users``, m).

    ``scenario.w_G`` is not used; ``scenarios[k]`` is the scenario with w_G = users[k]. Every
    flight has this layout; nothing is drawn."""

    backends = BACKENDS

    def __init__(self, base: Scenario, users: Any = None) -> None:
        self.base = base
        self.users = check_users(DEFAULT_USERS if users is None else users)
        self.U = len(self.users)
        self.scenarios = user_scenarios(base, self.users)
        self._layout = UserLayout(base, self.users, self.scenarios)

    @property
    def set_per_flight(self) -> tuple[str, ...]:
        return ("w_G",)  # the users replace it

    def layout(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> UserLayout:
        return self._layout

    def check_installed(self, channels: Any) -> tuple[Channel, ...]:
        return check_channels(self.scenarios, channels)


LAYOUT_PINNABLE = ("users", "w_R", "z_R")
"""The keys of ``reset(options={"scenario": {...}})`` that pin a random layout."""


class RandomUsers(UserSampler):
    """``RisUavMultiUserRandom-v0``'s layouts: U users uniform in the region ``x_G`` x ``y_G``
    of ``ranges`` and the RIS (``x_R``, ``y_R = 0``, ``z_R``) uniform in its ranges, as
    ``RisUavRandom-v0`` draws its one user and RIS; the flight time is the base's (the
    flights of a batch stay in lockstep).

    The draw order from the generator is the users (x_1, y_1, ..., x_U, y_U), then x_R, z_R;
    pinned fields are drawn too (and then replaced), so pinning one leaves the others' draws
    unchanged.
    """

    backends = BACKENDS

    varying = ("w_R", "z_R")
    pinnable = LAYOUT_PINNABLE

    def __init__(self, base: Scenario, U: int, ranges: InstanceRanges) -> None:
        if isinstance(U, bool) or not isinstance(U, (int, np.integer)) or U < 1:
            raise ValueError(f"U = {U!r}: expected a whole number of users >= 1")
        ranges.check(base)
        self.base = base
        self.U = int(U)
        self.ranges = ranges
        self._low = np.array([ranges.x_G[0], ranges.y_G[0]])
        self._high = np.array([ranges.x_G[1], ranges.y_G[1]])

    @property
    def z_R_max(self) -> float:
        return self.ranges.z_R[1]

    @property
    def set_per_flight(self) -> tuple[str, ...]:
        return ("w_G", *self.varying)

    def check_pinned(self, pinned: Any) -> dict[str, Any]:
        pinned = super().check_pinned(pinned)
        middle = self.ranges.middle()
        chosen = {"users": np.full((self.U, 2), middle["w_G"]), "w_R": middle["w_R"], "z_R": middle["z_R"], **pinned}
        try:
            users = check_users(chosen["users"])
            if len(users) != self.U:
                raise ValueError(f"users must hold U = {self.U} positions, got {len(users)}")
            layout = make_layout(self.base.replace(w_R=chosen["w_R"], z_R=chosen["z_R"]), users)
        except ValueError as exc:
            raise ValueError(f'options["scenario"]: {exc}') from exc
        for k, sc in enumerate(layout.scenarios):
            problem = self.ranges.contains(sc)
            if problem is not None:
                raise ValueError(f'options["scenario"]: user {k}: {problem}')
        if "users" in pinned:
            pinned["users"] = users
        return pinned

    def layout(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> UserLayout:
        r = self.ranges
        users = rng.uniform(self._low, self._high, size=(self.U, 2))
        x_R, z_R = (rng.uniform(*getattr(r, name)) for name in ("x_R", "z_R"))
        chosen = {"users": users, "w_R": (x_R, 0.0), "z_R": z_R, **(pinned or {})}
        return make_layout(self.base.replace(w_R=chosen["w_R"], z_R=chosen["z_R"]), check_users(chosen["users"]))

    def check_installed(self, channels: Any) -> tuple[Channel, ...]:
        # Any layout: the base's M and, for the SNR bound, the highest RIS of the ranges.
        return check_channels([self.base] * self.U, channels, self.z_R_max)


def random_users(
    base: Scenario,
    U: int = len(DEFAULT_USERS),
    x_G_range: tuple[float, float] = (-400.0, 400.0),
    y_G_range: tuple[float, float] = (-100.0, 150.0),
    x_R_range: tuple[float, float] = (-400.0, 400.0),
    z_R_range: tuple[float, float] = (20.0, 60.0),
) -> RandomUsers:
    """The sampler of ``RisUavMultiUserRandom-v0`` from its keyword arguments: U users in the
    region ``x_G_range`` x ``y_G_range`` and the RIS in ``x_R_range``, ``z_R_range`` (m)."""
    ranges = InstanceRanges(T=(base.T, base.T), x_G=x_G_range, y_G=y_G_range, x_R=x_R_range, z_R=z_R_range)
    return RandomUsers(base, U, ranges)


def _aligned_at(scenario: Any, x_k: Any, y_k: Any, A: Any, B: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    """``phases.SnrFunction`` of eq. (13) for the user at (x_k, y_k), as ``user_snr`` computes it."""
    return _aligned(scenario, x_k, y_k, A, B, x, y, d_UR)


class UserFlight:
    """The links of one flight (Python floats and lists) or of K flights in lockstep ((K, U)
    arrays) to the U users, under the env's phase model; what the shells read of them.

    ``served(k)`` is what ``flight.transition`` serves: the scenario of the served user (its
    w_G) and its ``phases.SnrFunction``. With the optimal phases that is eq. (13) in the
    closed form of ``user_snr``; any other phase model is bound to each user's own scenario,
    channel and state (``PhaseModel.bind``), so a b-bit RIS takes the served user's exact
    discrete optimum and imperfect CSI the true channel's rate under phases set on that
    user's estimate. ``observed_rates(x, y)`` are the users' rates of eq. (13) on the channel
    the agent observes (the estimate under imperfect CSI: nothing leaks the true channel),
    ``gains`` the observation's constant entries and ``S`` the rates received so far (bps/Hz),
    updated in place by ``objectives.receive``.
    """

    def __init__(
        self,
        model: Any,
        layout: UserLayout,
        observer: MultiUserObservation,
        h_tilde: NDArray,
        h_rg: NDArray,
        states: Sequence[Any],
    ) -> None:
        self.scenarios = scenarios = layout.scenarios
        self.users = users = layout.users
        U = users.shape[-2]
        sc = layout.scenario
        self.batch = h_tilde.ndim == 2
        seen = [model.observed(_link(h_tilde, h_rg, k), states[k]) for k in range(U)]
        seen_tilde = np.stack([np.asarray(c.h_tilde) for c in seen], axis=-1)
        seen_rg = np.stack([np.asarray(c.h_rg) for c in seen], axis=-2)
        A_seen, B_seen = gains_of(sc, seen_tilde, seen_rg)
        if layout.flights is None:
            gains = observer.user_constants(scenarios, users, seen_tilde, seen_rg, A_seen, B_seen)
        else:
            # Flights in layouts of their own: each one's entries as its single env computes them.
            gains = np.stack(
                [
                    observer.user_constants(f.scenarios, f.users, seen_tilde[i], seen_rg[i], A_seen[i], B_seen[i])
                    for i, f in enumerate(layout.flights)
                ]
            )
        self._scenario = sc
        self._layout = layout
        self._model, self._states, self._observer = model, states, observer
        self._snr_at: tuple[Any, Any, Any] = (None, None, None)
        # The users' coordinates, (U,) each, or (K, U) where the flights have their own users.
        self._users_x, self._users_y = users[..., 0], users[..., 1]
        if model.name == "optimal":
            A, B = A_seen, B_seen
            self._A, self._B = A, B
            snrs = [
                functools.partial(_aligned_at, scenarios[k], *_position(users, k), *_entries(A, B, k, self.batch))
                for k in range(U)
            ]
            if not self.batch:
                # The observation computes every user's SNR at q[n] on this same channel, so
                # serving one of them there reads it (``_read_snr``) instead of computing it again.
                snrs = [functools.partial(_read_snr, self, k, snr) for k, snr in enumerate(snrs)]
        else:
            self._A = None
            snrs = [model.bind(scenarios[k], _link(h_tilde, h_rg, k), states[k]) for k in range(U)]
        self._snrs = snrs
        self.links = tuple(zip(scenarios, snrs, strict=True))
        """(scenario, SNR function) of each user: what the single env serves."""
        if self.batch:
            K = h_tilde.shape[0]
            self.gains = gains
            self.S = np.zeros((K, U))
            self._users_array = users
            self._A_seen, self._B_seen = A_seen, B_seen
            self._rows = np.arange(K)
            self._view = _served_view(sc, K)
        else:
            # Python floats: one flight's step is a few microseconds of arithmetic.
            self.gains = gains.tolist()
            self.S = [0.0] * U
            # eq. (13)'s constants for ``observed_shares``: the RIS, (z_U - z_R)^2, z_U^2, -kappa/4
            # and gamma0, then (x_k, y_k, A_k, B_k) of each user.
            self._constants = (
                *sc.w_R,
                (sc.z_U - sc.z_R) ** 2,
                sc.z_U**2,
                -0.25 * sc.kappa,
                sc.gamma0,
            )
            self._per_user = [
                (x_k, y_k, A_k, B_k)
                for (x_k, y_k), A_k, B_k in zip(users.tolist(), A_seen.tolist(), B_seen.tolist(), strict=True)
            ]

    def observe_slot(self, n: Any) -> None:
        """Under a ``slotwise`` phase model (a fresh estimate every slot): the observation reads
        each user's estimate of slot n from now on (``PhaseModel.slot_constants``), its gains
        and the rates r_k of ``observed_rates`` alike; ``n`` an int, or (K,) slots of a batch."""
        slot = [self._model.slot_constants(state, n) for state in self._states]
        h_abs, g_mean, A, B = (np.stack([np.asarray(c[j]) for c in slot], axis=-1) for j in (2, 3, 0, 1))
        layout = self._layout
        if layout.flights is None:
            gains = self._observer.link_entries(self.scenarios, self.users, h_abs, g_mean, A, B)
        else:
            gains = np.stack(
                [
                    self._observer.link_entries(f.scenarios, f.users, h_abs[i], g_mean[i], A[i], B[i])
                    for i, f in enumerate(layout.flights)
                ]
            )
        if self.batch:
            self.gains[...] = gains  # in place: the observation holds this array
            self._A_seen, self._B_seen = A, B
            return
        self.gains[:] = gains.tolist()
        self._per_user = [
            (x_k, y_k, A_k, B_k)
            for (x_k, y_k, _, _), A_k, B_k in zip(self._per_user, A.tolist(), B.tolist(), strict=True)
        ]

    def served(self, k: Any) -> tuple[Any, Any]:
        """The scenario and SNR function of the served user ``k`` (an int, or (K,) ints)."""
        if not self.batch:
            return self.links[k]
        view = self._view
        x_G, y_G = view.w_G
        if self._users_x.ndim == 1:
            x_G[:] = self._users_x[k]
            y_G[:] = self._users_y[k]
        else:
            x_G[:] = self._users_x[self._rows, k]
            y_G[:] = self._users_y[self._rows, k]
        if self._A is not None:
            return view, functools.partial(_read_served_snr, self, k)
        return view, functools.partial(_served_snr, self.scenarios, self._snrs, k)

    def observed_rates(self, x: Any, y: Any) -> Any:
        """K flights' rates (K, U) of each user if served at q = (x, y) (K,) each on the
        observed channel, bps/Hz (``user_snr``); one flight's are ``observed_shares``."""
        snr = user_snr(self._scenario, self._users_array, self._A_seen, self._B_seen, x, y)
        self._snr_at = (x, y, snr)
        return rate(snr)

    def observed_shares(self, x: float, y: float) -> list[float]:
        """One flight's observation entries r_k / (1 + r_k) at q = (x, y), r_k the rate of
        user k if served there on the observed channel (bps/Hz); the SNRs are kept for the
        served link (``_read_snr``).

        Eq. (13) as ``_aligned`` and eq. (6) as ``channel.rate`` compute them, written out in
        one loop over the users with the per-flight constants bound: the single env's step
        called eight functions for four users here, a tenth of its time. The tests check
        that the SNRs equal ``user_snr``'s bit for bit."""
        x_R, y_R, dz_squared, z_U_squared, exponent, gamma0 = self._constants
        d_UR = (dz_squared + (x - x_R) ** 2 + (y - y_R) ** 2) ** 0.5  # eq. (3)
        snrs = []
        shares = []
        for x_k, y_k, A_k, B_k in self._per_user:
            amplitude = A_k * (z_U_squared + (x - x_k) ** 2 + (y - y_k) ** 2) ** exponent + B_k / d_UR
            gamma = gamma0 * amplitude * amplitude
            r = log1p(gamma) / _LN2
            snrs.append(gamma)
            shares.append(r / (1.0 + r))
        self._snr_at = (x, y, snrs)
        return shares


def _position(users: NDArray, k: int) -> tuple[Any, Any]:
    """User k's position: two floats, or two (K,) arrays where the flights have their own users."""
    if users.ndim == 2:
        return float(users[k, 0]), float(users[k, 1])
    return users[:, k, 0], users[:, k, 1]


def _served_view(scenario: Any, K: int) -> ScenarioBatch:
    """The scenario batch the served users' links are computed in: ``scenario`` (one, or a
    ``ScenarioBatch`` of K RIS placements) with a w_G per flight, written by ``served``."""
    if not isinstance(scenario, ScenarioBatch):
        return ScenarioBatch(scenario, K, ("w_G",))
    view = ScenarioBatch(scenario.base, K, ("w_G", *scenario.varying))
    for name in scenario.varying:
        setattr(view, name, getattr(scenario, name))
    return view


def _read_snr(flight: UserFlight, k: int, snr: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    """``snr`` of user k at (x, y), read from the observation's SNRs of every user when they
    were computed at that very position (the same function on the same numbers)."""
    x_at, y_at, snrs = flight._snr_at
    if x == x_at and y == y_at:
        return snrs[k]
    return snr(x, y, d_UG, d_UR, n)


def _read_served_snr(flight: UserFlight, served: NDArray, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    """``_read_snr`` for K flights in lockstep, each serving its user ``served[i]``, with the
    optimal phases: eq. (13) as ``user_snr`` computes it."""
    x_at, y_at, snrs = flight._snr_at
    rows = flight._rows
    if snrs is not None and np.array_equal(x, x_at) and np.array_equal(y, y_at):
        return snrs[rows, served]
    x_G, y_G = flight._view.w_G
    return _aligned(flight._view, x_G, y_G, flight._A[rows, served], flight._B[rows, served], x, y, d_UR)


def _link(h_tilde: NDArray, h_rg: NDArray, k: int) -> Any:
    """User k's channel: a ``Channel`` of one flight, a ``ChannelBatch`` of K."""
    if h_tilde.ndim == 2:
        return ChannelBatch(h_tilde[:, k], h_rg[:, k])
    return Channel(h_tilde=complex(h_tilde[k]), h_rg=h_rg[k])


def _entries(A: NDArray, B: NDArray, k: int, batch: bool) -> tuple[Any, Any]:
    return (A[..., k], B[..., k]) if batch else (float(A[k]), float(B[k]))


def _served_snr(
    scenarios: Sequence[Scenario], snrs: Sequence[Any], served: NDArray, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any
) -> Any:
    """The SNR of each flight's served user under a phase model bound per user: each user's
    SNR function over the batch at its own distances, taken where that user is served."""
    snr = np.zeros(np.shape(x))
    for k, (sc_k, snr_k) in enumerate(zip(scenarios, snrs, strict=True)):
        rows = served == k
        if rows.any():
            d_UG_k, d_UR_k = distances(sc_k, x, y)
            snr = np.where(rows, snr_k(x, y, d_UG_k, d_UR_k, n), snr)
    return snr


class MultiUserObservation(ObservationModel):
    """The observation of ``RisUavMultiUser-v0``, ``Box(4 + 5 U,)`` float32.

    | Index          | Observation                                              | Unit |
    |----------------|----------------------------------------------------------|------|
    | 0, 1           | (q[n] - c) / L (``RisUav-v0``'s entries 0-1)              | -    |
    | 2              | k / N, time left                                         | -    |
    | 3              | (k D - \\|q[n] - qF\\|) / L, slack to qF                   | -    |
    | 4 .. 3+U       | c_A,k / (1 + c_A,k), user k's U-G gain (``RisUav-v0``'s 4) | -    |
    | 4+U .. 3+2U    | c_B,k / (1 + c_B,k), user k's R-G gain (``RisUav-v0``'s 5) | -    |
    | 4+2U .. 3+3U   | h_k / (1 + h_k), h_k user k's rate when hovering above it, bps/Hz | - |
    | 4+3U .. 3+4U   | r_k / (1 + r_k), r_k user k's rate if served at q[n], bps/Hz | - |
    | 4+4U .. 3+5U   | S_k / (1 + S_k), S_k[n] = (1/N) sum_{m<n} a_k[m] R_k[m] (bps/Hz) | - |

    Entries 0-3+2U fix the state of every user's link, and S_k[n] is what each user has
    received (mapped one-to-one onto [0, 1) to keep the Box finite): the max-min objective
    is not a sum of per-slot terms, so without S the problem would not be Markov. The h_k
    and r_k are functions of the others; they give the policy the users' rate scales (the
    level a fair schedule can reach depends on all of them) and whom it could serve well
    from where it is.
    """

    backends = BACKENDS

    def __init__(self, scenario: Scenario, U: int) -> None:
        kin = self._kinematics = _Kinematics(scenario, scenario.N)
        self._L, self._c_x, self._c_y, self._x_F, self._y_F, self._D, self._N = (
            kin.L,
            kin.c_x,
            kin.c_y,
            kin.x_F,
            kin.y_F,
            kin.D,
            kin.N,
        )
        self.U = U
        layout = self.layout_entries(scenario)
        self.names = (
            "x",
            "y",
            "time_left",
            "slack",
            *(f"{name}_{k}" for name in ("gain_A", "gain_B", "hover_rate") for k in range(U)),
            *(name for name, _ in layout),
            *(f"{name}_{k}" for name in ("rate", "received") for k in range(U)),
        )
        G = 3 * U + len(layout)
        self.CONSTANT = tuple(range(4, 4 + G))
        self.DYNAMIC = (0, 1, 2, 3, *range(4 + G, 4 + G + 2 * U))
        bounds = [*self._kinematics.bounds(scenario.N), *[(0.0, 1.0)] * (3 * U)]
        super().__init__([*bounds, *(bound for _, bound in layout), *[(0.0, 1.0)] * (2 * U)])
        self._gains: Any = ()
        self._rates: Any = None
        self._S: Any = None

    def user_constants(
        self, scenarios: Sequence[Scenario], users: NDArray, h_tilde: ArrayLike, h_rg: ArrayLike, A: Any, B: Any
    ) -> NDArray:
        """Entries 4 .. 3+3U from the users' channels, h_tilde (..., U) and h_RG (..., U, M),
        and their gains A, B (..., U) of eq. (13)."""
        xp = namespace(h_tilde, h_rg)
        h_tilde = xp.asarray(h_tilde)
        h_rg = xp.asarray(h_rg)
        per_user = [channel_features(sc, h_tilde[..., k], h_rg[..., k, :]) for k, sc in enumerate(scenarios)]
        c_A = xp.stack([f[0] for f in per_user], axis=-1)
        c_B = xp.stack([f[1] for f in per_user], axis=-1)
        return self.link_entries(scenarios, users, c_A, c_B, A, B)

    def link_entries(
        self, scenarios: Sequence[Scenario], users: NDArray, c_A: Any, c_B: Any, A: Any, B: Any
    ) -> NDArray:
        """Entries 4 .. 3+3U from the users' mapped gains (``channel_features``) and their
        A, B (..., U) of eq. (13); ``user_constants`` of the channels, ``UserFlight.observe_slot``
        of one slot's estimate."""
        xp = namespace(c_A, c_B, A, B)
        sc = scenarios[0]
        x_R, y_R = sc.w_R
        # Above user k: d_UG = z_U, and d_UR from the user's position (eqs. 2, 3, 13).
        d_UR = xp.sqrt((sc.z_U - sc.z_R) ** 2 + (users[..., 0] - x_R) ** 2 + (users[..., 1] - y_R) ** 2)
        hover = rate(_aligned(sc, users[..., 0], users[..., 1], A, B, users[..., 0], users[..., 1], d_UR))
        return xp.concatenate([c_A, c_B, hover / (1.0 + hover)], axis=-1)

    def layout_entries(self, scenario: Scenario) -> list[tuple[str, tuple[float, float]]]:
        """The names and bounds of the constant entries that place the users and the RIS,
        after the gains; none where every flight has the same layout."""
        return []

    def bind(self, scenario: Any, flight: Any) -> None:  # type: ignore[override]
        """Use this flight's (or batch's) ``UserFlight`` from now on: its constant entries,
        the users' rates at a position and the rates S received so far (read, not copied:
        the env updates S in place)."""
        self._gains = flight.gains
        self._rates = flight.observed_rates if flight.batch else flight.observed_shares
        self._S = flight.S

    def constant_features(self) -> tuple[Any, ...]:
        """Entries ``CONSTANT`` of the bound flight (columns of a batch)."""
        gains = self._gains
        return tuple(gains) if isinstance(gains, list) else tuple(gains.T)

    def dynamic_features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        kin = self._kinematics.features(x, y, k)
        S = self._S
        if isinstance(x, float):
            return (*kin, *self._rates(x, y), *[s / (1.0 + s) for s in S])
        rates = self._rates(x, y)
        batch = np.shape(x)
        xp = namespace(x)
        if xp is np:
            head = [np.broadcast_to(np.asarray(v, dtype=np.float64), batch) for v in kin]
        else:
            head = [xp.broadcast_to(v, batch) for v in kin]
        return (*head, *(rates / (1.0 + rates)).T, *(S / (1.0 + S)).T)

    def features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        """All entries, in order, at q[n] = (x, y) with ``k`` slots left."""
        if isinstance(x, float):
            # The single env's hot path in one tuple, ``_Kinematics.features`` inlined on this
            # object's attributes (as ``PaperObservation.features``; a call is a tenth of a step).
            L = self._L
            to_F = sqrt((x - self._x_F) ** 2 + (y - self._y_F) ** 2)
            return (
                (x - self._c_x) / L,
                (y - self._c_y) / L,
                k / self._N,
                (k * self._D - to_F) / L,
                *self._gains,
                *self._rates(x, y),
                *[s / (1.0 + s) for s in self._S],
            )
        dynamic = self.dynamic_features(x, y, k)
        return (*dynamic[:4], *self.constant_features(), *dynamic[4:])


class RandomUsersObservation(MultiUserObservation):
    """The observation of ``RisUavMultiUserRandom-v0``, ``Box(6 + 7 U,)`` float32: that of
    ``MultiUserObservation`` with the layout after the users' gains (entries 4+3U .. 5+5U),
    so that one policy can serve any layout.

    | Index           | Observation                                  | Unit |
    |-----------------|----------------------------------------------|------|
    | 4+3U .. 3+4U    | (x_k - c_x) / L, user k's position           | -    |
    | 4+4U .. 3+5U    | (y_k - c_y) / L                              | -    |
    | 4+5U, 5+5U      | (x_R - c_x) / L, z_R / z_U, the RIS           | -    |
    | 6+5U .. 5+7U    | r_k and S_k as in ``MultiUserObservation``    | -    |

    Each entry's bounds are those of its range (``RandomUsers``), so every layout the
    sampler draws or a reset pins lies in the Box.
    """

    backends = BACKENDS

    def __init__(self, scenario: Scenario, U: int, ranges: InstanceRanges) -> None:
        self._ranges = ranges
        super().__init__(scenario, U)

    def layout_entries(self, scenario: Scenario) -> list[tuple[str, tuple[float, float]]]:
        L = self._kinematics.L
        c_x, c_y = centre(scenario)
        r = self._ranges

        def rel(bound: tuple[float, float], c: float) -> tuple[float, float]:
            return (bound[0] - c) / L, (bound[1] - c) / L

        return [
            *((f"user_x_{k}", rel(r.x_G, c_x)) for k in range(self.U)),
            *((f"user_y_{k}", rel(r.y_G, c_y)) for k in range(self.U)),
            ("ris_x", rel(r.x_R, c_x)),
            ("ris_height", (r.z_R[0] / scenario.z_U, r.z_R[1] / scenario.z_U)),
        ]

    def link_entries(
        self, scenarios: Sequence[Scenario], users: NDArray, c_A: Any, c_B: Any, A: Any, B: Any
    ) -> NDArray:
        """``MultiUserObservation``'s constant entries of one flight, then its layout."""
        gains = super().link_entries(scenarios, users, c_A, c_B, A, B)
        sc = scenarios[0]
        L = self._kinematics.L
        c_x, c_y = self._kinematics.c_x, self._kinematics.c_y
        xp = namespace(gains, users, sc.w_R[0], sc.z_R)
        ris = xp.stack([xp.asarray((sc.w_R[0] - c_x) / L), xp.asarray(sc.z_R / sc.z_U)])
        return xp.concatenate([gains, (users[:, 0] - c_x) / L, (users[:, 1] - c_y) / L, ris])


def multiuser_instance(base: Scenario, users: Any = None) -> UsersInstance:
    """The paper's scenario with U users (``DEFAULT_USERS`` by default): ``RisUavMultiUser-v0``."""
    return UsersInstance(base, users)


def multiuser_observation(sampler: Any) -> MultiUserObservation:
    return MultiUserObservation(sampler.base, sampler.U)


def random_users_observation(sampler: Any) -> RandomUsersObservation:
    return RandomUsersObservation(sampler.base, sampler.U, sampler.ranges)


register_sampler("users", multiuser_instance)
register_sampler("random-users", random_users)
register_observation("users", multiuser_observation)
register_observation("random-users", random_users_observation)
