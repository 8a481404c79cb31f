"""Several UAVs sharing one RIS: the model of ``RisUavMultiUav-v0`` as array functions over the
one-UAV core, and its single-agent Gymnasium env (the PettingZoo env, an optional extra, is
``ris_uav_env.multi_uav_pettingzoo.parallel_env``; the native vector env
``multi_uav_vector.RisUavMultiUavVectorEnv``; the functional JAX backend
``multi_uav_functional.FunctionalMultiUav``, from ``ris_uav_env.functional.make``).

The slot is written once (``fly_slot``), over the array namespace of its inputs and with no branch
on their values: the single-agent and PettingZoo envs fly it at batch 1, the vector env over its
flights, the functional backend under ``jax.jit``.

The setting follows the multi-UAV design of Wu, Zeng and Zhang ("Joint trajectory and
communication design for multi-UAV enabled wireless networks", IEEE TWC 2018: scheduling,
trajectory and collision constraints, max-min) on the RIS downlink of Li et al. (IEEE WCL 2020).

* K rotary-wing UAVs (default 2, at most ``MAX_UAVS`` = 4) at the altitude z_U (m). UAV k flies
  from q0_k to qF_k in N = T / delta_t slots under constraint (1) of the paper, each on its own
  (``motion.move``, the move of ``flight.advance``). The default endpoints are lanes
  ``LANE_SPACING`` = 50 m apart in y, symmetric about the paper's q0 = (-500, 20) m and
  qF = (500, 20) m (``default_endpoints``).
* A minimum separation |q_k[n] - q_j[n]| >= d_min (default 10 m) holds in every slot, enforced by
  a projection after each UAV's own one (``separate``; the proof that it always succeeds is there).
* U ground users (default ``multiuser.DEFAULT_USERS``, U = 4) and one RIS at the paper's
  parameters. The link (UAV k, user u) has its own U-G fading h_tilde_{k,u} (eq. 2); user u's R-G
  channel h_RG,u (eq. 4) and UAV k's U-R link (eq. 3) are shared by the links that use them. The
  random parts are drawn once per flight (``draw_links``).
* Each UAV serves one of the users per slot (TDMA) in its own band: the bands are orthogonal, so
  no link interferes with another. The narrowband RIS has one phase vector per slot for every
  band: it is aligned by eq. (12) to one (UAV, user) link, the RIS link, and every link's SNR is
  eq. (5) under those phases, ``gamma_{k,u}[n] = gamma0 |h_UG,k,u[n] + sum_i c_{k,u,i}[n]
  e^{j theta_i[n]}|^2`` with ``c_{k,u,i} = conj(h_RG,u,i) h_UR,k,i`` (``link_snr``): only the RIS
  link gets eq. (13)'s coherent sum.
* User u's average rate is ``Rbar_u = (1/N) sum_n sum_k a_{k,u}[n] log2(1 + gamma_{k,u}[n])``
  (bps/Hz; a_{k,u}[n] = 1 where UAV k serves u in slot n). The objective is max-min,
  ``min_u Rbar_u`` (Wu, Zeng, Zhang), or ``"sum"``; the reward of slot n is the change of the
  objective of the rates received so far, so the return telescopes to it (``objectives.py``).

``interference=True`` puts all UAVs on one band: each link's rate is that of its SINR,
``gamma_{k,u} / (1 + sum_{j != k} gamma_{j,u})`` under the slot's phases (``link_sinr``).
Only gymnasium and numpy are imported here; ``multi_uav_pettingzoo`` imports PettingZoo.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry
from numpy.typing import NDArray

from ris_uav_env._xp import may_hold, namespace
from ris_uav_env.actions import MoveScheduleAction
from ris_uav_env.channel import (
    Channel,
    ChannelBatch,
    _cn,
    amplitude_with,
    cascade_coefficients,
    gains_of,
    optimal_phases,
    rate,
)
from ris_uav_env.flight import clip_action
from ris_uav_env.motion import move
from ris_uav_env.multiuser import DEFAULT_USERS, check_users, draw_user_channels, user_rates, user_scenarios
from ris_uav_env.objectives import Objective, get_objective
from ris_uav_env.observation import centre
from ris_uav_env.scenario import Scenario, make_scenario
from ris_uav_env.variants import Variant, register_variant

ENV_ID = "RisUavMultiUav-v0"
MAX_UAVS = 4
"""The most UAVs a flight may have."""
LANE_SPACING = 50.0
"""The y spacing of the default lanes q0_k, qF_k, m."""
SEPARATION_MARGIN = 1e-9
"""Relative margin over d_min that a commanded or repaired joint move must keep (m/m), so that
the rounding of later slots (about 1e-13 m a slot) never takes a flight below d_min."""
REPAIR_SWEEPS = 4
"""How many passes over the pairs ``separate`` makes before it falls back."""
OBJECTIVE_NAMES = ("maxmin", "sum")
"""The objectives of several UAVs (``objectives.OBJECTIVES``)."""
_MOVE_SCHEDULE = MoveScheduleAction()
_TINY = 1e-300


# ------------------------------------------------------------------ geometry
def default_endpoints(scenario: Scenario, K: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The default q0_k and qF_k (K, 2) in m: the scenario's q0 and qF shifted in y by
    ``(k - (K - 1) / 2) * LANE_SPACING``, so the lanes are parallel, symmetric about the paper's
    q0 = (-500, 20) m and qF = (500, 20) m, and 50 m apart (K = 2: y = -5 and 45 m)."""
    offsets = (np.arange(K) - 0.5 * (K - 1)) * LANE_SPACING
    q0s = np.column_stack([np.full(K, scenario.q_0[0]), scenario.q_0[1] + offsets])
    qFs = np.column_stack([np.full(K, scenario.q_F[0]), scenario.q_F[1] + offsets])
    q0s.setflags(write=False)
    qFs.setflags(write=False)
    return q0s, qFs


def check_points(name: str, value: Any, K: int) -> NDArray[np.float64]:
    """``value`` as a finite float (K, 2) array of positions in m; ``ValueError`` names ``name``."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a (K, 2) array of positions in m, got {value!r}") from exc
    if array.shape != (K, 2) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be K = {K} finite positions [x, y] in m, shape ({K}, 2), got {array.shape}")
    array.setflags(write=False)
    return array


def pair_distances(q: Any) -> Any:
    """|q_k - q_j| over the pairs k < j of positions q (..., K, 2) in m: (..., K (K - 1) / 2)
    (NumPy or JAX arrays)."""
    i, j = np.triu_indices(q.shape[-2], k=1)
    return namespace(q).hypot(q[..., i, 0] - q[..., j, 0], q[..., i, 1] - q[..., j, 1])


def min_separation(q: NDArray[np.float64]) -> float:
    """The smallest distance between two of the positions q (K, 2), m (inf for one UAV)."""
    d = pair_distances(q)
    return float(d.min()) if d.size else math.inf


def dash_plan(q: Any, q_F: Any, D: float, moves: int) -> Any:
    """Every UAV's dash to its qF: straight at D per slot, then hovering at qF (m).

    Row j (j = 0 .. ``moves``) is where the UAVs at q (..., K, 2) are after j slots of it:
    ``q + min(j D, |qF - q|) (qF - q) / |qF - q|``; shape (..., moves + 1, K, 2) (NumPy or JAX
    arrays). From a position within ``moves * D`` of qF it meets constraint (1) in every slot."""
    xp = namespace(q)
    g = q_F - q
    d = xp.hypot(g[..., 0], g[..., 1])
    u = g / xp.where(d > 0.0, d, 1.0)[..., None]  # a UAV at its qF stays there
    step = xp.minimum(np.arange(moves + 1)[:, None] * D, d[..., None, :])
    return q[..., None, :, :] + step[..., None] * u[..., None, :, :]


def dash_safe_mask(q: Any, q_F: Any, D: float, rows: int, moves: Any, d_min: float) -> Any:
    """Where the dash plans of the UAVs at q (..., K, 2) (``dash_plan``) keep every pair at least
    d_min (1 + ``SEPARATION_MARGIN``) apart in each of their slots 0 .. ``moves`` (the positions q
    included): a bool (...). ``rows`` (a Python int, at least ``moves``) is how many slots are
    planned, so that ``moves`` may be a traced array under JAX; the slots past ``moves`` are masked
    out. A UAV that has arrived hovers at its qF, so slots past the last arrival repeat it."""
    xp = namespace(q, moves)
    gaps = pair_distances(dash_plan(q, q_F, D, rows))  # (..., rows + 1, pairs)
    beyond = np.arange(rows + 1) > xp.asarray(moves)[..., None]
    return xp.all((gaps >= d_min * (1.0 + SEPARATION_MARGIN)) | beyond[..., None], axis=(-2, -1))


def dash_safe(q: NDArray[np.float64], q_F: NDArray[np.float64], D: float, moves: int, d_min: float) -> bool:
    """``dash_safe_mask`` of one fleet's positions q (K, 2), planned only until the last UAV
    arrives (after that the UAVs hover at their qF)."""
    g = q_F - q
    arrive = math.ceil(float(np.max(np.hypot(g[:, 0], g[:, 1]))) / D)
    return bool(dash_safe_mask(np.asarray(q), q_F, D, max(0, min(moves, arrive)), moves, d_min))


# ------------------------------------------------------------------ the fleet
@dataclass(frozen=True, eq=False)
class Fleet:
    """One instance of the setting: the scenario, the UAVs' endpoints and the users.

    Attributes:
        scenario: the paper's parameters (its q_0, q_F centre the default lanes; its w_G is not used).
        q0s, qFs: UAV k's start and final positions, (K, 2) m.
        users: the users' positions, (U, 2) m.
        d_min: the minimum separation, m.
        uav_scenarios: UAV k's scenario (q_0 = q0s[k], q_F = qFs[k]), whose constraint (1) it flies.
        user_scenarios: user u's scenario (w_G = users[u]), whose channel (eqs. 2-4) its links use.
        interference: all UAVs on one band, each link's rate by its SINR (``link_sinr``); False:
            orthogonal bands, each link's rate by its SNR.
    """

    scenario: Scenario
    q0s: NDArray[np.float64]
    qFs: NDArray[np.float64]
    users: NDArray[np.float64]
    d_min: float
    uav_scenarios: tuple[Scenario, ...]
    user_scenarios: tuple[Scenario, ...]
    interference: bool = False

    @property
    def K(self) -> int:
        return len(self.q0s)

    @property
    def U(self) -> int:
        return len(self.users)


def make_fleet(
    scenario: Scenario,
    K: int = 2,
    users: Any = None,
    q0s: Any = None,
    qFs: Any = None,
    d_min: float = 10.0,
    interference: bool = False,
) -> Fleet:
    """A validated ``Fleet``: K in 1 .. ``MAX_UAVS``, the users (``multiuser.check_users``, default
    ``DEFAULT_USERS``), q0s and qFs (default ``default_endpoints``), d_min > 0 (m), ``interference``
    a bool.

    Raises:
        ValueError: one line naming the argument: a K out of range, an endpoint that T cannot
            reach (``Scenario``'s own check, per UAV), endpoints closer than d_min, or starts whose
            dash plans (``dash_safe``) would bring two UAVs closer than d_min, from which no
            flight could be guaranteed to keep the separation.
    """
    if isinstance(K, bool) or not isinstance(K, (int, np.integer)) or not 1 <= K <= MAX_UAVS:
        raise ValueError(f"K = {K!r}: expected a whole number of UAVs from 1 to {MAX_UAVS}")
    K = int(K)
    if not isinstance(interference, (bool, np.bool_)):
        raise ValueError(f"interference = {interference!r}: expected True (one band, SINR) or False (orthogonal bands)")
    if isinstance(d_min, bool) or not isinstance(d_min, (int, float, np.integer, np.floating)) or not d_min > 0:
        raise ValueError(f"d_min = {d_min!r}: expected a positive separation in m")
    d_min = float(d_min)
    if not math.isfinite(d_min):
        raise ValueError(f"d_min = {d_min}: must be finite")
    lanes = default_endpoints(scenario, K)
    q0s = lanes[0] if q0s is None else check_points("q0s", q0s, K)
    qFs = lanes[1] if qFs is None else check_points("qFs", qFs, K)
    users = check_users(DEFAULT_USERS if users is None else users)
    uav_scenarios = []
    for k in range(K):
        try:
            uav_scenarios.append(scenario.replace(q_0=tuple(q0s[k]), q_F=tuple(qFs[k])))
        except ValueError as exc:
            raise ValueError(f"UAV {k} (q0s[{k}] = {q0s[k].tolist()}, qFs[{k}] = {qFs[k].tolist()}): {exc}") from None
    for name, points in (("q0s", q0s), ("qFs", qFs)):
        if min_separation(points) < d_min:
            raise ValueError(
                f"{name}: two UAVs are {min_separation(points):.6g} m apart, closer than d_min = {d_min:g} m"
            )
    if not dash_safe(q0s, qFs, scenario.D, scenario.N - 1, d_min):
        raise ValueError(
            f"q0s, qFs: the UAVs' straight dashes from q0s to qFs at v_max pass within d_min = {d_min:g} m of each"
            " other, so the separation could not be guaranteed (multi_uav.separate)"
        )
    stations = user_scenarios(scenario, users)
    return Fleet(scenario, q0s, qFs, users, d_min, tuple(uav_scenarios), stations, bool(interference))


# ------------------------------------------------------------------ the links
def draw_links(fleet: Fleet, rng: np.random.Generator) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """The random parts of one flight's links, drawn once: h_tilde (K, U), the U-G fading of each
    (UAV, user) link (eq. 2), and h_RG (U, M), each user's R-G channel (eq. 4, path loss included).

    The draw order: UAV 0's channel to each user as ``RisUavMultiUser-v0`` draws its one UAV's
    (``multiuser.draw_user_channels``: h_tilde_{0,u}, then h_RG,u's NLoS part, user after user),
    then h_tilde of UAVs 1 .. K-1, row after row."""
    first = draw_user_channels(fleet.user_scenarios, rng)
    h_tilde = np.empty((fleet.K, fleet.U), dtype=np.complex128)
    h_tilde[0] = [c.h_tilde for c in first]
    h_tilde[1:] = _cn(rng, (fleet.K - 1, fleet.U))
    h_rg = np.stack([c.h_rg for c in first])
    return h_tilde, h_rg


def link_coefficients(fleet: Fleet, h_tilde: Any, h_rg: Any, q: Any) -> tuple[Any, Any]:
    """The pieces of eq. (5) of every link at the UAVs' positions q (..., K, 2) m: the direct term
    a0 = h_UG,k,u (..., K, U) (eq. 2) and the cascaded coefficients c_{k,u,i} = conj(h_RG,u,i)
    h_UR,k,i (..., K, U, M) (eqs. 3-4), from ``channel.cascade_coefficients`` user by user.

    The draws h_tilde (..., K, U) and h_RG (..., U, M) have the flights' leading axes (a batch of
    flights) or none (one flight's draws, against q's leading axes of slots, say). NumPy or JAX."""
    xp = namespace(q, h_tilde, h_rg)
    a0, c = [], []
    for u, sc in enumerate(fleet.user_scenarios):
        channel = ChannelBatch(h_tilde[..., u], h_rg[..., u, None, :])
        a0_u, c_u = cascade_coefficients(sc, channel, q[..., 0], q[..., 1])
        a0.append(a0_u)
        c.append(c_u)
    return xp.stack(a0, axis=-1), xp.stack(c, axis=-2)


def ris_phases(fleet: Fleet, h_tilde: Any, h_rg: Any, q: Any, link: tuple[int, int]) -> Any:
    """The RIS phases theta (..., M) rad: eq. (12) for the RIS link ``link = (k, u)``, UAV k at
    q[..., k, :] (q (..., K, 2) m; leading axes: slots, say; one flight's draws h_tilde (K, U),
    h_RG (U, M)) serving user u (``channel.optimal_phases``)."""
    k, u = link
    channel = Channel(h_tilde=complex(h_tilde[k, u]), h_rg=h_rg[u])
    q = np.asarray(q, dtype=np.float64)
    return optimal_phases(fleet.user_scenarios[u], channel, q[..., k, 0], q[..., k, 1])


def _pick(xp: Any, a: Any, index: Any, axis: int) -> Any:
    """The entry of ``a`` at ``index`` (one per flight: a's leading shape) along ``axis`` (-1 or
    -2), that axis dropped."""
    picked = xp.take_along_axis(a, index[(..., *([None] * -axis))], axis=axis)
    return xp.squeeze(picked, axis=axis)


def aligned_phases(fleet: Fleet, h_tilde: Any, h_rg: Any, q: Any, k: Any, u: Any) -> Any:
    """The RIS phases theta (..., M) rad of a batch of flights (draws h_tilde (..., K, U), h_RG
    (..., U, M), positions q (..., K, 2) m): eq. (12) for each flight's RIS link (k, u), two
    (...) int arrays (``channel.optimal_phases``; it reads only the RIS's geometry of the
    scenario, so the base one serves every user). NumPy or JAX, the link traced."""
    xp = namespace(q, h_tilde, k)
    channel = ChannelBatch(_pick(xp, _pick(xp, h_tilde, k, -2), u, -1), _pick(xp, h_rg, u, -2))
    q_k = _pick(xp, q, k, -2)
    return optimal_phases(fleet.scenario, channel, q_k[..., 0], q_k[..., 1])


def link_snr(scenario: Scenario, a0: Any, c: Any, theta: Any) -> Any:
    """Every link's SNR under the phases theta (..., M): gamma0 |a0 + sum_i c_i e^{j theta_i}|^2
    (eq. 5; ``channel.amplitude_with``), linear, (..., K, U) for a0 (..., K, U), c (..., K, U, M)
    (theta broadcast against c: (..., 1, 1, M) for one phase vector per slot)."""
    amplitude = amplitude_with(a0, c, theta)
    return scenario.gamma0 * namespace(amplitude).abs(amplitude) ** 2


def link_sinr(gamma: Any) -> Any:
    """Every link's SINR when all UAVs share one band (``interference=True``):
    gamma_{k,u} / (1 + sum_{j != k} gamma_{j,u}), linear, (..., K, U), from the SNRs gamma (..., K,
    U) of ``link_snr`` under the slot's phases. Every UAV transmits in every slot, so UAV j's
    power reaches user u through the direct link and the RIS whichever user j serves; eq. (5)'s
    gamma0 = P / sigma^2 already normalises each term by the noise, so the noise term is 1."""
    xp = namespace(gamma)
    others = xp.asarray(1.0 - np.eye(gamma.shape[-2]), dtype=gamma.dtype)  # (k, j): j != k
    interference = xp.sum(others[:, :, None] * gamma[..., None, :, :], axis=-2)
    return gamma / (1.0 + interference)


def _rates(fleet: Fleet, a0: Any, c: Any, theta: Any) -> Any:
    """Every link's rate (eq. 6), bps/Hz (..., K, U): of its SNR under the phases theta (orthogonal
    bands), or of its SINR (``link_sinr``) where the fleet's UAVs share one band."""
    gamma = link_snr(fleet.scenario, a0, c, theta)
    return rate(link_sinr(gamma) if fleet.interference else gamma)


def link_rates(fleet: Fleet, h_tilde: Any, h_rg: Any, q: Any, link: tuple[int, int]) -> NDArray[np.float64]:
    """Every link's rate log2(1 + gamma_{k,u}) (eq. 6), bps/Hz (..., K, U), at the positions q
    (..., K, 2) m with the RIS aligned to ``link`` (``ris_phases``): eq. (13) for that link, eq.
    (5) under its phases for the others (their SINR where the UAVs share one band)."""
    a0, c = link_coefficients(fleet, h_tilde, h_rg, q)
    return _rates(fleet, a0, c, ris_phases(fleet, h_tilde, h_rg, q, link)[..., None, None, :])


# ------------------------------------------------------------------ the moves
def _column(xp: Any, a: Any, k: Any, value: Any) -> Any:
    """``a`` (..., K, 2) with UAV k's row replaced by ``value`` (..., 2) (a selection, no arithmetic;
    ``k`` an int or a traced one)."""
    return xp.where((xp.arange(a.shape[-2]) == k)[:, None], value[..., None, :], a)


def _move(D: float, p: Any, a: Any, q_F: Any, reach: Any) -> tuple[Any, Any]:
    """Moves of UAVs from p (..., J, 2) m by the actions a (..., J, 2) (units of D) under constraint
    (1): ``motion.move`` onto disk(p, D) ∩ disk(qF, reach) with each UAV's own qF (J, 2) m, as
    ``flight.advance`` moves one UAV; ``reach`` a scalar or (...). Returns the points (..., J, 2)
    and where the projection onto the reach acted (..., J)."""
    xp = namespace(p, a, q_F)
    shape = p.shape[:-1]
    # ``motion.move`` takes one axis of UAVs: every flight's, flattened.
    flat = [v.reshape(-1) for v in (p[..., 0], p[..., 1], a[..., 0], a[..., 1])]
    q_F = xp.broadcast_to(q_F, p.shape)
    reach = xp.broadcast_to(xp.asarray(reach)[..., None], shape).reshape(-1)
    x, y, hit = move(*flat, D, q_F[..., 0].reshape(-1), q_F[..., 1].reshape(-1), reach)
    return xp.stack([x, y], axis=-1).reshape(p.shape), hit.reshape(shape)


def _reach(xp: Any, N: int, n: Any, D: float) -> Any:
    """(N - n) D: how far from qF a UAV may be after the move of slot n (eq. 1b); at least D, so
    that a flight past its last slot (whose move is discarded) still has a disk to project onto."""
    return xp.maximum(N - n, 1) * D


def own_moves(fleet: Fleet, q: Any, n: Any, a: Any) -> tuple[Any, Any]:
    """Each UAV's move of slot n on its own: q_k[n+1] from q_k[n] = q[..., k, :] and the action
    a[..., k, :] (units of D), under constraint (1) of its scenario (``_move``), for q and a
    (..., K, 2); ``n`` an int or a (...) array. Returns the positions (..., K, 2) m and where the
    projection acted (..., K)."""
    xp = namespace(q, a)
    sc = fleet.scenario
    return _move(sc.D, q, a, xp.asarray(fleet.qFs, dtype=q.dtype), _reach(xp, sc.N, n, sc.D))


SEPARATION_STATUSES = ("commanded", "repaired", "partial", "fallback", "")
"""``separate``'s status codes, by index ("" in slot N, which has no move)."""


def separate(fleet: Fleet, q: Any, z: Any, n: Any) -> tuple[Any, Any]:
    """The joint move of slot n: the UAVs' own moves z (``own_moves``) from q = q[n], made to keep
    the separation, for a batch of flights (q, z (..., K, 2) m; ``n`` an int, or a (...) array under
    JAX, below N). Returns q[n+1] (..., K, 2) m and how it was found, an index into
    ``SEPARATION_STATUSES`` (...):

    * ``"commanded"``: z itself, when it is *safe*: every pair at least d_min (1 + margin) apart
      and the UAVs' dashes from z (``dash_safe_mask``) keeping that in every later slot;
    * ``"repaired"``: otherwise, up to ``REPAIR_SWEEPS`` passes over the pairs k < j closer than
      d_min (1 + 2 margin): both are moved apart along the line through them, each by half the
      shortfall (along q_j[n] - q_k[n] where they coincide), and put back into its own reachable
      set (``_move`` of the repaired point); kept when the result is safe;
    * ``"partial"``: otherwise, the fewest UAVs take the first slot of their dash (``dash_plan``)
      while the others keep their own moves z: the first safe choice, the subsets of the UAVs in
      ``itertools.combinations`` order by size (K <= 4: at most 14 checks);
    * ``"fallback"``: otherwise, every UAV takes the first slot of its dash.

    Each choice is a masked selection over the batch, with no branch on the values (it jits); under
    NumPy the work no flight needs is skipped (``_xp.may_hold``).

    Why the fallback always keeps the separation: the start is safe (``make_fleet`` checks it),
    and every position the env moves to is safe. A commanded, repaired or partial one is checked. The
    fallback from a safe q[n] is slot 1 of the dash plan from q[n], whose remaining slots are the
    dash plan from there, so it is safe again (up to rounding, about 1e-13 m a slot, far inside
    the margin of d_min 1e-9). The dash also keeps constraint (1): it moves at most D, and
    brings each UAV D nearer qF (or onto it), so |q_k[n+1] - qF_k| <= (N - n) D. So d_min and
    constraint (1) hold in every slot, whatever the actions; the price is that the env turns a
    commanded move that would leave the safe set, even one an optimiser could complete.
    """
    xp = namespace(q, z, n)
    sc = fleet.scenario
    D, N, K = sc.D, sc.N, fleet.K
    q_F = xp.asarray(fleet.qFs, dtype=q.dtype)
    moves = N - n - 1  # slots after q[n+1]
    # The dash plans are as long as the slots left: one int in lockstep, the longest under JAX.
    rows = max(moves, 0) if isinstance(n, int) else max(N - 2, 0)

    def safe(points: Any) -> Any:
        return dash_safe_mask(points, q_F, D, rows, moves, fleet.d_min)

    commanded = safe(z)
    status = xp.where(commanded, 0, 3).astype(np.int32)
    result = z
    need = ~commanded
    if K < 2:  # one UAV: nothing to keep apart (its shape, not its values)
        return result, status
    if may_hold(xp, need):
        target = fleet.d_min * (1.0 + 2.0 * SEPARATION_MARGIN)
        reach = _reach(xp, N, n, D)

        def pair(i: Any, j: Any, repaired: Any, need: Any) -> Any:
            """The repair of the pair (i, j) (ints, or traced under JAX) where it is too close."""
            e = repaired[..., j, :] - repaired[..., i, :]
            gap = xp.hypot(e[..., 0], e[..., 1])
            short = need & (gap < target)
            if not may_hold(xp, short):
                return repaired
            e_q = q[..., j, :] - q[..., i, :]  # q[n] is separated, so this is a direction
            coincide = gap <= _TINY
            length = xp.where(coincide, xp.hypot(e_q[..., 0], e_q[..., 1]), gap)
            push = (0.5 * (target - gap))[..., None] * (xp.where(coincide[..., None], e_q, e) / length[..., None])
            # Both put back into their own reachable sets, in one call of ``motion.move``.
            p = xp.stack([q[..., i, :], q[..., j, :]], axis=-2)
            pushed = xp.stack([repaired[..., i, :] - push, repaired[..., j, :] + push], axis=-2)
            moved, _ = _move(D, p, (pushed - p) / D, xp.stack([q_F[i], q_F[j]]), reach)
            p_i = xp.where(short[..., None], moved[..., 0, :], repaired[..., i, :])
            p_j = xp.where(short[..., None], moved[..., 1, :], repaired[..., j, :])
            return _column(xp, _column(xp, repaired, i, p_i), j, p_j)

        pairs = list(itertools.combinations(range(K), 2))

        def sweep(carry: tuple[Any, Any, Any, Any]) -> tuple[Any, Any, Any, Any]:
            repaired, result, status, need = carry
            if xp is np:
                for i, j in pairs:
                    repaired = pair(i, j, repaired, need)
            else:
                import jax  # under JAX only: one compiled pair, not one per pair

                index = xp.asarray(pairs)
                repaired = jax.lax.fori_loop(
                    0, len(pairs), lambda m, r: pair(index[m, 0], index[m, 1], r, need), repaired
                )
            found = need & safe(repaired)
            result = xp.where(found[..., None, None], repaired, result)
            return repaired, result, xp.where(found, 1, status).astype(np.int32), need & ~found

        carry = (z, result, status, need)
        if xp is np:
            for _ in range(REPAIR_SWEEPS):
                carry = sweep(carry)
                if not carry[3].any():
                    break
        else:
            import jax  # under JAX only: one compiled sweep, not REPAIR_SWEEPS unrolled ones

            carry = jax.lax.fori_loop(0, REPAIR_SWEEPS, lambda _, c: sweep(c), carry)
        _, result, status, need = carry
    if may_hold(xp, need):
        dash = dash_plan(q, q_F, D, 1)[..., 1, :, :]
        # Every subset of the UAVs that dash at once, in ``itertools.combinations`` order by size:
        # the first safe one is taken.
        subsets = [c for size in range(1, K) for c in itertools.combinations(range(K), size)]
        if subsets:
            dashing = np.array([np.isin(np.arange(K), c) for c in subsets])[:, :, None]  # (subsets, K, 1)
            mixed = xp.where(dashing, dash[..., None, :, :], z[..., None, :, :])  # (..., subsets, K, 2)
            ok = dash_safe_mask(mixed, q_F, D, rows, xp.asarray(moves)[..., None], fleet.d_min)
            first = xp.argmax(ok, axis=-1)
            found = need & xp.any(ok, axis=-1)
            chosen = xp.take_along_axis(mixed, first[..., None, None, None], axis=-3)[..., 0, :, :]
            result = xp.where(found[..., None, None], chosen, result)
            status = xp.where(found, 2, status).astype(np.int32)
            need = need & ~found
        result = xp.where(need[..., None, None], dash, result)
    return result, status


# ------------------------------------------------------------------ actions
def action_size(U: int) -> int:
    """Entries of one UAV's action: the move (2, units of D), one score per user (U), one bid (1)."""
    return 3 + U


def decode(a: Any, U: int) -> tuple[Any, Any, Any]:
    """The K UAVs' actions a (..., K, 3 + U), clipped to [-1, 1]: their moves (..., K, 2) in units
    of D, the user each serves (..., K) (the argmax of its scores, ``actions.MoveScheduleAction``:
    the lowest index on a tie) and the UAV whose link the RIS is aligned to (...) (the highest bid,
    the lowest index on a tie). NumPy or JAX."""
    xp = namespace(a)
    a_x, a_y, served = _MOVE_SCHEDULE.select(a[..., : 2 + U])
    return xp.stack([a_x, a_y], axis=-1), served, xp.argmax(a[..., 2 + U], axis=-1)


# ------------------------------------------------------------------ one slot
class Slot(NamedTuple):
    """What ``fly_slot`` returns for slot n of a batch of flights (leading axes ...).

    Attributes:
        rates: every link's rate at q[n] under the slot's phases, bps/Hz (..., K, U).
        served: the user each UAV served, (..., K).
        link_uav, link_user: the RIS link (UAV, user), (...) each.
        reward: f(S[n]) - f(S[n-1]) of the objective f, bps/Hz (...).
        S: what each user has received after the slot, bps/Hz (..., U).
        q: q[n+1] (..., K, 2) m (q[n] after slot N).
        projected: where a UAV's own projection (constraint 1) acted, (..., K).
        separation: ``separate``'s status, an index into ``SEPARATION_STATUSES`` (...) (4 in slot N).
    """

    rates: Any
    served: Any
    link_uav: Any
    link_user: Any
    reward: Any
    S: Any
    q: Any
    projected: Any
    separation: Any


def fly_slot(
    fleet: Fleet,
    objective: Objective,
    h_tilde: Any,
    h_rg: Any,
    q: Any,
    n: Any,
    S: Any,
    moves: Any,
    served: Any,
    link_uav: Any,
) -> Slot:
    """Slot n of a batch of flights, the one step of every backend (the single-agent and PettingZoo
    envs at batch 1, the vector env over its flights, the functional backend under JAX): serve at
    q[n] (UAV k serves user served[..., k]; the RIS aligned by eq. (12) to UAV link_uav's link, the
    other links under its phases, eq. 5), credit the users, then move the UAVs by ``moves`` (units
    of D; ``own_moves``, then ``separate``).

    Arrays (NumPy or JAX) with the flights' leading axes: draws h_tilde (..., K, U), h_RG (..., U,
    M), q (..., K, 2) m, S (..., U) bps/Hz (what each user has received before the slot), moves
    (..., K, 2), served (..., K) and link_uav (...) ints; ``n`` an int (flights in lockstep) or a
    (...) array (traced). Pure: nothing is changed. A flight past slot N keeps its place."""
    xp = namespace(q, h_tilde, moves, n)
    N = fleet.scenario.N
    link_user = _pick(xp, served, link_uav, -1)
    a0, c = link_coefficients(fleet, h_tilde, h_rg, q)
    theta = aligned_phases(fleet, h_tilde, h_rg, q, link_uav, link_user)
    rates = _rates(fleet, a0, c, theta[..., None, None, :])
    # User u receives the rate of each UAV that serves it (of its SNR, or of its SINR on one band).
    own = _pick(xp, rates, served, -1)  # (..., K)
    serves = served[..., None] == np.arange(fleet.U)  # (..., K, U)
    S_next = S + xp.sum(xp.where(serves, own[..., None], 0.0), axis=-2) / N
    reward = objective.value(S_next) - objective.value(S)
    last = n == N
    if isinstance(last, (bool, np.bool_)) and last:  # flights in lockstep: slot N has no move
        none = xp.zeros(served.shape, dtype=bool)
        return Slot(rates, served, link_uav, link_user, reward, S_next, q, none, xp.full(link_uav.shape, 4))
    z, projected = own_moves(fleet, q, n, moves)
    q_next, status = separate(fleet, q, z, n)
    # A traced slot index: a flight past its last slot keeps its place.
    q_next = xp.where(xp.asarray(last)[..., None, None], q, q_next)
    projected = projected & ~xp.asarray(last)[..., None]
    status = xp.where(last, 4, status)
    return Slot(rates, served, link_uav, link_user, reward, S_next, q_next, projected, status)


# ------------------------------------------------------------------ one flight
@dataclass(frozen=True)
class SlotResult:
    """What ``MultiUavFlight.step`` returns for slot n.

    Attributes:
        n: the slot served.
        rates: every link's rate at q[n] under the slot's phases, bps/Hz (K, U).
        served: the user each UAV served, (K,).
        link: the RIS link (UAV, user).
        reward: f(S[n]) - f(S[n-1]) of the objective f, bps/Hz.
        projected: where a UAV's own projection (constraint 1) acted.
        separation: ``separate``'s status ("commanded", "repaired", "partial", "fallback"); "" in slot N.
        positions: q[n], (K, 2) m.
    """

    n: int
    rates: NDArray[np.float64]
    served: NDArray[np.int64]
    link: tuple[int, int]
    reward: float
    projected: tuple[bool, ...]
    separation: str
    positions: NDArray[np.float64]


class MultiUavFlight:
    """The state of one flight of ``fleet`` (positions, slot, received rates) and its step, the
    batch of one of ``fly_slot``: the state the Gymnasium env and the PettingZoo env are shells of."""

    def __init__(
        self, fleet: Fleet, objective: Objective, h_tilde: NDArray[np.complex128], h_rg: NDArray[np.complex128]
    ) -> None:
        self.fleet = fleet
        self.objective = objective
        self.h_tilde, self.h_rg = h_tilde, h_rg
        sc = fleet.scenario
        A, B = gains_of(sc, h_tilde, h_rg[None])  # eq. (13): A (K, U), B (1, U)
        self.A, self.B = A, B[0]
        self.N = sc.N
        self.n = 1
        self.q = np.array(fleet.q0s, dtype=np.float64)
        self.S = np.zeros(fleet.U)
        """S_u[n] = (1/N) sum_{m<n} sum_k a_{k,u}[m] R_{k,u}[m], bps/Hz."""
        self.path = [self.q.copy()]
        self.schedule: list[NDArray] = []
        self.links: list[tuple[int, int]] = []

    @property
    def done(self) -> bool:
        return self.n > self.N

    def aligned_rates(self) -> NDArray[np.float64]:
        """Each link's rate if the RIS were aligned to it at q[n] (eq. 13; ``multiuser.user_rates``),
        bps/Hz (K, U): what the observation shows of the channel."""
        return aligned_rates(self.fleet, self.A, self.B, self.q)

    def step(self, moves: Any, served: Any, link_uav: Any) -> SlotResult:
        """Serve slot n at q[n] (UAV k serves user served[k]; the RIS aligned to UAV link_uav's
        link), credit the users, then move the UAVs by ``moves`` (K, 2), units of D (``fly_slot``)."""
        n = self.n
        served = np.asarray(served)
        slot = fly_slot(
            *(self.fleet, self.objective, self.h_tilde[None], self.h_rg[None], self.q[None], n, self.S[None]),
            *(np.asarray(moves, dtype=np.float64)[None], served[None], np.asarray([link_uav])),
        )
        positions = self.q
        link = (int(link_uav), int(served[link_uav]))
        self.S = slot.S[0]
        self.schedule.append(served.copy())
        self.links.append(link)
        if n < self.N:
            self.q = slot.q[0]
            self.path.append(self.q.copy())
        self.n = n + 1
        projected = tuple(bool(v) for v in slot.projected[0])
        status = SEPARATION_STATUSES[int(slot.separation[0])]
        return SlotResult(n, slot.rates[0], served, link, float(slot.reward[0]), projected, status, positions)

    def summary(self) -> dict[str, Any]:
        """The flight's trajectory (K, N, 2) m, schedule (N, K), RIS links (N, 2), users' average
        rates Rbar_u (U,) bps/Hz and the objective f(Rbar), bps/Hz."""
        return {
            "trajectory": np.stack(self.path, axis=1),
            "schedule": np.array(self.schedule),
            "ris_links": np.array(self.links),
            "user_rates": self.S.copy(),
            "objective": float(self.objective.value(self.S)),
        }


def aligned_rates(fleet: Fleet, A: Any, B: Any, q: Any) -> Any:
    """Each link's rate if the RIS were aligned to it alone (eq. 13; ``multiuser.user_rates``),
    bps/Hz (..., K, U), at q (..., K, 2) m from eq. (13)'s gains A (..., K, U) and B (..., U)."""
    return user_rates(fleet.scenario, fleet.users, A, B[..., None, :], q[..., 0], q[..., 1])


# ------------------------------------------------------------------ observations
class MultiUavObservation:
    """The observations of a flight of ``fleet``, all float32 and entries mapped into bounded ranges.

    ``L = |qF - q0| / 2`` and ``c = (q0 + qF) / 2`` of the base scenario (500 m and (0, 20) m in
    the paper), ``kleft = N - n + 1`` the slots left (0 in the terminal observation),
    r_{k,u} the rate of link (k, u) at q_k[n] if the RIS were aligned to it (eq. 13, bps/Hz), S_u
    what user u has received (bps/Hz; the max-min objective is not a sum of per-slot terms, so
    without S the problem would not be Markov).

    Global (``RisUavMultiUav-v0``), ``Box(3K + 1 + KU + 3U,)``:

    | Index                | Observation                                   | Unit |
    |----------------------|-----------------------------------------------|------|
    | 0 .. 2K-1            | (q_k[n] - c) / L, UAV after UAV (x, y)         | -    |
    | 2K .. 3K-1           | (kleft D - \\|q_k[n] - qF_k\\|) / L, slack to qF_k | -  |
    | 3K                   | kleft / N, time left                           | -    |
    | 3K+1 .. 3K+KU        | r_{k,u} / (1 + r_{k,u}), UAV after UAV         | -    |
    | 3K+KU+1 .. 3K+KU+2U  | (w_u - c) / L, the users (x, y)                | -    |
    | 3K+KU+2U+1 ..        | S_u / (1 + S_u)                                | -    |

    Agent k's (``multi_uav_pettingzoo.parallel_env``), ``Box(4 + U + 2 (K - 1) + 3U,)``: (q_k - c) / L (2), its slack,
    the time left, r_{k,u} / (1 + r_{k,u}) (U), the other UAVs' (q_j - c) / L in index order
    (2 (K - 1)), the users (2U) and S_u / (1 + S_u) (U).
    """

    def __init__(self, fleet: Fleet) -> None:
        sc = fleet.scenario
        self.fleet = fleet
        self.c = np.array(centre(sc))
        self.L = 0.5 * sc.span if sc.span > 0 else sc.D
        self.users = ((fleet.users - self.c) / self.L).ravel()
        # Any reachable position lies within N D / 2 + D of the midpoint of its q0_k and qF_k.
        mids = 0.5 * (fleet.q0s + fleet.qFs)
        reach = float(np.max(np.abs(mids - self.c))) + 0.5 * sc.N * sc.D + sc.D
        self._position = (-reach / self.L, reach / self.L)
        self._slack = (-2.0 * sc.D / self.L, sc.N * sc.D / self.L)
        K, U = fleet.K, fleet.U
        user_bound = float(np.max(np.abs(self.users))) + 1.0
        self.global_space = self._box(
            [self._position] * (2 * K) + [self._slack] * K + [(0.0, 1.0)] * (1 + K * U),
            [(-user_bound, user_bound)] * (2 * U) + [(0.0, 1.0)] * U,
        )
        self.agent_space = self._box(
            [self._position] * 2 + [self._slack] + [(0.0, 1.0)] * (1 + U) + [self._position] * (2 * (K - 1)),
            [(-user_bound, user_bound)] * (2 * U) + [(0.0, 1.0)] * U,
        )

    @staticmethod
    def _box(*parts: list[tuple[float, float]]) -> spaces.Box:
        bounds = np.array([b for part in parts for b in part], dtype=np.float64)
        return spaces.Box(bounds[:, 0].astype(np.float32), bounds[:, 1].astype(np.float32), dtype=np.float32)

    def entries(self, q: Any, n: Any, S: Any, A: Any, B: Any) -> tuple[Any, Any, Any, Any, Any]:
        """The observation's dynamic entries of a batch of flights (NumPy or JAX): the positions
        (..., K, 2), slacks (..., K), time left (... or a scalar), the links' aligned shares
        r / (1 + r) (..., K, U) and S / (1 + S) (..., U), from q (..., K, 2) m, the slot ``n`` (an
        int, or (...)), S (..., U) and eq. (13)'s gains A (..., K, U), B (..., U)."""
        xp = namespace(q, S, n)
        fleet = self.fleet
        sc = fleet.scenario
        kleft = xp.maximum(sc.N - n + 1, 0)
        position = (q - self.c) / self.L
        g = q - fleet.qFs
        slack = (xp.asarray(kleft)[..., None] * sc.D - xp.hypot(g[..., 0], g[..., 1])) / self.L
        r = aligned_rates(fleet, A, B, q)
        return position, slack, kleft / sc.N, r / (1.0 + r), S / (1.0 + S)

    def observe(self, q: Any, n: Any, S: Any, A: Any, B: Any) -> Any:
        """The global observations (..., ``global_space`` size) float32 of a batch of flights
        (``entries``' arguments), NumPy or JAX."""
        xp = namespace(q, S, n)
        position, slack, time_left, shares, received = self.entries(q, n, S, A, B)
        batch = received.shape[:-1]
        parts = (
            position.reshape(*batch, -1),
            slack,
            xp.broadcast_to(xp.asarray(time_left, dtype=slack.dtype)[..., None], (*batch, 1)),
            shares.reshape(*batch, -1),
            xp.broadcast_to(xp.asarray(self.users, dtype=slack.dtype), (*batch, len(self.users))),
            received,
        )
        return xp.concatenate(parts, axis=-1).astype(np.float32)

    def _of(self, flight: MultiUavFlight) -> tuple[Any, ...]:
        return flight.q[None], flight.n, flight.S[None], flight.A[None], flight.B[None]

    def global_obs(self, flight: MultiUavFlight) -> NDArray[np.float32]:
        return self.observe(*self._of(flight))[0]

    def agent_obs(self, flight: MultiUavFlight) -> list[NDArray[np.float32]]:
        """Each agent's observation, in UAV order."""
        position, slack, time_left, shares, S = self.entries(*self._of(flight))
        position, slack, shares, S = position[0], slack[0], shares[0], S[0]
        out = []
        for k in range(self.fleet.K):
            others = np.delete(position, k, axis=0).ravel()
            parts = (position[k], [slack[k]], [time_left], shares[k], others, self.users, S)
            out.append(np.concatenate(parts).astype(np.float32))
        return out


# ------------------------------------------------------------------ building
SCENARIO_REFUSED = {
    "w_G": "the users replace it: pass users=",
    "a_max": "the acceleration bound is not modelled for several UAVs yet",
}


def build(
    scenario: Scenario | None = None,
    K: int = 2,
    users: Any = None,
    q0s: Any = None,
    qFs: Any = None,
    d_min: float = 10.0,
    objective: str | Objective = "maxmin",
    interference: bool = False,
    **fields: Any,
) -> tuple[Fleet, Objective]:
    """The fleet and objective of an env made with these keyword arguments (``Scenario`` fields
    for the rest, q_0 and q_F centring the default lanes).

    Raises:
        ValueError: one line naming the argument: an ``interference`` that is not a bool, an
            objective other than ``OBJECTIVE_NAMES``, a ``SCENARIO_REFUSED`` field, or what
            ``make_scenario`` and ``make_fleet`` refuse.
    """
    for name, why in SCENARIO_REFUSED.items():
        if name in fields:
            raise ValueError(f"{name} = {fields[name]!r}: {why}")
    goal = get_objective(objective)
    if goal.name not in OBJECTIVE_NAMES or goal.per_slot or goal.per_joule:
        raise ValueError(f"objective = {goal.name!r}: several UAVs take {', '.join(map(repr, OBJECTIVE_NAMES))}")
    base = make_scenario(scenario, fields)
    return make_fleet(base, K, users, q0s, qFs, d_min, interference), goal


class RisUavMultiUavEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """
    ## Description
    K UAVs (default 2) fly from q0_k to qF_k at altitude z_U over N = T / delta_t slots, each
    serving one of U ground users (default 4) per slot by TDMA in its own band, through one RIS
    whose phases are aligned by eq. (12) to one (UAV, user) link per slot; the other links see
    those phases (eq. 5). The model, its equations and units: ``ris_uav_env.multi_uav``. The
    single-agent view: one agent commands every UAV (SB3 trains it as one Box).

    ## Action Space
    ``Box(-1, 1, (K (3 + U),), float32)``, UAV after UAV, each ``3 + U`` entries:

    | Num (UAV k)          | Action                                          | Unit |
    |----------------------|-------------------------------------------------|------|
    | k (3+U), +1          | x-move / D, y-move / D                           | -    |
    | k (3+U) + 2 .. +1+U  | one score per user: the argmax is served        | -    |
    | k (3+U) + 2 + U      | the bid: the RIS aligns to the highest bidder's link | - |

    A finite action outside the Box is clipped to it (``info["clipped"]``). Each move is then
    ``flight.advance``'s (constraint 1 per UAV; ``info["projected"]``), and the joint move keeps
    the separation d_min (``separate``; ``info["separation"]``). NaN/inf or a wrong shape raises
    ``ValueError``.

    ## Observation Space
    ``MultiUavObservation.global_space``: positions, slacks, time left, the links' aligned
    rates, the users and the rates received so far (the table in ``MultiUavObservation``).

    ## Rewards
    f(S[n]) - f(S[n-1]), f = min (``objective="maxmin"``, default) or sum (``"sum"``) of the users'
    received rates S_u[n] (bps/Hz): the return is f(Rbar) exactly (return scale 1).

    ## Starting State
    The UAVs at q0_k; the links' fading drawn from the reset's seed (``draw_links``).

    ## Episode End
    Terminated after slot N; ``info`` then has ``trajectory`` (K, N, 2) m, ``schedule`` (N, K),
    ``ris_links`` (N, 2), ``user_rates`` (U,) bps/Hz and ``objective``.

    ## Arguments
    ``K`` (1-4), ``users`` ((U, 2) m), ``q0s``, ``qFs`` ((K, 2) m), ``d_min`` (m), ``objective``,
    ``interference`` (one band, SINR; default False: orthogonal bands), ``scenario`` and
    ``Scenario`` fields (``T``, ``M``, ...).

    >>> env = gym.make("RisUavMultiUav-v0", K=3, T=100)

    ## Version History
    * v0: first version (orthogonal bands); then ``interference=True``, the native vector env
      (``gym.make_vec``) and the functional backend (``ris_uav_env.functional.make``), all on
      ``fly_slot``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}
    functional_entry_point: ClassVar[str] = "ris_uav_env.multi_uav_functional:FunctionalMultiUav"
    """The shell ``ris_uav_env.functional.make`` builds for this id (over the same ``fly_slot``)."""

    def __init__(self, variant: str = "multi-uav", render_mode: str | None = None, **kwargs: Any) -> None:
        if variant != "multi-uav":
            raise ValueError(f"variant = {variant!r}: RisUavMultiUavEnv flies the variant 'multi-uav' only")
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: RisUavMultiUav-v0 does not render yet")
        self.fleet, self.objective = build(**kwargs)
        self.observer = MultiUavObservation(self.fleet)
        self.observation_space = self.observer.global_space
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.fleet.K * action_size(self.fleet.U),), dtype=np.float32)
        self.flight: MultiUavFlight | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """A new flight; ``options`` must be None or empty (this env takes none yet)."""
        if options:
            raise ValueError(f"options = {options!r}: RisUavMultiUav-v0 takes no reset options yet")
        super().reset(seed=seed)
        self.flight = start(self.fleet, self.objective, self.np_random)
        return self.observer.global_obs(self.flight), {"slot": 1}

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        flight = self.flight
        if flight is None or flight.done:
            raise RuntimeError("call reset() before step() (and after the last slot)")
        K, U = self.fleet.K, self.fleet.U
        a, clipped = clip_action(action, size=K * action_size(U))
        result = flight.step(*decode(a.reshape(K, action_size(U)), U))
        info = slot_info(result)
        info["clipped"] = bool(clipped)
        if flight.done:
            info.update(flight.summary())
        return self.observer.global_obs(flight), result.reward, flight.done, False, info


def start(fleet: Fleet, objective: Objective, rng: np.random.Generator) -> MultiUavFlight:
    """A new flight of ``fleet``, its links drawn from ``rng`` (``draw_links``)."""
    return MultiUavFlight(fleet, objective, *draw_links(fleet, rng))


def slot_info(result: SlotResult) -> dict[str, Any]:
    """The info of a step, in Python values: ``slot``, ``served`` (K,), ``ris_link`` (UAV, user),
    ``rate`` (each UAV's served link's, bps/Hz), ``positions`` q[n] (m), ``projected`` (per UAV),
    ``separation`` (``separate``'s status; "" in slot N) and ``min_separation`` at q[n] (m)."""
    served = result.served.tolist()
    return {
        "slot": result.n,
        "served": tuple(served),
        "ris_link": result.link,
        "rate": tuple(result.rates[np.arange(len(served)), served].tolist()),
        "positions": tuple(map(tuple, result.positions.tolist())),
        "projected": result.projected,
        "separation": result.separation,
        "min_separation": min_separation(result.positions),
    }


# ------------------------------------------------------------------ registration
def _not_on_single_uav_shells(
    base: Scenario,
    K: int = 2,
    users: Any = None,
    q0s: Any = None,
    qFs: Any = None,
    d_min: float = 10.0,
    interference: bool = False,
) -> Any:
    """The sampler of the variant ``multi-uav``: refuses, because the single-UAV shells
    (``RisUavVectorEnv``, ``functional.FunctionalRisUav``) cannot fly several UAVs; its arguments
    are the env's, so a keyword reaches this refusal rather than an unknown-field one."""
    raise ValueError(
        f"{ENV_ID} (variant 'multi-uav') flies K UAVs on shells of its own over multi_uav.fly_slot: make it with"
        f" gym.make_vec({ENV_ID!r}, ...) or ris_uav_env.functional.make({ENV_ID!r}, ...), not the single-UAV shells"
    )


MULTI_UAV = register_variant(Variant("multi-uav", sampler=_not_on_single_uav_shells, observation="paper"))
if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="ris_uav_env.multi_uav:RisUavMultiUavEnv",
        vector_entry_point="ris_uav_env.multi_uav_vector:RisUavMultiUavVectorEnv",
        kwargs={"variant": MULTI_UAV.name},
    )
