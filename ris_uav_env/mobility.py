"""Moving ground users: a user-motion part of a setting, and the per-slot links it gives.

The paper's user stands still and its small-scale fading is drawn once per flight. Here each
user k follows a path w_k[n] (n = 1..N) inside a rectangular region, and the geometry follows
it every slot: d_UG[n] (eq. 2), the R-G path loss and the LoS angle phi_RG[n] of eq. (4) at
w_k[n]. The small-scale parts, h_tilde (eq. 2) and the NLoS vector of eq. (4), evolve by a
Gauss-Markov AR(1) with per-slot correlation ``fading_corr`` (1: frozen, as drawn):

    h[n+1] = fading_corr h[n] + sqrt(1 - fading_corr^2) w[n],  w[n] ~ CN(0, 1) (CN(0, I) for the NLoS).

With the optimal phases (eq. 12) slot n's SNR is eq. (13) with that slot's gains
A[n] = sqrt(rho) |h_tilde[n]|, B[n] = sqrt(rho) sum_i |h_RG,i[n]| and distances.

Motion models (``user_speed`` v in m/s, slot ``delta_t``):

* ``"gauss_markov"``: v[n] = a v[n-1] + sqrt(1 - a^2) sigma w[n], w[n] ~ N(0, I_2), with memory
  a = ``motion_memory`` and sigma = v sqrt(2 / pi), so the stationary mean speed E|v[n]| is v
  (the speed is Rayleigh); v[1] is drawn from the stationary law, and a speed above
  ``SPEED_CAP`` v is scaled back to it. w[n+1] = w[n] + v[n+1] delta_t.
* ``"random_waypoint"``: fly at speed v towards a waypoint uniform in the region; on arrival
  (the slot it lies within v delta_t) stop on it and draw the next.

Both reflect at the region's edges (the position is mirrored, the velocity component
flipped). The path is drawn at reset from the env's generator, after everything today's
envs draw (instance, channels, phase state), user after user, then the fading innovations
(only with ``fading_corr < 1``): with ``user_speed = 0`` and ``fading_corr = 1`` nothing is
drawn and the env is today's, step for step. What a user observes of a user is its current
position and velocity (the backward difference (w[n] - w[n-1]) / delta_t, 0 in slot 1), never
its future.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ris_uav_env._xp import hypot, namespace
from ris_uav_env.channel import Channel, _cn, gains_of, rg_channel, rg_nlos
from ris_uav_env.multiuser import user_rates
from ris_uav_env.observation import FlightConstants, centre, channel_features, length_scale
from ris_uav_env.phases import _snr_aligned_at
from ris_uav_env.scenario import Scenario, ScenarioBatch
from ris_uav_env.validation import positions

MOTION_MODELS = ("gauss_markov", "random_waypoint")
MOTION_ARGUMENTS = ("user_speed", "user_motion", "motion_memory", "user_region", "fading_corr")
"""The env keyword arguments of the user motion (``UserMotion``'s fields)."""
DEFAULT_REGION = ((-400.0, 400.0), (-100.0, 150.0))
"""The users' region (x, y ranges in m): the user ranges of ``RisUavRandom-v0``."""
SPEED_CAP = 4.0
"""A Gauss-Markov user's speed is at most ``SPEED_CAP`` times its mean speed (the Rayleigh tail
beyond is scaled back: P(|v| > 4 v-bar) = exp(-4 pi) ~ 3e-6)."""


@dataclass(frozen=True)
class UserMotion:
    """How the users move and how their small-scale fading evolves (the env keyword arguments
    ``MOTION_ARGUMENTS``).

    Attributes:
        user_speed: mean speed of each user, m/s (0: the paper's fixed users).
        user_motion: one of ``MOTION_MODELS``.
        motion_memory: a of the Gauss-Markov model per slot, in [0, 1) (0: a fresh velocity
            every slot).
        user_region: ((x_lo, x_hi), (y_lo, y_hi)) in m; the users stay inside it.
        fading_corr: per-slot correlation of h_tilde and of the R-G NLoS vector, in [0, 1]
            (1: drawn once per flight, the paper).
    """

    user_speed: float = 0.0
    user_motion: str = "gauss_markov"
    motion_memory: float = 0.9
    user_region: tuple[tuple[float, float], tuple[float, float]] = DEFAULT_REGION
    fading_corr: float = 1.0

    def __post_init__(self) -> None:
        speed = _number("user_speed", self.user_speed)
        if speed < 0:
            raise ValueError(f"user_speed = {self.user_speed!r}: expected a speed >= 0 in m/s")
        if self.user_motion not in MOTION_MODELS:
            raise ValueError(f"user_motion = {self.user_motion!r}: expected one of {', '.join(MOTION_MODELS)}")
        memory = _number("motion_memory", self.motion_memory)
        if not 0.0 <= memory < 1.0:
            raise ValueError(f"motion_memory = {self.motion_memory!r}: expected 0 <= a < 1")
        corr = _number("fading_corr", self.fading_corr)
        if not 0.0 <= corr <= 1.0:
            raise ValueError(f"fading_corr = {self.fading_corr!r}: expected a correlation in [0, 1]")
        try:
            (x_lo, x_hi), (y_lo, y_hi) = ((float(a), float(b)) for a, b in self.user_region)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"user_region = {self.user_region!r}: expected ((x_lo, x_hi), (y_lo, y_hi)) in m") from exc
        if not all(map(math.isfinite, (x_lo, x_hi, y_lo, y_hi))) or x_lo >= x_hi or y_lo >= y_hi:
            raise ValueError(f"user_region = {self.user_region!r}: expected finite lo < hi on both axes")
        object.__setattr__(self, "user_speed", speed)
        object.__setattr__(self, "motion_memory", memory)
        object.__setattr__(self, "fading_corr", corr)
        object.__setattr__(self, "user_region", ((x_lo, x_hi), (y_lo, y_hi)))

    @property
    def moving(self) -> bool:
        """Whether the users move (and the observation carries their positions and velocities)."""
        return self.user_speed > 0.0

    @property
    def active(self) -> bool:
        """Whether anything changes from slot to slot (users or fading)."""
        return self.moving or self.fading_corr < 1.0

    @property
    def speed_bound(self) -> float:
        """The largest speed a user reaches, m/s (``SPEED_CAP`` times the mean for Gauss-Markov)."""
        return self.user_speed * (SPEED_CAP if self.user_motion == "gauss_markov" else 1.0)

    def inside(self, points: NDArray[np.float64]) -> bool:
        (x_lo, x_hi), (y_lo, y_hi) = self.user_region
        x, y = points[..., 0], points[..., 1]
        return bool(np.all((x_lo <= x) & (x <= x_hi) & (y_lo <= y) & (y <= y_hi)))


def _number(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} = {value!r}: expected a real number")
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value!r}: expected a finite number")
    return float(value)


def split_motion(kwargs: Mapping[str, Any]) -> tuple[UserMotion, dict[str, Any]]:
    """The ``UserMotion`` of an env's keyword arguments, and the other arguments."""
    motion = UserMotion(**{k: v for k, v in kwargs.items() if k in MOTION_ARGUMENTS})
    return motion, {k: v for k, v in kwargs.items() if k not in MOTION_ARGUMENTS}


# ----------------------------------------------------------------- motion models
# One slot of each model is a function of arrays (``_xp``): the NumPy paths below loop over it,
# and ``ris_uav_env.functional`` scans it under ``jax.lax.scan``.
def reflect(p: Any, v: Any, lo: Any, hi: Any) -> tuple[Any, Any]:
    """``p`` mirrored into [lo, hi] per axis, and ``v`` with the crossed components flipped."""
    xp = namespace(p, v)
    below = p < lo
    above = p > hi
    p = xp.where(below, 2 * lo - p, xp.where(above, 2 * hi - p, p))
    v = xp.where(below | above, -v, v)
    return xp.clip(p, lo, hi), v  # a step longer than the region (never with its sizes)


def gauss_markov_step(motion: UserMotion, delta_t: float, p: Any, v: Any, noise: Any) -> tuple[Any, Any]:
    """Slot n of the Gauss-Markov model from w[n-1] = ``p`` and v[n-1] = ``v`` (m, m/s, (..., 2)) and the
    innovation ``noise`` ~ N(0, I_2): v[n] (capped at ``speed_bound``) and w[n] = w[n-1] + v[n] delta_t,
    reflected into the region."""
    xp = namespace(p, v, noise)
    a = motion.motion_memory
    sigma = motion.user_speed * math.sqrt(2.0 / math.pi)
    cap = motion.speed_bound
    v = a * v + math.sqrt(1.0 - a * a) * sigma * noise
    speed = hypot(v[..., 0], v[..., 1])
    v = v * xp.where(speed > cap, cap / xp.maximum(speed, cap), 1.0)[..., None]
    lo, hi = (xp.asarray(r) for r in zip(*motion.user_region, strict=True))
    return reflect(p + v * delta_t, v, lo, hi)


def waypoint_step(motion: UserMotion, delta_t: float, p: Any, target: Any) -> tuple[Any, Any]:
    """Slot n of the random-waypoint model from w[n-1] = ``p`` (m, (..., 2)): ``user_speed`` delta_t
    towards ``target``, or onto it where it lies within that step; returns w[n] and whether it
    arrived (the caller then draws the next waypoint)."""
    xp = namespace(p, target)
    step = motion.user_speed * delta_t
    gap = target - p
    distance = hypot(gap[..., 0], gap[..., 1])
    arrived = xp.asarray(distance <= step)
    ratio = xp.asarray(step / xp.maximum(distance, step))
    return xp.where(arrived[..., None], target, p + gap * ratio[..., None]), arrived


def gauss_markov_path(
    motion: UserMotion, start: NDArray[np.float64], N: int, delta_t: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """One user's positions w[1..N], (N, 2) in m, from ``start`` (the module docstring).
    Draws 2 N normals: v[1] from the stationary law, then one innovation per slot."""
    sigma = motion.user_speed * math.sqrt(2.0 / math.pi)
    noise = rng.standard_normal((N, 2))
    path = np.empty((N, 2))
    p = np.array(start, dtype=float)
    v = sigma * noise[0]
    path[0] = p
    for n in range(1, N):
        p, v = gauss_markov_step(motion, delta_t, p, v, noise[n])
        path[n] = p
    return path


def random_waypoint_path(
    motion: UserMotion, start: NDArray[np.float64], N: int, delta_t: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """One user's positions w[1..N], (N, 2) in m: towards uniform waypoints at ``user_speed``
    (two uniforms per waypoint, drawn when the last one is reached)."""
    (x_lo, x_hi), (y_lo, y_hi) = motion.user_region
    path = np.empty((N, 2))
    p = np.array(start, dtype=float)
    target = np.array([rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi)])
    path[0] = p
    for n in range(1, N):
        p, arrived = waypoint_step(motion, delta_t, p, target)
        if arrived:
            target = np.array([rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi)])
        path[n] = p
    return path


PATHS = {"gauss_markov": gauss_markov_path, "random_waypoint": random_waypoint_path}


def draw_paths(
    motion: UserMotion, starts: NDArray[np.float64], N: int, delta_t: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """The users' positions (N, U, 2) in m from ``starts`` (U, 2), user after user; fixed
    users (``user_speed = 0``) draw nothing."""
    if not motion.moving:
        return np.broadcast_to(starts, (N, *starts.shape)).copy()
    draw = PATHS[motion.user_motion]
    return np.stack([draw(motion, start, N, delta_t, rng) for start in starts], axis=1)


def velocities(path: Any, delta_t: float) -> Any:
    """The observed velocity of each user in each slot, (w[n] - w[n-1]) / delta_t (0 in slot
    1), m/s, the shape of ``path``: what has happened, never the next move."""
    xp = namespace(path)
    return xp.concatenate([xp.zeros_like(path[:1]), xp.diff(path, axis=0) / delta_t])


# ------------------------------------------------------------- per-slot channels
def at_users(scenario: Any, x_G: Any, y_G: Any) -> ScenarioBatch:
    """``scenario`` (a Scenario or a ``ScenarioBatch``) with the user at (x_G, y_G) (floats or
    arrays broadcasting with its other varying fields): a view the physics of ``channel``
    takes in place of a ``Scenario``, so distances and eq. (4) follow the user."""
    if isinstance(scenario, ScenarioBatch):
        view = ScenarioBatch(scenario.base, scenario.num_envs, scenario.varying)
        for name in scenario.varying:
            setattr(view, name, getattr(scenario, name))
    else:
        view = ScenarioBatch(scenario, 1, ())
    view.w_G = (x_G, y_G)
    return view


def evolve_fading(h: NDArray[np.complex128], corr: float, rng: np.random.Generator, N: int) -> NDArray[np.complex128]:
    """The AR(1) of the module docstring from h[1] = ``h`` (...) over N slots: (N, ...).
    With ``corr = 1`` nothing is drawn and every slot keeps ``h``."""
    if corr >= 1.0:
        return np.broadcast_to(h, (N, *h.shape)).copy()
    return fading_along(h, corr, _cn(rng, (N - 1, *h.shape)))


def fading_along(h: Any, corr: float, innovation: Any) -> Any:
    """h[1] = ``h`` (...) and h[n+1] = corr h[n] + sqrt(1 - corr^2) w[n] with the CN(0, 1)
    ``innovation`` w (N - 1, ...): (N, ...), NumPy or JAX (``jax.lax.scan``)."""
    spread = math.sqrt(1.0 - corr * corr)
    if namespace(h, innovation) is not np:
        import jax
        import jax.numpy as jnp

        def slot(h_n: Any, w_n: Any) -> tuple[Any, Any]:
            h_next = corr * h_n + spread * w_n
            return h_next, h_next

        return jnp.concatenate([h[None], jax.lax.scan(slot, h, innovation)[1]])
    out = np.empty((len(innovation) + 1, *h.shape), dtype=np.complex128)
    out[0] = h
    for n in range(1, len(out)):
        out[n] = corr * out[n - 1] + spread * innovation[n - 1]
    return out


@dataclass(frozen=True)
class SlotLinks:
    """What every slot of one flight serves and observes, per user k.

    Attributes:
        path: the users' positions w_k[n], (N, U, 2) in m.
        A, B: eq. (13)'s gains in slot n, (N, U) amplitudes.
        h_abs, g_mean: ``observation.channel_features`` of slot n's channel at w_k[n], (N, U).
        h_tilde, h_rg: the channels themselves, (N, U) and (N, U, M) (not stored by the envs).
    """

    path: NDArray[np.float64]
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    h_abs: NDArray[np.float64]
    g_mean: NDArray[np.float64]
    h_tilde: NDArray[np.complex128]
    h_rg: NDArray[np.complex128]


def slot_links(
    scenario: Scenario,
    starts: NDArray[np.float64],
    channels: tuple[Channel, ...],
    path: NDArray[np.float64],
    fading_corr: float = 1.0,
    rng: np.random.Generator | None = None,
) -> SlotLinks:
    """The per-slot links of users drawn at ``starts`` (U, 2) m with ``channels`` (one each,
    ``channel.draw_channel``'s, at the start) who then follow ``path`` (N, U, 2) m
    (``links_along``); ``rng`` draws h_tilde's innovations, then the NLoS ones, only where
    ``fading_corr < 1``."""
    N = path.shape[0]
    h_tilde = np.array([c.h_tilde for c in channels])
    h_rg = np.stack([c.h_rg for c in channels])
    innovations = None
    if fading_corr < 1.0:
        assert rng is not None, "fading_corr < 1 draws innovations"
        innovations = (_cn(rng, (N - 1, *h_tilde.shape)), _cn(rng, (N - 1, *h_rg.shape)))
    return links_along(scenario, at_users, starts, h_tilde, h_rg, path, fading_corr, innovations)


def links_along(
    scenario: Any,
    view: Any,
    starts: Any,
    h_tilde: Any,
    h_rg: Any,
    path: Any,
    fading_corr: float = 1.0,
    innovations: tuple[Any, Any] | None = None,
) -> SlotLinks:
    """``slot_links`` on arrays (NumPy or JAX): the users' channels h_tilde (U,) and h_RG (U, M)
    at ``starts`` (U, 2) m, and ``path`` (N, U, 2) m. The NLoS part is recovered at the start
    (eq. 4 inverted), evolves with the fading (``fading_along`` with ``innovations``, the CN(0, 1)
    w of h_tilde (N - 1, U) and of the NLoS vector (N - 1, U, M); None: frozen), and eq. (4) is
    evaluated at each slot's position. ``view(scenario, x_G, y_G)`` is the scenario with the
    users at (x_G, y_G) (``at_users``)."""
    N = path.shape[0]
    xp = namespace(h_tilde, h_rg, path)
    nlos = rg_nlos(view(scenario, starts[:, 0], starts[:, 1]), h_rg)
    if innovations is not None:
        h_tilde_n = fading_along(h_tilde, fading_corr, innovations[0])
        nlos_n = fading_along(nlos, fading_corr, innovations[1])
    else:
        h_tilde_n = xp.broadcast_to(h_tilde, (N, *h_tilde.shape))
        nlos_n = xp.broadcast_to(nlos, (N, *nlos.shape))
    here = view(scenario, path[..., 0], path[..., 1])
    h_rg_n = rg_channel(here, nlos_n)
    A, B = gains_of(scenario, h_tilde_n, h_rg_n)
    h_abs, g_mean = channel_features(here, h_tilde_n, h_rg_n)
    return SlotLinks(path, A, B, h_abs, g_mean, xp.asarray(h_tilde_n), h_rg_n)


def check_path(value: Any, N: int, U: int, motion: UserMotion, delta_t: float) -> NDArray[np.float64]:
    """``reset(options={"user_path": value})`` as (N, U, 2) m: (N, 2) for one user or (N, U, 2),
    real, finite and within ``validation.COORDINATE_MAX_M``; where the observation carries the
    users (``user_speed > 0``), inside the region and no faster than ``motion.speed_bound``, so
    it stays in its Box."""
    what = 'options["user_path"]'
    # Real, finite and within COORDINATE_MAX_M: the rules of every backend (``validation``).
    path = positions(value, what, [(N, U, 2)] + ([(N, 2)] if U == 1 else [])).reshape(N, U, 2)
    if motion.moving:
        if not motion.inside(path):
            raise ValueError(f"{what} leaves user_region = {motion.user_region}")
        fastest = float(np.max(np.hypot(*np.moveaxis(np.diff(path, axis=0), -1, 0)), initial=0.0)) / delta_t
        if fastest > motion.speed_bound * (1 + 1e-9):
            raise ValueError(f"{what} moves at {fastest:g} m/s, above the bound {motion.speed_bound:g} m/s")
    return path


# ------------------------------------------------------------------ observation
def with_users(space: spaces.Box, scenario: Scenario, motion: UserMotion, U: int) -> spaces.Box:
    """``space`` with 4 U more entries, per user k: (w_k[n] - c) / L (x, y, as the UAV's
    entries 0-1) and its velocity over the UAV's v_max (x, y), clipped to [-1, 1]: the same
    scale at every user speed, so a policy reads it alike at any speed (a component beyond
    v_max, which the Gauss-Markov tail reaches at 8 m/s and more in a few slots in a thousand,
    is clipped)."""
    L = length_scale(scenario)
    c_x, c_y = centre(scenario)
    (x_lo, x_hi), (y_lo, y_hi) = motion.user_region
    low = [(x_lo - c_x) / L, (y_lo - c_y) / L, -1.0, -1.0] * U
    high = [(x_hi - c_x) / L, (y_hi - c_y) / L, 1.0, 1.0] * U
    return spaces.Box(
        low=np.concatenate([space.low, np.array(low, dtype=space.dtype)]),
        high=np.concatenate([space.high, np.array(high, dtype=space.dtype)]),
        dtype=space.dtype,  # type: ignore[arg-type]
    )


def user_entries(scenario: Any, w: Any, v: Any) -> Any:
    """The observed entries of ``with_users`` from the users' positions ``w`` and velocities ``v``
    (..., U, 2) in m and m/s: (..., 4 U), user after user (x, y, v_x, v_y)."""
    xp = namespace(w, v)
    velocity = xp.clip(v / scenario.v_max, -1.0, 1.0)
    entries = xp.concatenate([(w - xp.asarray(centre(scenario))) / length_scale(scenario), velocity], axis=-1)
    return entries.reshape(*entries.shape[:-2], 4 * entries.shape[-2])


class _UsersNow:
    """What ``multiuser.MultiUserObservation.bind`` reads of a flight, at one slot of moving
    users: its constant entries, the users' rates at a position (eq. 13) and S."""

    def __init__(self, scenario: Any, users: Any, A: Any, B: Any, gains: Any, S: Any, batch: bool) -> None:
        self.gains = gains
        self.S = S
        self.batch = batch  # False: one flight on Python floats, observed through ``observed_shares``
        self.observed_rates = functools.partial(user_rates, scenario, users, A, B)

    def observed_shares(self, x: float, y: float) -> list[float]:
        """One flight's observation entries r_k / (1 + r_k) at q = (x, y) (``UserFlight.observed_shares``)."""
        return [r / (1.0 + r) for r in self.observed_rates(x, y)]


def check_motion(motion: Any, sampler: Any, model: Any) -> None:
    """Raise ``ValueError`` unless the users' motion (``mobility.UserMotion``) fits the setting:
    the optimal phases (eq. 13 per slot), and every user starting inside the region."""
    if not motion.active:
        return
    if model.name != "optimal":
        raise ValueError(
            f"user_speed / fading_corr: moving users are modelled with the optimal phases (eq. 12), not {model.name!r}"
        )
    if sampler.U is not None and sampler.users is None:
        raise ValueError("user_speed / fading_corr: users that move are not modelled on random user layouts yet")
    if not motion.moving:
        return
    if sampler.users is not None:
        starts = np.asarray(sampler.users)
    elif "w_G" in sampler.varying:
        r = sampler.ranges
        starts = np.array([[x, y] for x in r.x_G for y in r.y_G])
    else:
        starts = np.array([sampler.base.w_G])
    if not motion.inside(starts):
        raise ValueError(f"user_region = {motion.user_region}: the users start outside it ({starts.tolist()})")


class MovingUsers:
    """The moving users of K flights (K = 1 in the single env): their per-slot links, stored
    (K, N_max, U, ...), and what the shells read of them each slot.

    ``start`` draws (or installs) one flight's path and fading; ``link(served, n)`` is what
    ``flight.transition`` serves in slot n (the served user's scenario at its position, and
    eq. (13) with that slot's gains); ``bind(n)`` points the observation at slot n;
    ``features(n)`` are the observed positions and velocities. With ``floats`` (the single
    env, K = 1) links and observations are bound on Python floats, as the env's are.
    """

    def __init__(
        self, motion: UserMotion, observer: Any, base: Scenario, K: int, N_max: int, U: int, floats: bool = False
    ) -> None:
        self.motion = motion
        self.floats = floats  # the single env: Python floats (and lists) in and out
        self.observer = observer
        self.base = base
        self.K, self.U = K, U
        self.multi = hasattr(observer, "user_constants")
        self.path = np.zeros((K, N_max, U, 2))
        self.velocity = np.zeros((K, N_max, U, 2))
        self.A = np.zeros((K, N_max, U))
        self.B = np.zeros((K, N_max, U))
        self.h_abs = np.zeros((K, N_max, U))
        self.g_mean = np.zeros((K, N_max, U))
        self.gains = np.zeros((K, N_max, 3 * U)) if self.multi else None
        self.N = np.ones(K, dtype=np.int64)
        self._rows = np.arange(K)
        self._views: dict[str, tuple[Any, ScenarioBatch]] = {}
        self.moved = False
        """Whether the current flights' users move (or fade) slot by slot: they do with a motion,
        or where a reset installed their path (``arm``)."""
        self.width = 4 * U if motion.moving else 0
        """How many observation entries the users add (``with_users``): none for users that stay."""

    def space(self, space: spaces.Box) -> spaces.Box:
        """The observation space with the users' entries (``with_users``), where they are observed."""
        return with_users(space, self.base, self.motion, self.U) if self.width else space

    def arm(self, installed: bool) -> None:
        """Before a reset's flights start: whether their users move (``installed``: a reset option
        gave a path)."""
        self.moved = self.motion.active or installed

    def server(self, fixed: Callable[[Any, Any, Any], tuple[Any, Any]]) -> Callable[[Any, Any, Any], tuple[Any, Any]]:
        """What serves slot n, ``(scenario, served, n) -> (link, snr)``: ``link`` where the users
        move, else ``fixed``, the population's links."""
        return self.link if self.moved else fixed

    def annotate(self, info: dict[str, Any], n: Any, shaped: Callable[[NDArray], NDArray]) -> None:
        """``info["user_position"]``, the users' positions in slot n (m, ``shaped`` as the env
        reports them), where they move."""
        if self.moved:
            w = self.positions(n)
            info["user_position"] = shaped(w[0] if self.floats else w)

    def observed(self, n: Any) -> list[float]:
        """The single env's observed user entries in slot n (``with_users``; none for users that stay)."""
        return self.features(n)[0].tolist() if self.width else []

    def write(self, buffer: NDArray[np.float32], n: Any) -> None:
        """The vector env's observed user entries in slot n, into the last columns of ``buffer``."""
        if self.width:
            buffer[:, -self.width :] = self.features(n)

    def paths(self, rows: Any, N: Any, starts: Any) -> list[NDArray[np.float64]]:
        """The users' positions w[1..N_i] of flights ``rows`` (each (N_i, U, 2), m): their paths,
        or ``starts[j]`` (U, 2) in every slot where they stay."""
        if self.moved:
            return [self.path[i, : self.N[i]].copy() for i in rows]
        return [np.broadcast_to(w, (N_i, *np.shape(w))).copy() for w, N_i in zip(starts, N, strict=True)]

    def start(
        self,
        i: int,
        scenario: Scenario,
        starts: NDArray[np.float64],
        channels: tuple[Channel, ...],
        rng: np.random.Generator,
        installed: NDArray[np.float64] | None = None,
    ) -> None:
        """Flight i's users: drawn from ``rng`` (after the flight's other draws), or ``installed``
        (the path is still drawn, so the fading draws do not depend on the option). Nothing is
        drawn where the users stay (``arm``)."""
        if not self.moved:
            return
        N = scenario.N
        path = draw_paths(self.motion, starts, N, scenario.delta_t, rng)
        if installed is not None:
            path = installed
        links = slot_links(scenario, starts, channels, path, self.motion.fading_corr, rng)
        self.N[i] = N
        self.path[i, :N] = path
        self.velocity[i, :N] = velocities(path, scenario.delta_t)
        self.A[i, :N], self.B[i, :N] = links.A, links.B
        self.h_abs[i, :N], self.g_mean[i, :N] = links.h_abs, links.g_mean
        if self.gains is not None:
            per_user = [at_users(scenario, path[:, k, 0], path[:, k, 1]) for k in range(self.U)]
            self.gains[i, :N] = self.observer.user_constants(
                per_user, path, links.h_tilde, links.h_rg, links.A, links.B
            )

    def start_rows(self, rows: NDArray[np.intp], population: Any, rngs: list[Any], paths: list[Any] | None) -> None:
        """``start`` for flights ``rows`` of the vector env (``paths[j]`` row j's installed path,
        or None), from each flight's own stream; nothing where the users stay."""
        if not self.moved:
            return
        for j, i in enumerate(rows.tolist()):
            instance, starts, channels = population.user_start(i)
            self.start(i, instance, starts, channels, rngs[i], None if paths is None else paths[j])

    def _index(self, n: Any) -> NDArray[np.int64]:
        """Slot n (1-based; an int or (K,)) as a row index, the last slot once a flight has ended."""
        return np.minimum(np.broadcast_to(n, (self.K,)), self.N) - 1

    def link(self, scenario: Any, served: Any, n: Any) -> tuple[Any, Any]:
        """The served user's scenario at its slot-n position, and eq. (13) with its slot-n gains."""
        j = self._index(n)
        k = np.zeros(self.K, dtype=np.int64) if served is None else np.broadcast_to(served, (self.K,))
        rows = self._rows
        w = self.path[rows, j, k]
        A, B = self.A[rows, j, k], self.B[rows, j, k]
        if self.floats:
            view = self._view("link", scenario, float(w[0, 0]), float(w[0, 1]))
            return view, functools.partial(_snr_aligned_at, view, float(A[0]), float(B[0]))
        view = self._view("link", scenario, w[:, 0], w[:, 1])
        return view, functools.partial(_snr_aligned_at, view, A, B)

    def _view(self, use: str, scenario: Any, x_G: Any, y_G: Any) -> ScenarioBatch:
        """``at_users(scenario, x_G, y_G)``, one view per use (the link of a slot, the observation)
        kept for the flight and moved to the users (building one is a tenth of a step)."""
        kept = self._views.get(use)
        if kept is None or kept[0] is not scenario:
            kept = self._views[use] = (scenario, at_users(scenario, x_G, y_G))
        view = kept[1]
        view.w_G = (x_G, y_G)
        return view

    def bind(self, scenario: Any, n: Any, S: Any = None, then: Callable[[], None] | None = None) -> None:
        """Point the observation at slot n: the users' channels and positions then (where they
        move), and call ``then`` (the vector env rewrites its constant entries)."""
        if not self.moved:
            return
        self._bind(scenario, n, S)
        if then is not None:
            then()

    def _bind(self, scenario: Any, n: Any, S: Any) -> None:
        j = self._index(n)
        rows = self._rows
        single = self.floats
        if self.multi:
            users, A, B, gains = self.path[rows, j], self.A[rows, j], self.B[rows, j], self.gains[rows, j]  # type: ignore[index]
            if single:
                users, A, B, gains = users[0].tolist(), A[0].tolist(), B[0].tolist(), gains[0].tolist()
            self.observer.bind(self.base, _UsersNow(self.base, users, A, B, gains, S, not single))
            return
        w = self.path[rows, j, 0]
        values = (self.A[rows, j, 0], self.B[rows, j, 0], self.h_abs[rows, j, 0], self.g_mean[rows, j, 0])
        if single:
            view = self._view("observation", scenario, float(w[0, 0]), float(w[0, 1]))
            self.observer.bind(view, FlightConstants(*(float(v[0]) for v in values)))
        else:
            self.observer.bind(self._view("observation", scenario, w[:, 0], w[:, 1]), FlightConstants(*values))

    def positions(self, n: Any) -> NDArray[np.float64]:
        """The users' positions in slot n, (K, U, 2) in m."""
        return self.path[self._rows, self._index(n)]

    def features(self, n: Any) -> NDArray[np.float64]:
        """The observed entries of ``with_users`` in slot n, (K, 4 U)."""
        j = self._index(n)
        rows = self._rows
        return user_entries(self.base, self.path[rows, j], self.velocity[rows, j])
