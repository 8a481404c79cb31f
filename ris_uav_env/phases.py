"""RIS phase models: how the phases of each slot are chosen, and the SNR they give.

A phase model is one object in ``PHASE_MODELS``, looked up by name everywhere a phase mode
is accepted: the single and vector envs, ``average_rate``, ``draw_flight`` and the
baselines' ``compare``. An unknown name raises ``ValueError`` in all of them. Adding a
model means subclassing ``PhaseModel`` and calling ``register_phase_model``; nothing else
changes.

Built in:

* ``"optimal"``: eq. (12), every reflected path aligned with the direct one; the SNR is the
  closed form of eq. (13), which needs only the gains A and B.
* ``"random"``: i.i.d. uniform phases on [0, 2 pi), drawn once per flight after the channel
  (the no-passive-beamforming benchmarks HT/NPB and T/NPB); SNR of eq. (5) in full.
* ``"zero"``: every phase 0; SNR of eq. (5).

Parameterised (made by ``make_phase_model`` from the env arguments ``phase_bits``,
``phase_rule``, ``csi_error``, ``csi_refresh``, ``beta_min``, ``beta_phi``, ``beta_alpha`` and
``phase_mode="practical"``; not registered, but ``phase_model`` reads their names back):

* ``DiscretePhases(bits, rule)``: a b-bit RIS, phases in {0, 2 pi / L, ...}, L = 2^b, set by
  the exact discrete maximiser of eq. (5)'s amplitude ("optimal") or by rounding eq. (12)
  ("nearest"); SNR of eq. (5) in full with those phases.
* ``EstimatedCsiPhases(eps, refresh)``: eq. (12) on an estimate of the small-scale fading
  with NMSE eps, one estimate per flight or a fresh one every slot; the agent observes the
  estimate, the reward is the true channel's eq. (5).
* ``PracticalPhases(reflection, bits, csi_error)``: the practical RIS, amplitude beta(theta)
  depending on the phase (``ris_uav_env.practical``), each slot's phases optimal under it
  (continuous or b-bit, on the true channel or the flight's estimate); SNR of eq. (5) with
  the reflection coefficient beta(theta) e^{j theta}.
"""

from __future__ import annotations

import functools
import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env._xp import is_jax, namespace, power, unit_order
from ris_uav_env.channel import (
    Channel,
    ChannelBatch,
    _cn,
    cascade_coefficients,
    cascade_polar,
    check_trajectory,
    distances,
    draw_channel,
    gains_of,
    optimal_phases,
    rate,
    rg_distance,
    snr_aligned,
    snr_full,
)
from ris_uav_env.observation import FlightConstants, flight_constants
from ris_uav_env.practical import PAPER_ALPHA, PAPER_BETA_MIN, PAPER_PHI, Reflection, best_levels, best_phases
from ris_uav_env.registry import BACKENDS, lookup
from ris_uav_env.scenario import Scenario

SnrFunction = Callable[[Any, Any, Any, Any, Any], Any]
"""``snr(x, y, d_UG, d_UR, n)``: the linear SNR of slots n (1-based; an int, or an array
broadcasting with x) at positions (x, y) in m, whose distances d_UG and d_UR (m) the caller
has already computed. Only a model whose state changes from slot to slot reads n."""


class PhaseModel(ABC):
    """How the RIS phases of a slot are set. One instance serves every env and baseline.

    ``state`` is what the model draws once per flight (e.g. the random phase vector), or
    None. In a batch of K flights it is stacked along a leading axis.
    """

    name: str
    """The ``phase_mode`` string that selects this model."""
    needs_state: bool = False
    """Whether ``average_rate`` needs the per-flight state (``draw``'s), e.g. random phases."""
    slotwise: bool = False
    """Whether what the observation reads of the channel changes from slot to slot (a fresh
    channel estimate every slot); the envs then read it from ``slot_constants``."""
    state_per_user: bool = True
    """Where a flight serves several users: whether each user's link has its own state (a
    channel estimate) or one state is the RIS's own, shared by every user (random phases)."""

    def draw(self, scenario: Scenario, rng: np.random.Generator, channel: Channel | None = None) -> Any:
        """The per-flight state, drawn from ``rng`` right after ``channel``; None by default."""
        return None

    def draws(
        self, scenarios: Sequence[Scenario], rngs: Sequence[np.random.Generator], h_tilde: NDArray, h_rg: NDArray
    ) -> list[Any]:
        """``draw`` for each flight j of a batch: ``scenarios[j]`` and ``rngs[j]``, right after its
        channel ``h_tilde[j]``, ``h_rg[j]``. A model that keeps ``draw``'s default draws nothing and
        builds no ``Channel`` per flight (most of a vector env's reset, else)."""
        if type(self).draw is PhaseModel.draw:
            return [None] * len(rngs)
        return [
            self.draw(scenario, rng, Channel(h_tilde=h_tilde[j], h_rg=h_rg[j]))
            for j, (scenario, rng) in enumerate(zip(scenarios, rngs, strict=True))
        ]

    state_option: str | None = None
    """The key of the functional backend's reset options that installs the per-flight state
    (``ris_uav_env.functional``); None where there is no state."""

    def functional_state(self, draw: Any, channel: Any, given: Any) -> Any:
        """The per-flight state under the functional backend: ``given`` (the ``state_option``'s
        value, or None) or drawn by ``draw``, the backend's sampler of one flight (its
        ``uniform(shape, low, high)``, ``cn(shape)`` CN(0, 1), ``real`` / ``complex`` casts, array
        namespace ``xp``, link axes ``links`` ((), or (U,) with several users), ``M``, ``N_max``,
        ``link_scenario`` and ``per_link(f, channel, values)``). The same laws as ``draw``, not
        the same numbers. None by default."""
        return None

    def stack(self, states: list[Any]) -> Any:
        """The states of K flights as one batch state (stacked along a leading axis)."""
        return None if states[0] is None else np.stack(states)

    def slot_constants(self, state: Any, n: Any) -> FlightConstants:
        """What the observation reads of the channel in slot n (``slotwise`` models only)."""
        raise ValueError(f"phase_mode={self.name!r} observes one channel for the whole flight")

    def observed_constants(self, scenario: Any, channel: Any, state: Any) -> FlightConstants:
        """What the observation reads of the channel in slot 1: the ``FlightConstants`` of
        ``observed`` (of one flight, or of a batch sharing ``scenario``)."""
        seen = self.observed(channel, state)
        return flight_constants(scenario, seen.h_tilde, seen.h_rg)

    def state_from_option(self, scenario: Scenario, value: Any) -> Any:
        """The state given by ``reset(options={"theta": value})``; models without one refuse."""
        raise ValueError(f'options["theta"] applies only with phase_mode="random", not {self.name!r}')

    def observed(self, channel: Any, state: Any) -> Any:
        """The channel the agent's observation may read (a ``Channel`` or ``ChannelBatch``):
        the true one by default; a model of imperfect CSI returns its estimate, so that
        nothing in the observation leaks the true channel."""
        return channel

    def require_state(self, scenario: Scenario, state: Any) -> Any:
        """``state`` checked for ``average_rate``; None is fine for stateless models."""
        return state

    @abstractmethod
    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        """Phases theta_i of the slots at (x, y), rad, shape ``x.shape + (M,)``."""

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        """The SNR function of one flight (or a batch: ``channel`` a ``ChannelBatch``).

        Default: eq. (5) with ``phases``. Override when a closed form is faster. A partial of
        a module function, not a closure, so that envs pickle."""
        return functools.partial(_snr_of_phases, self, scenario, channel, state)


def _snr_of_phases(
    model: PhaseModel, scenario: Any, channel: Any, state: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any
) -> Any:
    return snr_full(scenario, channel, x, y, model.phases(scenario, channel, x, y, state))


def _snr_aligned_at(scenario: Any, A: Any, B: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    return snr_aligned(scenario, A, B, d_UG, d_UR)


class OptimalPhases(PhaseModel):
    """Eq. (12): theta_i = arg(h_tilde) + arg(h_RG,i) + 2 pi d/lambda (i-1) phi_UR[n]."""

    backends = BACKENDS

    name = "optimal"

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return optimal_phases(scenario, channel, x, y)

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        # Eq. (13) equals eq. (5) with these phases and costs O(1) per slot instead of O(M).
        A, B = gains_of(scenario, channel.h_tilde, channel.h_rg)
        if np.ndim(A) == 0 and not is_jax(A):
            # Python floats keep the single env on ``math`` speed (see ``_xp``).
            A, B = float(A), float(B)
        return functools.partial(_snr_aligned_at, scenario, A, B)


def real_phases(value: Any, M: int, what: str) -> NDArray[np.float64]:
    """``value`` as a finite real phase vector (M,) in rad; ``ValueError`` names ``what``.

    Only real numbers are phases: a complex value is refused (a float conversion would drop
    its imaginary part without a word), and so are strings and booleans."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a real vector of shape ({M},) in rad") from exc
    if raw.dtype.kind == "c":
        raise ValueError(f"{what} must be real phases in rad, got complex values (the imaginary part would be lost)")
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{what} must be a real vector of shape ({M},) in rad, got dtype {raw.dtype}")
    theta = np.array(raw, dtype=float)
    if theta.shape != (M,) or not np.all(np.isfinite(theta)):
        raise ValueError(f"{what} must be a finite vector of shape ({M},), got shape {theta.shape}")
    return theta


class RandomPhases(PhaseModel):
    """i.i.d. uniform phases on [0, 2 pi), drawn once per flight (the NPB benchmarks), rad."""

    backends = BACKENDS

    name = "random"
    needs_state = True
    state_per_user = False  # one unconfigured RIS, whoever is served

    state_option = "theta"

    def functional_state(self, draw: Any, channel: Any, given: Any) -> Any:
        # ``draw_random_phases``: theta_i ~ U[0, 2 pi), one vector for the flight (the RIS's own,
        # whoever is served: ``state_per_user``).
        if given is not None:
            return draw.real(given)
        return draw.uniform((draw.M,), 0.0, 2 * np.pi)

    def draw(self, scenario: Scenario, rng: np.random.Generator, channel: Channel | None = None) -> NDArray[np.float64]:
        return draw_random_phases(scenario.M, rng)

    def state_from_option(self, scenario: Scenario, value: Any) -> NDArray[np.float64]:
        return real_phases(value, scenario.M, 'options["theta"]')

    def require_state(self, scenario: Scenario, state: Any) -> NDArray[np.float64]:
        if state is None:
            raise ValueError('phase_mode="random" needs the phase vector theta (M,), e.g. from draw_flight')
        return real_phases(state, scenario.M, "theta")

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return namespace(state).broadcast_to(state, (*np.shape(x), scenario.M)) if np.ndim(state) == 1 else state


class ZeroPhases(PhaseModel):
    """Every phase 0 rad: the RIS as an unconfigured reflector."""

    backends = BACKENDS

    name = "zero"

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return namespace(x).zeros((*np.shape(x), scenario.M))


def phase_levels(bits: int) -> int:
    """L = 2^b phase levels of a b-bit RIS."""
    return 1 << bits


def nearest_levels(a0: ArrayLike, c: ArrayLike, L: int) -> NDArray[np.int64]:
    """Level index l_i in 0..L-1 (phase 2 pi l_i / L) nearest to eq. (12)'s phase
    ``arg a0 - arg c_i`` of every element; ``a0`` (...,), ``c`` (..., M) from
    ``channel.cascade_coefficients``."""
    xp = namespace(a0, c)
    u = (xp.angle(a0)[..., None] - xp.angle(c)) * (L / (2 * np.pi)) + 0.5
    return xp.mod(xp.floor(u), L).astype(_index_type(xp))


def _index_type(xp: Any) -> Any:
    """The level indices' integer type: int64 in NumPy, JAX's default int (int32 without x64)."""
    return np.int64 if xp is np else int


# A crossing is taken over the nearest assignment only if it beats it by more than float
# rounding of the running sums, so that "optimal" is never below "nearest" in eq. (5).
_GAIN_RTOL = 1e-12


def optimal_levels(a0: ArrayLike, c: ArrayLike, L: int) -> NDArray[np.int64]:
    """The exact maximiser of ``|a0 + sum_i c_i e^{j 2 pi l_i / L}|`` over the L^M level
    assignments, vectorised over leading axes (``a0`` (...,), ``c`` (..., M)).

    |S| = max_phi Re(e^{-j phi} S), so max_l |S(l)| = max_phi [Re(e^{-j phi} a0) +
    sum_i max_l Re(e^{-j phi} c_i e^{j 2 pi l / L})]: for a fixed direction phi the elements
    separate, each taking the level nearest to phi - arg c_i. That assignment changes only
    where phi crosses one of the M L breakpoints arg c_i + (l + 1/2) 2 pi / L, so sweeping phi
    once around the circle from phi = arg a0 (the "nearest" assignment) and keeping the best
    running sum finds the optimum (the sweep of e.g. Zhang, Shen, Ren et al., "Configuring
    intelligent reflecting surface with performance guarantees: optimal beamforming", IEEE
    JSTSP 2022).
    Element i's crossings lie at offsets (first_i + m) 2 pi / L, first_i in (0, 1], so sorting
    the M values first_i orders all M L crossings (round m, then first_i): O(M log M + M L).
    """
    xp = namespace(a0, c)
    a0 = xp.asarray(a0)
    c = xp.asarray(c)
    M = c.shape[-1]
    u = (xp.angle(a0)[..., None] - xp.angle(c)) * (L / (2 * np.pi)) + 0.5
    f = xp.floor(u)
    l0 = xp.mod(f, L).astype(_index_type(xp))
    first = 1.0 - (u - f)  # offset of element i's first crossing, in units of 2 pi / L
    order = xp.argsort(first, axis=-1)
    powers = np.exp(2j * np.pi * np.arange(L) / L)
    base = xp.take_along_axis(c * xp.asarray(powers)[l0], order, axis=-1)  # c_i e^{j theta_i} at phi = arg a0
    s0 = a0 + xp.sum(base, axis=-1)
    # Crossing m of element i moves it from level l0 + m to l0 + m + 1 (mod L).
    deltas = base[..., None, :] * xp.asarray(powers * (powers[1 % L] - 1.0))[:, None]
    sums = s0[..., None] + xp.cumsum(deltas.reshape(*deltas.shape[:-2], L * M), axis=-1)
    magnitude = xp.abs(sums)
    k = xp.argmax(magnitude, axis=-1)
    better = xp.take_along_axis(magnitude, k[..., None], axis=-1)[..., 0] > xp.abs(s0) * (1 + _GAIN_RTOL)
    # After crossing k = m M + j: every element crossed m times, the first j + 1 once more.
    rounds, j = xp.divmod(k, M)
    crossed = xp.where(better[..., None], rounds[..., None] + (xp.arange(M) <= j[..., None]), 0)
    ranked = xp.mod(xp.take_along_axis(l0, order, axis=-1) + crossed, L)
    if xp is not np:
        return xp.put_along_axis(xp.empty_like(l0), order, ranked, axis=-1, inplace=False)
    levels = np.empty_like(l0)
    np.put_along_axis(levels, order, ranked, axis=-1)
    return levels


def _short(value: float) -> str:
    """``value`` as ``:g`` writes it when that reads back as the same float, else its repr:
    a model's name then names exactly one model (``phase_model`` reads it back)."""
    text = f"{value:g}"
    return text if float(text) == value else repr(value)


MAX_PHASE_BITS = 8
"""The most bits ``phase_bits`` takes. The exact rule sweeps the M L = M 2^b breakpoints of
every slot (``optimal_levels``), so its time and memory grow as 2^b: the vector env holds a
few (K, 2^b, M) complex arrays per step, 16 K 2^b M bytes each, 24 MB at K = 64, M = 90 and
b = 8 but 6 GB at b = 16 (issue 20 measured 87 s a flight and a MemoryError at K = 64 there).
Beyond 8 bits a RIS is continuous for every purpose here: rounding each phase by at most
pi / 256 keeps sinc(pi / 256)^2 = 1 - 5.0e-5 of the received power (the mean loss of
"nearest" over many elements)."""


PHASE_RULES: tuple[str, ...] = ("optimal", "nearest")
CSI_REFRESH: tuple[str, ...] = ("flight", "slot")


class DiscretePhases(PhaseModel):
    """A b-bit RIS: phases in {0, 2 pi / L, ..., 2 pi (L - 1) / L} rad, L = 2^b, per slot.

    ``rule="optimal"`` takes the exact discrete maximiser of eq. (5)'s amplitude
    (``optimal_levels``); ``rule="nearest"`` rounds each eq. (12) phase to the nearest level
    (``nearest_levels``), which is the sweep's starting assignment, so optimal >= nearest on
    every slot. The SNR is eq. (5) in full with the chosen phases, not the closed form (13):
    ``bind`` accumulates eq. (5)'s sum along the sweep without listing the phases, and the
    tests check it against ``channel.snr_full`` with the phases of ``phases``.
    """

    backends = BACKENDS

    def __init__(self, bits: int, rule: str = "optimal") -> None:
        self.bits = int(bits)
        self.rule = rule
        self.L = phase_levels(self.bits)
        self.name = f"{self.bits}-bit {rule}"
        self._levels = optimal_levels if rule == "optimal" else nearest_levels

    def levels(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike) -> NDArray[np.int64]:
        """The chosen level index per slot and element, shape ``x.shape + (M,)``."""
        a0, c = cascade_coefficients(scenario, channel, x, y)
        return self._levels(a0, c, self.L)

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return self.levels(scenario, channel, x, y) * (2 * np.pi / self.L)

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        # Eq. (5)'s amplitude rotated by -arg a0 (arg a0 = arg h_tilde for the whole flight):
        # |a0| + sum_i |c_i| e^{j psi_i}, where psi_i in (-pi/L, pi/L] is what rounding eq. (12)'s
        # phase of element i to its nearest level leaves, 2 pi / L (1/2 - r_i), and r_i the
        # fractional part of u_i = (arg a0 - arg c_i) L / (2 pi) + 1/2 (``nearest_levels``).
        # The per-flight parts are computed here once; ``phases`` gives the same phases
        # explicitly, and the tests check that the two agree with eq. (5).
        magnitude, angle, slope = cascade_polar(scenario, channel)
        xp = namespace(magnitude)
        per_level = self.L / (2 * np.pi)
        # -u_i = -(arg a0 - arg c_i) L / (2 pi) - 1/2 (``nearest_levels``' u_i), whose fractional
        # part is first_i.
        offset = -(xp.angle(channel.h_tilde)[..., None] - angle) * per_level - 0.5
        direct = xp.sqrt(scenario.rho) * xp.abs(channel.h_tilde)
        if np.ndim(direct) == 0 and not is_jax(direct):
            direct = float(direct)
        # Batches build e^{j 2 pi first_i / L} without a complex exp per element (the costliest
        # ufunc at K = 1024): it is e^{j 2 pi offset_i / L} w^i e^{-j 2 pi floor(-u_i) / L} with
        # w = e^{-j 2 pi (d / lambda) phi_UR}, since 2 pi / L * rate_of_u_i = slope_i.
        batch = (
            magnitude * xp.exp(2j * np.pi / self.L * offset),
            complex(-2j * np.pi * scenario.d_over_lambda),
            np.exp(-2j * np.pi * np.arange(self.L) / self.L),
        )
        return functools.partial(
            _snr_discrete,
            self.rule == "optimal",
            scenario,
            direct,
            magnitude,
            offset,
            slope * per_level,
            _sweep_constants(self.L),
            batch,
        )


def _snr_discrete(
    optimal: bool, scenario: Any, direct: Any, magnitude: Any, offset: Any, rate_of_u: Any, sweep: Any,
    batch_parts: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any,
) -> Any:  # fmt: skip
    phi_UR = (scenario.w_R[0] - x) / d_UR
    xp = namespace(phi_UR)
    # JAX (under jit and vmap, one flight's values are 0-d) takes the batch branch.
    batch = isinstance(phi_UR, np.ndarray) or xp is not np
    # first_i = 1 - r_i in units of 2 pi / L: the offset of element i's first crossing
    # (``optimal_levels``); ``offset + rate_of_u phi_UR`` is -u_i.
    minus_u = offset + rate_of_u * (phi_UR[..., None] if batch else phi_UR)
    whole = xp.floor(minus_u)
    first = minus_u - whole  # 5x faster than "% 1.0" on arrays
    # Both sides times d_UR: |c_i| d_UR = magnitude_i is fixed for the flight. Element i's term
    # of the "nearest" assignment is magnitude_i e^{j psi_i} = e^{-j pi / L} u_i with
    # u_i = magnitude_i e^{j 2 pi first_i / L}.
    a = direct * power(d_UG, -0.5 * scenario.kappa) * d_UR
    spin, half_turn, rotation, inverse, gap = sweep
    if batch:
        base, step, unwind = batch_parts
        if xp is np:
            w = np.exp(step * phi_UR)[..., None]
            progression = np.empty(first.shape, dtype=np.complex128)
            progression[..., 0] = 1.0
            progression[..., 1:] = w
            np.cumprod(progression, axis=-1, out=progression)  # w^i
            u = base * progression * unwind[whole.astype(int) & (len(unwind) - 1)]
        else:
            # JAX pays one complex exponential per element either way (XLA's complex cumprod on
            # CPU costs about three), so it takes u_i = magnitude_i e^{j 2 pi first_i / L} as the
            # scalar path does: no gather of the unwinding factor, and an argument below 2 pi / L.
            u = magnitude * xp.exp(spin * first)
            rotation = xp.asarray(rotation, dtype=u.dtype)
        nearest = xp.abs(a + half_turn * u.sum(axis=-1))
        if not optimal:
            return scenario.gamma0 * (nearest / d_UR) ** 2
        order = np.argsort(first, axis=-1) if xp is np else unit_order(first)
        ranked = xp.take_along_axis(u, order, axis=-1)
        if xp is np:
            U = np.cumsum(ranked, axis=-1)
            ends = rotation[:, 0] * a[..., None] + inverse * U[..., -1:]
            swept = np.abs(ends[..., :, None] + U[..., None, :]).reshape(*U.shape[:-1], -1).max(axis=-1)
        else:
            # Two real cumulative sums: XLA's complex one on CPU costs about twice as much.
            U = xp.cumsum(ranked.real, axis=-1) + 1j * xp.cumsum(ranked.imag, axis=-1)
            ends = rotation[:, 0] * a[..., None] + inverse * U[..., -1:]
            # The largest squared modulus, then one root: XLA's complex abs on CPU is a scaled
            # hypot, about as costly as the rest of the sweep.
            sums = ends[..., :, None] + U[..., None, :]
            squared = sums.real * sums.real + sums.imag * sums.imag
            swept = xp.sqrt(squared.reshape(*squared.shape[:-2], -1).max(axis=-1))
        best = xp.maximum(nearest, gap * swept)
        return scenario.gamma0 * (best / d_UR) ** 2
    u = magnitude * np.exp(spin * first)
    nearest = abs(a + half_turn * complex(u.sum()))
    if not optimal:
        return scenario.gamma0 * (nearest / d_UR) ** 2
    # The sweep of ``optimal_levels``: crossings in the order (round m, then first_i ascending).
    # With U_j the running sum of the ranked u_i and T = e^{-j pi / L} U_{M-1} the nearest
    # assignment's sum of terms, the amplitude after the first j + 1 crossings of round m is
    # a + (w^m - 1) T + w^m (w - 1) e^{-j pi / L} U_j, w = e^{j 2 pi / L} (the rounds before m
    # telescope), whose modulus is |w - 1| |o_m + U_j| with o_m = (a e^{j pi / L} w^{-m} +
    # U_{M-1}) / (w - 1). These L M sums include the nearest assignment (m = L - 1,
    # j = M - 1), so one cumulative sum of M terms serves all L rounds; the nearest sum as
    # computed for rule "nearest" is kept too, so that "optimal" is never below it in floats.
    U = u[first.argsort()].cumsum()
    ends = rotation * a + inverse * complex(U[-1])
    return scenario.gamma0 * (max(nearest, gap * float(np.abs(ends + U).max())) / d_UR) ** 2


@functools.lru_cache(maxsize=32)
def _sweep_constants(L: int) -> tuple[complex, complex, NDArray[np.complex128], complex, float]:
    """The constants of the sweep with L levels, w = e^{j 2 pi / L}: ``spin`` = j 2 pi / L (the
    exponent of u_i per unit of first_i), ``half_turn`` = e^{-j pi / L} (from u_i to the term),
    ``rotation`` = e^{j pi / L} w^{-m} / (w - 1), m = 0..L-1, as an (L, 1) column, ``inverse``
    = 1 / (w - 1) and ``gap`` = |w - 1| = 2 sin(pi / L)."""
    w = np.exp(2j * np.pi / L)
    m = np.arange(L)[:, None]
    rotation = np.exp(1j * np.pi * (1 - 2 * m) / L) / (w - 1)
    return complex(2j * np.pi / L), complex(np.exp(-1j * np.pi / L)), rotation, complex(1 / (w - 1)), float(abs(w - 1))


def draw_estimation_error(
    scenario: Scenario, csi_error: float, rng: np.random.Generator, slots: int | None = None
) -> NDArray[np.complex128]:
    """The channel-estimation error of one estimate, (M + 1,) complex: e_tilde (of h_tilde)
    then e_RG (M,) (of h_RG), so that the estimate is ``h_hat = h + e``; with ``slots`` = N,
    one independent error per slot, (N, M + 1).

    The common additive model of imperfect CSI (the statistical CSI-error model of the IRS
    literature, e.g. Zhou, Pan, Ren, Wang, Nallanathan, "A framework of robust transmission
    design for IRS-aided MISO communications with imperfect cascaded channels", IEEE TSP
    2020: h_hat = h + e with e complex Gaussian and independent of h): only the small-scale parts are
    estimated; e ~ CN(0, eps E|h|^2) independent of h, so the NMSE of each estimated entry is
    eps. For h_tilde ~ CN(0, 1) the variance is eps; for the NLoS part of eq. (4) it is
    eps rho d_RG^-alpha / (1 + beta). The LoS part of h_RG and the U-R link (eq. 3), known
    from the geometry, stay exact. Draw order: one estimate's e_tilde, then its M entries of
    e_RG; with ``slots``, slot by slot, each entry's real then imaginary part.
    """
    nlos = nlos_amplitude(scenario)
    if slots is not None:
        # One draw of interleaved (re, im) pairs viewed as complex: a quarter of ``_cn``'s cost
        # for the N (M + 1) entries that every reset of a per-slot estimate needs.
        scale = np.full(scenario.M + 1, np.sqrt(0.5 * csi_error) * nlos)
        scale[0] = np.sqrt(0.5 * csi_error)
        return rng.standard_normal((slots, scenario.M + 1, 2)).view(np.complex128)[..., 0] * scale
    e = np.empty(scenario.M + 1, dtype=np.complex128)
    e[0] = _cn(rng, ())
    e[1:] = nlos * _cn(rng, (scenario.M,))
    return np.sqrt(csi_error) * e


def nlos_amplitude(scenario: Any) -> Any:
    """sqrt(rho d_RG^-alpha / (1 + beta)): the standard deviation of an entry of h_RG's NLoS
    part in eq. (4), the scale of its estimation error (``draw_estimation_error``)."""
    d_RG = rg_distance(scenario)
    return namespace(d_RG).sqrt(scenario.rho * d_RG**-scenario.alpha / (1 + scenario.beta))


class SlotEstimates(NamedTuple):
    """The state of a flight whose channel is estimated afresh every slot (N slots), or of
    K such flights (a leading axis; shorter flights padded with their last slot).

    Attributes:
        first: the error e of slot 1, (M + 1,) complex: the estimate a design made before
            the flight has (``observed``).
        B: B'_n of ``EstimatedCsiPhases`` for every slot, (N,) complex.
        constants: ``FlightConstants`` of every slot's estimate, each entry (N,): what the
            observation reads in slot n.
        B_list, rows: ``B`` and ``constants`` slot by slot as Python numbers, for one
            flight's env (its step is a few microseconds, a NumPy scalar's arithmetic costs
            several times a float's); None in a batch.
    """

    first: NDArray[np.complex128]
    B: NDArray[np.complex128]
    constants: FlightConstants
    B_list: list[complex] | None = None
    rows: list[tuple[float, ...]] | None = None


def at_slot(values: NDArray, n: Any) -> Any:
    """``values[..., n - 1]``: a flight's per-slot values (N,) at slots n (an int or an array),
    or K flights' (K, N) at slot n (an int) or at their own slots n (K,)."""
    if values.ndim == 1:
        return values[n - 1]
    if isinstance(n, np.ndarray):
        return values[np.arange(len(values)), n - 1]
    return values[:, n - 1]


class EstimatedCsiPhases(PhaseModel):
    """Imperfect CSI: eq. (12) on the estimate ``h_hat = h + e`` (``draw_estimation_error``),
    the reward the true channel's eq. (5) with those phases.

    ``refresh="flight"``: one estimate per flight. The state is its error e, (M + 1,)
    complex, drawn after the channel from the env's generator. ``refresh="slot"``: a fresh,
    independent error every slot (N (M + 1) entries drawn after the channel), and the state
    keeps what the flight needs of them (``SlotEstimates``): the phases of slot n follow
    the estimate of slot n, and so does the observation in slot n. ``observed`` returns the
    estimate (slot 1's under "slot"), so the observation carries only estimated quantities.

    With eq. (12) on the estimate, ``c_i e^{j theta_i} = sqrt(rho) / d_UR conj(h_RG,i)
    e^{j arg h_hat_RG,i} e^{j arg h_hat_tilde}``: the ULA phase of eq. (3), known exactly,
    cancels, so eq. (5) is ``gamma0 |A' d_UG^(-kappa/2) + B' / d_UR|^2`` with the complex
    constants ``A' = sqrt(rho) h_tilde`` and ``B' = sqrt(rho) e^{j arg h_hat_tilde}
    sum_i conj(h_RG,i) e^{j arg h_hat_RG,i}`` (per flight, or per slot under "slot"); ``bind``
    uses that (O(1) per slot), and the tests check it against eq. (5) with eq. (12)'s phases.
    """

    backends = BACKENDS

    needs_state = True

    def __init__(self, csi_error: float, refresh: str = "flight") -> None:
        self.csi_error = float(csi_error)
        self.refresh = refresh
        self.slotwise = refresh == "slot"
        self.name = f"csi {_short(self.csi_error)}" + (" per slot" if self.slotwise else "")

    state_option = "csi_errors"

    def functional_state(self, draw: Any, channel: Any, given: Any) -> Any:
        # ``draw_estimation_error``: e_tilde ~ CN(0, eps), e_RG ~ CN(0, eps sigma^2 I) with sigma
        # ``nlos_amplitude`` (per link), once per flight or, under "slot", once per slot.
        if given is not None:
            errors = draw.complex(given)
        else:
            xp, links, M = draw.xp, draw.links, draw.M
            sigma = xp.asarray(nlos_amplitude(draw.link_scenario))
            ones = xp.ones((*links, 1), dtype=sigma.dtype)
            scale = np.sqrt(self.csi_error) * xp.concatenate([ones, xp.broadcast_to(sigma[..., None], (*links, M))], -1)
            if self.slotwise:
                errors = draw.cn((*links, draw.N_max, M + 1)) * scale[..., None, :]
            else:
                errors = draw.cn((*links, M + 1)) * scale
        if not self.slotwise:
            return errors
        return draw.per_link(self.slot_estimates, channel, errors)

    def draw(self, scenario: Scenario, rng: np.random.Generator, channel: Channel | None = None) -> Any:
        if not self.slotwise:
            return draw_estimation_error(scenario, self.csi_error, rng)
        if channel is None:
            raise ValueError(f"phase_mode={self.name!r} draws its state from the channel: pass channel")
        errors = draw_estimation_error(scenario, self.csi_error, rng, slots=scenario.N)
        return self.slot_estimates(scenario, channel, errors)

    def slot_estimates(self, scenario: Any, channel: Any, errors: Any) -> SlotEstimates:
        """The ``SlotEstimates`` of a flight whose slots' estimation errors are ``errors``
        (N, M + 1) (NumPy, or JAX without the Python lists)."""
        h_tilde = channel.h_tilde + errors[:, 0]
        h_rg = channel.h_rg + errors[:, 1:]
        xp = namespace(h_rg)
        magnitude = xp.abs(h_rg)
        # The observation's constants depend on the estimate through |h| only, so the
        # magnitudes serve both (|(|z|)| = |z| exactly).
        B = _mismatched_B(scenario, channel.h_rg, h_tilde, h_rg, magnitude)
        constants = flight_constants(scenario, xp.abs(h_tilde), magnitude)
        if xp is not np:
            return SlotEstimates(errors[0], B, constants)
        rows = list(zip(*(c.tolist() for c in constants), strict=True))
        return SlotEstimates(errors[0], B, constants, B.tolist(), rows)

    def stack(self, states: list[Any]) -> Any:
        if not self.slotwise:
            return np.stack(states)
        N = max(len(state.B) for state in states)

        def padded(values: NDArray) -> NDArray:
            return np.pad(values, (0, N - len(values)), mode="edge")

        return SlotEstimates(
            np.stack([state.first for state in states]),
            np.stack([padded(state.B) for state in states]),
            FlightConstants(
                *(np.stack([padded(s.constants[j]) for s in states]) for j in range(len(FlightConstants._fields)))
            ),
        )

    def slot_constants(self, state: Any, n: Any) -> FlightConstants:
        if not self.slotwise:
            return super().slot_constants(state, n)
        if state.rows is not None and type(n) is int:
            return FlightConstants(*state.rows[n - 1])
        return FlightConstants(*(at_slot(values, n) for values in state.constants))

    def observed_constants(self, scenario: Any, channel: Any, state: Any) -> FlightConstants:
        return self.slot_constants(state, 1) if self.slotwise else super().observed_constants(scenario, channel, state)

    def require_state(self, scenario: Scenario, state: Any) -> Any:
        if state is None:
            raise ValueError(f"phase_mode={self.name!r} needs the estimation error, e.g. from draw_flight")
        if self.slotwise:
            if not isinstance(state, SlotEstimates) or np.shape(state.B) != (scenario.N,):
                raise ValueError(f"phase_mode={self.name!r} needs the SlotEstimates of N = {scenario.N} slots")
            return state
        e = np.asarray(state, dtype=np.complex128)
        if e.shape != (scenario.M + 1,) or not np.all(np.isfinite(e)):
            raise ValueError(f"the estimation error must be finite of shape ({scenario.M + 1},), got {e.shape}")
        return e

    def observed(self, channel: Any, state: Any) -> Any:
        e = state.first if self.slotwise else state
        e = e if is_jax(e) else np.asarray(e)
        if isinstance(channel, Channel):
            return Channel(h_tilde=channel.h_tilde + complex(e[0]), h_rg=channel.h_rg + e[1:])
        return ChannelBatch(channel.h_tilde + e[..., 0], channel.h_rg + e[..., 1:])

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        if self.slotwise:
            raise ValueError(
                f"phase_mode={self.name!r} keeps B' per slot, not the estimates: its phases are not listed"
            )
        return optimal_phases(scenario, self.observed(channel, state), x, y)

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        xp = namespace(channel.h_tilde)
        A = xp.sqrt(scenario.rho) * xp.asarray(channel.h_tilde)
        traced = xp is not np
        if self.slotwise:
            if np.ndim(A) or traced:
                return functools.partial(_snr_slotwise, scenario, A, state.B, None)
            return functools.partial(_snr_slotwise, scenario, complex(A), state.B, state.B_list)
        estimate = self.observed(channel, state)
        B = _mismatched_B(scenario, channel.h_rg, estimate.h_tilde, estimate.h_rg)
        if np.ndim(A) == 0 and not traced:
            A, B = complex(A), complex(B)
        return functools.partial(_snr_mismatched, scenario, A, B)


class EstimatedDiscretePhases(PhaseModel):
    """A b-bit RIS set on a channel estimate: ``DiscretePhases``' rule (the exact discrete
    maximiser of eq. (5)'s amplitude, or eq. (12) rounded) applied to the estimate
    ``h_hat = h + e`` of ``EstimatedCsiPhases`` (one per flight), the reward the true
    channel's eq. (5) with those phases.

    The state, the draw and what the observation reads are ``EstimatedCsiPhases``' (the same
    estimate from the same stream as ``csi_error`` alone), the levels ``DiscretePhases``';
    the SNR is eq. (5) in full (``channel.snr_full``) with the listed phases, so the tests
    check it against brute force over the L^M phase vectors on the estimate. A fresh estimate
    every slot (``csi_refresh="slot"``) is not offered with ``phase_bits``
    (``make_phase_model`` refuses it).
    """

    backends = BACKENDS

    needs_state = True

    def __init__(self, bits: int, rule: str, csi_error: float) -> None:
        self.discrete = DiscretePhases(bits, rule)
        self.estimate = EstimatedCsiPhases(csi_error)
        self.name = f"{self.discrete.name} on {self.estimate.name}"

    state_option = "csi_errors"

    def functional_state(self, draw: Any, channel: Any, given: Any) -> Any:
        return self.estimate.functional_state(draw, channel, given)  # the estimate's, one per flight

    def draw(self, scenario: Scenario, rng: np.random.Generator, channel: Channel | None = None) -> Any:
        return self.estimate.draw(scenario, rng, channel)

    def require_state(self, scenario: Scenario, state: Any) -> Any:
        return self.estimate.require_state(scenario, state)

    def observed(self, channel: Any, state: Any) -> Any:
        return self.estimate.observed(channel, state)

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return self.discrete.phases(scenario, self.observed(channel, state), x, y, None)


PRACTICAL = "practical"
"""The ``phase_mode`` of the practical RIS (``PracticalPhases``), with the paper's fit."""


class PracticalPhases(PhaseModel):
    """A practical RIS: element i reflects with ``beta(theta_i) e^{j theta_i}``, the amplitude
    depending on the phase (``practical.Reflection``: Abeywickrama, Zhang, Yuen, IEEE TCOM
    2020), and the phases of every slot maximise that slot's SNR under it.

    The SNR is eq. (5) with the reflection coefficient in place of e^{j theta_i}:
    ``gamma0 |h_UG + sum_i c_i beta(theta_i) e^{j theta_i}|^2``, with ``h_UG`` and ``c_i``
    from ``channel.cascade_coefficients``. The phases are ``practical.best_phases`` (continuous:
    a scan over one direction psi and Newton refinements, see ``ris_uav_env.practical``) or,
    with ``bits``, ``practical.best_levels`` (the exact b-bit optimum under beta). With
    ``csi_error`` the phases are designed on the flight's estimate (``EstimatedCsiPhases``:
    its state, draw and observation) and the SNR is the true channel's with those phases.

    With unit amplitude (beta_min = 1) the continuous phases are eq. (12)'s and the SNR is
    eq. (13)'s, to rounding; the b-bit phases are ``DiscretePhases``' optimum. The tests check
    both, and the SNR against eq. (5) with the reported phases.

    Runs on both backends: ``ris_uav_env.practical`` computes over the array namespace of its
    inputs with fixed iteration counts, so the functional env traces the same optimiser.
    """

    backends = BACKENDS

    def __init__(self, reflection: Reflection | None = None, bits: int | None = None, csi_error: float | None = None):
        self.reflection = Reflection() if reflection is None else reflection
        self.bits = bits
        self.L = None if bits is None else phase_levels(bits)
        self.estimate = None if csi_error is None else EstimatedCsiPhases(csi_error)
        self.needs_state = self.estimate is not None
        defaults = Reflection()
        shown = [
            f" beta_{key}={_short(getattr(self.reflection, field))}"
            for key, field in (("min", "beta_min"), ("phi", "phi"), ("alpha", "alpha"))
            if getattr(self.reflection, field) != getattr(defaults, field)
        ]
        self.name = (
            ("" if bits is None else f"{bits}-bit ")
            + PRACTICAL
            + "".join(shown)
            + ("" if self.estimate is None else f" on {self.estimate.name}")
        )

    def draw(self, scenario: Scenario, rng: np.random.Generator, channel: Channel | None = None) -> Any:
        return None if self.estimate is None else self.estimate.draw(scenario, rng, channel)

    @property
    def state_option(self) -> str | None:  # type: ignore[override]
        return None if self.estimate is None else self.estimate.state_option

    def functional_state(self, draw: Any, channel: Any, given: Any) -> Any:
        return None if self.estimate is None else self.estimate.functional_state(draw, channel, given)

    def require_state(self, scenario: Scenario, state: Any) -> Any:
        return state if self.estimate is None else self.estimate.require_state(scenario, state)

    def stack(self, states: list[Any]) -> Any:
        return super().stack(states) if self.estimate is None else self.estimate.stack(states)

    def observed(self, channel: Any, state: Any) -> Any:
        return channel if self.estimate is None else self.estimate.observed(channel, state)

    def design(self, a0: Any, c: Any) -> tuple[NDArray[np.float64], Any]:
        """The phases (..., M), rad, for the coefficients ``a0`` (...,) and ``c`` (..., M) of
        ``channel.cascade_coefficients``, and the modulus of eq. (5)'s amplitude they give."""
        if self.L is None:
            return best_phases(self.reflection, a0, c)
        levels, modulus = best_levels(self.reflection, self.L, a0, c)
        return levels * (2 * np.pi / self.L), modulus

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        a0, c = cascade_coefficients(scenario, self.observed(channel, state), x, y)
        return self.design(a0, c)[0]

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        designed = None if self.estimate is None else self.observed(channel, state)
        return functools.partial(_snr_practical, self, scenario, channel, designed)


def _snr_practical(
    model: PracticalPhases, scenario: Any, channel: Any, designed: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any
) -> Any:
    """Eq. (5) under beta(theta) with ``model``'s phases, designed on ``designed`` (the
    estimate) or, where it is None, on ``channel`` itself."""
    a0, c = cascade_coefficients(scenario, channel, x, y)
    if designed is None:
        modulus = model.design(a0, c)[1]
    else:
        theta = model.design(*cascade_coefficients(scenario, designed, x, y))[0]
        modulus = namespace(c).abs(a0 + (c * model.reflection.coefficient(theta)).sum(-1))
    snr = scenario.gamma0 * modulus**2
    return float(snr) if np.ndim(snr) == 0 and not is_jax(snr) else snr


def _mismatched_B(scenario: Any, h_rg: Any, h_hat_tilde: Any, h_hat_rg: Any, magnitude: Any = None) -> Any:
    """B' of ``EstimatedCsiPhases``: sqrt(rho) e^{j arg h_hat_tilde} sum_i conj(h_RG,i) e^{j arg h_hat_RG,i};
    ``magnitude`` is |h_hat_RG| when the caller has it."""
    # e^{j arg z} = z / |z| (z = 0 has probability 0 under a Gaussian error), divided on the
    # real and imaginary parts: a third of the cost of exp(1j * angle(z)) over the N M entries
    # of per-slot estimates.
    xp = namespace(h_hat_rg, h_rg)
    if xp is np:
        z = np.ascontiguousarray(h_hat_rg)
        magnitude = np.abs(z) if magnitude is None else magnitude
        unit = (z.view(np.float64).reshape(*z.shape, 2) / magnitude[..., None]).view(np.complex128)[..., 0]
    else:
        unit = h_hat_rg / (xp.abs(h_hat_rg) if magnitude is None else magnitude)
    aligned = xp.einsum("...i,...i->...", xp.conj(h_rg), unit)
    return xp.sqrt(scenario.rho) * (h_hat_tilde / xp.abs(h_hat_tilde)) * aligned


def _snr_mismatched(scenario: Any, A: Any, B: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    return scenario.gamma0 * abs(A * d_UG ** (-0.5 * scenario.kappa) + B / d_UR) ** 2


def _snr_slotwise(scenario: Any, A: Any, B: Any, B_list: Any, x: Any, y: Any, d_UG: Any, d_UR: Any, n: Any) -> Any:
    B_n = B_list[n - 1] if B_list is not None and type(n) is int else at_slot(B, n)
    return scenario.gamma0 * abs(A * d_UG ** (-0.5 * scenario.kappa) + B_n / d_UR) ** 2


PHASE_MODELS: dict[str, PhaseModel] = {}
"""The registry: phase mode name -> model."""


def register_phase_model(model: PhaseModel) -> PhaseModel:
    """Add ``model`` under ``model.name``; a name already taken by another model raises."""
    if not isinstance(model, PhaseModel):
        raise ValueError(f"{model!r} is not a PhaseModel")
    existing = PHASE_MODELS.get(model.name)
    if existing is not None and type(existing) is not type(model):
        raise ValueError(f"phase mode {model.name!r} is already registered as {type(existing).__name__}")
    PHASE_MODELS[model.name] = model
    return model


def phase_model(phase_mode: str | PhaseModel) -> PhaseModel:
    """The model of ``phase_mode`` (a model is returned as it is): a registered one, or the
    name of a parameterised model (``"2-bit nearest"``, ``"csi 0.1 per slot"``: the ``name`` of
    what ``make_phase_model`` builds), which is built again, not registered.

    Raises:
        ValueError: naming ``phase_mode`` and the known modes, when it is neither.
    """
    if isinstance(phase_mode, str) and phase_mode not in PHASE_MODELS:
        model = _parameterised(phase_mode)
        if model is not None:
            return model
    return lookup(PHASE_MODELS, phase_mode, "phase_mode", PhaseModel)


_BITS_NAME = re.compile(r"(\d+)-bit (\w+)")
_CSI_NAME = re.compile(r"csi (\S+?)( per slot)?")
_BITS_ON_CSI_NAME = re.compile(r"(\d+)-bit (\w+) on csi (\S+)")
_PRACTICAL_NAME = re.compile(r"(?:(\d+)-bit )?practical((?: beta_(?:min|phi|alpha)=\S+)*)(?: on csi (\S+))?")


@functools.lru_cache(maxsize=64)
def _parameterised(name: str) -> PhaseModel | None:
    """The model whose ``name`` is ``name`` among those ``make_phase_model`` builds, or None.
    Only a model's own name is read back (``"csi 0.10"`` is not ``"csi 0.1"``); cached, so one
    name gives one object, as a registered model does."""
    if match := _PRACTICAL_NAME.fullmatch(name):
        try:
            kwargs = {key: float(value) for key, value in (item.split("=") for item in match[2].split())}
            if match[3] is not None:
                kwargs["csi_error"] = float(match[3])
        except ValueError:
            return None
        if match[1] is not None:
            kwargs["phase_bits"] = int(match[1])
        kwargs["phase_mode"] = PRACTICAL
    elif match := _BITS_ON_CSI_NAME.fullmatch(name):
        try:
            eps = float(match[3])
        except ValueError:
            return None
        kwargs: dict[str, Any] = {"phase_bits": int(match[1]), "phase_rule": match[2], "csi_error": eps}
    elif match := _BITS_NAME.fullmatch(name):
        kwargs = {"phase_bits": int(match[1]), "phase_rule": match[2]}
    elif match := _CSI_NAME.fullmatch(name):
        try:
            eps = float(match[1])
        except ValueError:
            return None
        kwargs = {"csi_error": eps, "csi_refresh": "slot" if match[2] else "flight"}
    else:
        return None
    try:
        model = make_phase_model(**kwargs)
    except ValueError:
        return None
    return model if model.name == name else None


for _model in (OptimalPhases(), RandomPhases(), ZeroPhases()):
    register_phase_model(_model)

PHASE_MODES: tuple[str, ...] = tuple(PHASE_MODELS)
"""The built-in phase modes; ``PHASE_MODELS`` also holds any registered later (by
``register_phase_model``, never by making an env)."""


BETA_ARGUMENTS: tuple[str, ...] = ("beta_min", "beta_phi", "beta_alpha")
"""Env keyword arguments of the practical RIS's amplitude beta(theta) (``PracticalPhases``)."""

PHASE_ARGUMENTS: tuple[str, ...] = ("phase_bits", "phase_rule", "csi_error", "csi_refresh", *BETA_ARGUMENTS)
"""Env keyword arguments that ``make_phase_model`` turns into a phase model."""


def make_phase_model(
    phase_mode: str | PhaseModel = "optimal",
    *,
    phase_bits: Any = None,
    phase_rule: Any = None,
    csi_error: Any = None,
    csi_refresh: Any = None,
    beta_min: Any = None,
    beta_phi: Any = None,
    beta_alpha: Any = None,
) -> PhaseModel:
    """The phase model of an env made with these arguments: the one place they are read.

    Args:
        phase_mode: the registered model (default "optimal"), or "practical" (the practical
            RIS, ``PracticalPhases``); ``phase_bits``, ``csi_error`` and the ``beta_*``
            arguments refine "optimal" (and "practical") only.
        phase_bits: None (continuous phases, the paper) or an int b in 1..``MAX_PHASE_BITS``
            (8; see there why): a b-bit RIS.
        phase_rule: "optimal" (default, the exact discrete maximiser) or "nearest"
            (eq. 12 rounded); only with ``phase_bits``.
        csi_error: NMSE eps >= 0 of the small-scale channel estimate; 0 (default) is
            perfect CSI.
        csi_refresh: "flight" (default: one estimate per flight) or "slot" (a fresh estimate
            every slot, for the phases and the observation alike); "slot" only with
            ``csi_error``. With eps = 0 there is nothing to refresh: the paper's model.
        beta_min: the practical RIS's least amplitude in [0, 1] (default 0.2; 1 is the ideal
            RIS) in beta(theta) = (1 - beta_min) ((sin(theta - beta_phi) + 1) / 2)^beta_alpha
            + beta_min (``practical.Reflection``). Any ``beta_*``, or ``phase_mode="practical"``,
            makes the model a ``PracticalPhases``.
        beta_phi: its phase offset, rad (default 0.43 pi). Not called ``phi``, like
            ``beta_alpha``, so that the three read as beta's parameters.
        beta_alpha: its steepness >= 0 (default 1.6; 0 is the ideal RIS). Not ``alpha``:
            that is the Scenario's R-G path-loss exponent.

    The practical RIS composes with ``phase_bits`` (a b-bit practical RIS, the exact optimum,
    rule "optimal" only) and ``csi_error`` (its phases designed on the flight's estimate, one
    per flight); ``phase_rule="nearest"`` or ``csi_refresh="slot"`` with it raise
    ``ValueError``.

    ``phase_bits`` with ``csi_error`` > 0 is a b-bit RIS set on the flight's estimate
    (``EstimatedDiscretePhases``); with ``csi_refresh="slot"`` it raises ``ValueError``.

    With every argument at its default the registered model itself is returned, so the
    paper's numbers are unchanged bit for bit. A refined model is a new object, not added
    to ``PHASE_MODELS`` (``phase_model`` reads its name back). Bad values raise
    ``ValueError`` naming the argument.
    """
    practical = phase_mode == PRACTICAL or any(v is not None for v in (beta_min, beta_phi, beta_alpha))
    model = phase_model("optimal" if phase_mode == PRACTICAL else phase_mode)
    if phase_bits is not None:
        if isinstance(phase_bits, bool) or not isinstance(phase_bits, (int, np.integer)):
            raise ValueError(f"phase_bits = {phase_bits!r}: expected None or a whole number of bits >= 1")
        if not 1 <= phase_bits <= MAX_PHASE_BITS:
            raise ValueError(
                f"phase_bits = {phase_bits!r}: expected 1 <= phase_bits <= {MAX_PHASE_BITS} (the exact rule costs"
                f" time and memory as 2^b, and {MAX_PHASE_BITS} bits lose 5e-5 of the power: continuous)"
            )
    if phase_rule is not None and phase_rule not in PHASE_RULES:
        raise ValueError(f"phase_rule = {phase_rule!r}: expected one of {', '.join(PHASE_RULES)}")
    if phase_rule is not None and phase_bits is None and phase_rule != "optimal":
        raise ValueError(f"phase_rule = {phase_rule!r} applies only with phase_bits (discrete phases)")
    if csi_error is not None:
        if isinstance(csi_error, bool) or not isinstance(csi_error, (int, float, np.integer, np.floating)):
            raise ValueError(f"csi_error = {csi_error!r}: expected a real NMSE >= 0")
        if not (np.isfinite(csi_error) and csi_error >= 0):
            raise ValueError(f"csi_error = {csi_error!r}: expected a finite NMSE >= 0")
    if csi_refresh is not None and csi_refresh not in CSI_REFRESH:
        raise ValueError(f"csi_refresh = {csi_refresh!r}: expected one of {', '.join(CSI_REFRESH)}")
    if csi_refresh is not None and csi_error is None and csi_refresh != "flight":
        raise ValueError(f"csi_refresh = {csi_refresh!r} applies only with csi_error (imperfect CSI)")
    imperfect = csi_error is not None and csi_error > 0
    if practical:
        return _practical_model(model, phase_bits, phase_rule, csi_error if imperfect else None, csi_refresh,
                                (beta_min, beta_phi, beta_alpha))  # fmt: skip
    if phase_bits is None and not imperfect:
        return model
    if model.name != "optimal":
        raise ValueError(f"phase_mode = {model.name!r}: phase_bits and csi_error refine phase_mode='optimal' only")
    if phase_bits is not None and imperfect:
        if csi_refresh == "slot":
            raise ValueError(
                'phase_bits with csi_refresh = "slot" is not supported: a b-bit RIS is set on one estimate per'
                ' flight (csi_refresh = "flight")'
            )
        return EstimatedDiscretePhases(int(phase_bits), phase_rule or "optimal", float(csi_error))
    if phase_bits is not None:
        return DiscretePhases(int(phase_bits), phase_rule or "optimal")
    return EstimatedCsiPhases(float(csi_error), csi_refresh or "flight")


def _practical_model(
    model: PhaseModel, bits: Any, rule: Any, csi_error: Any, refresh: Any, beta: tuple[Any, Any, Any]
) -> PracticalPhases:
    """``make_phase_model``'s practical RIS, its arguments already checked but for beta's."""
    if model.name != "optimal":
        raise ValueError(
            f"phase_mode = {model.name!r}: beta_min, beta_phi and beta_alpha refine phase_mode='optimal' only"
            " (or name phase_mode='practical')"
        )
    if rule not in (None, "optimal"):
        raise ValueError(
            f"phase_rule = {rule!r} is not offered with the practical RIS (phase_mode='practical'): its b-bit"
            " phases are the exact optimum under beta(theta)"
        )
    if csi_error is not None and refresh == "slot":
        raise ValueError(
            "csi_refresh = \"slot\" is not offered with the practical RIS (phase_mode='practical'): its phases are"
            ' designed on one estimate per flight (csi_refresh = "flight")'
        )
    defaults = (PAPER_BETA_MIN, PAPER_PHI, PAPER_ALPHA)
    reflection = Reflection(*(d if v is None else v for v, d in zip(beta, defaults, strict=True)))
    return PracticalPhases(reflection, None if bits is None else int(bits), csi_error)


def draw_random_phases(M: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """i.i.d. uniform phases on [0, 2 pi), drawn once per flight (the NPB benchmarks), rad."""
    return rng.uniform(0.0, 2 * np.pi, size=M)


def draw_flight(scenario: Scenario, seed: int | None, phase_mode: str | PhaseModel = "optimal") -> tuple[Channel, Any]:
    """The channel, and the phase model's per-flight state (the random phases in "random"
    mode, None otherwise), that ``reset(seed=seed)`` of ``RisUavEnv(phase_mode=phase_mode)``
    draws: the same numbers, from the same stream."""
    model = phase_model(phase_mode)
    rng = np.random.default_rng(seed)
    channel = draw_channel(scenario, rng)
    return channel, model.draw(scenario, rng, channel)


def slot_snr(
    scenario: Scenario,
    channel: Channel,
    x: ArrayLike,
    y: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> Any:
    """SNR of each slot at positions (x, y) under ``phase_mode``, linear (eq. 13 for the
    optimal phases, eq. 5 otherwise); ``theta`` is the model's per-flight state. A
    ``slotwise`` model needs (x, y) to be the N slots in order, (N,) each."""
    model = phase_model(phase_mode)
    state = model.require_state(scenario, theta)
    d_UG, d_UR = distances(scenario, x, y)
    if model.slotwise and np.shape(x) != (scenario.N,):
        raise ValueError(
            f"phase_mode={model.name!r} rates the N = {scenario.N} slots in order, got shape {np.shape(x)}"
        )
    return model.bind(scenario, channel, state)(x, y, d_UG, d_UR, np.arange(1, scenario.N + 1))


def slot_rates(
    scenario: Scenario,
    channel: Channel,
    trajectory: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> NDArray[np.float64]:
    """Rate R_UG[n] of each slot n = 1..N of ``trajectory`` (N, 2) in m, bps/Hz (eq. 7)."""
    model = phase_model(phase_mode)
    channel.check(scenario)
    q = check_trajectory(scenario, trajectory)
    return rate(slot_snr(scenario, channel, q[:, 0], q[:, 1], model, theta))


def average_rate(
    scenario: Scenario,
    channel: Channel,
    trajectory: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> float:
    """Average achievable rate R-bar of eq. (8) of ``trajectory`` (N, 2) in m, bps/Hz.

    Every comparison in the project goes through this function. ``theta`` is the phase
    model's per-flight state: the phase vector (M,) in rad for ``phase_mode="random"``.
    """
    return float(np.mean(slot_rates(scenario, channel, trajectory, phase_mode, theta)))
