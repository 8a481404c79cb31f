"""The channel model of Sections II-III: pure, vectorised functions shared by everything.

Every function broadcasts over leading axes, so the same code serves one slot, a whole
trajectory (``x`` of shape ``(N,)``), or a batch of environments. Positions are in metres.
Functions of positions also accept Python floats and then return floats (NumPy scalars).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env._xp import is_jax, namespace, over, power
from ris_uav_env.scenario import SNR_MAX, Scenario

_LN2 = float(np.log(2.0))


@dataclass(frozen=True, eq=False)
class Channel:
    """One realisation of the random parts of the channel, fixed for a whole flight.

    Attributes:
        h_tilde: U-G small-scale fading, CN(0, 1) (eq. 2). Dimensionless.
        h_rg: R-G channel h_RG of eq. (4), shape ``(M,)``, *including* its path loss
            ``sqrt(rho d_RG^-alpha)``. Amplitude, dimensionless.
    """

    h_tilde: complex
    h_rg: NDArray[np.complex128]

    def __post_init__(self) -> None:
        try:
            h_tilde = complex(self.h_tilde)
            h_rg = np.array(self.h_rg, dtype=np.complex128)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Channel: h_tilde must be a complex number and h_rg a complex vector ({exc})") from exc
        if not np.isfinite(h_tilde):
            raise ValueError(f"Channel: h_tilde = {h_tilde} must be finite")
        if h_rg.ndim != 1 or h_rg.size < 1 or not np.all(np.isfinite(h_rg)):
            raise ValueError(f"Channel: h_rg must be a finite complex vector of shape (M,), got shape {h_rg.shape}")
        h_rg.setflags(write=False)
        object.__setattr__(self, "h_tilde", h_tilde)
        object.__setattr__(self, "h_rg", h_rg)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Channel):
            return NotImplemented
        return self.h_tilde == other.h_tilde and np.array_equal(self.h_rg, other.h_rg)

    def check(self, scenario: Scenario) -> None:
        """Raise ``ValueError`` unless the channel has one R-G entry per RIS element."""
        if self.h_rg.shape != (scenario.M,):
            raise ValueError(f"Channel: h_rg has shape {self.h_rg.shape}, the scenario has M = {scenario.M} elements")


class ChannelBatch(NamedTuple):
    """The channels of K flights: ``h_tilde`` (K,) and ``h_rg`` (K, M). The functions of
    this module broadcast over leading axes, so they take this in place of one ``Channel``."""

    h_tilde: NDArray[np.complex128]
    h_rg: NDArray[np.complex128]


def distances(scenario: Scenario, x: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray]:
    """UAV-user and UAV-RIS distances d_UG, d_UR in m (eqs. 2 and 3) at horizontal (x, y)."""
    x_G, y_G = scenario.w_G
    x_R, y_R = scenario.w_R
    d_UG = (scenario.z_U**2 + (x - x_G) ** 2 + (y - y_G) ** 2) ** 0.5
    d_UR = ((scenario.z_U - scenario.z_R) ** 2 + (x - x_R) ** 2 + (y - y_R) ** 2) ** 0.5
    return d_UG, d_UR


def rg_distance(scenario: Any) -> Any:
    """RIS-user distance d_RG in m (eq. 4, with the paper's z_I, w_I read as z_R, w_R): a float
    for one user, an array for a scenario whose w_G holds arrays (users that move), a JAX array
    where the scenario's positions are (``ris_uav_env.functional``)."""
    x_G, y_G = scenario.w_G
    x_R, y_R = scenario.w_R
    xp = namespace(x_R, y_R, x_G, y_G, scenario.z_R)
    d_RG = xp.hypot(xp.hypot(x_R - x_G, y_R - y_G), scenario.z_R)
    return float(d_RG) if xp is np and np.ndim(d_RG) == 0 else d_RG


def ula_response(phi: ArrayLike, M: int, d_over_lambda: float) -> NDArray[np.complex128]:
    """ULA response ``[1, e^{-j 2 pi d/lambda phi}, ..., e^{-j 2 pi d/lambda (M-1) phi}]``.

    ``phi`` is the cosine of the angle to the array axis (eqs. 3-4); the result has shape
    ``phi.shape + (M,)``.
    """
    i = np.arange(M)
    xp = namespace(phi)
    outer = np.multiply.outer(phi, i) if xp is np else phi[..., None] * i
    return xp.exp(-2j * np.pi * d_over_lambda * outer)


def draw_channel(scenario: Scenario, rng: np.random.Generator) -> Channel:
    """Draw h_tilde (eq. 2) and h_RG (eq. 4) once, as the paper does for a whole flight.

    The draw order is fixed (h_tilde, then the M NLoS entries) so that seeded draws are
    reproducible across the single env, the vector env and the baselines.
    """
    h_tilde, h_rg = draw_channels(scenario, [rng])
    return Channel(h_tilde=complex(h_tilde[0]), h_rg=h_rg[0])


def draw_channels(
    scenario: Scenario, rngs: Sequence[np.random.Generator]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """``draw_channel`` with each generator of ``rngs``: h_tilde (K,) and h_RG (K, M), the
    same numbers from the same streams, with eq. (4) evaluated once for the whole batch."""
    M = scenario.M
    # Stream i's 2 + 2 M normals in one call: Re, Im of h_tilde, then the M real parts and the M
    # imaginary parts of the NLoS entries, the order of ``_cn(rng, ())`` then ``_cn(rng, (M,))``.
    normals = np.empty((len(rngs), 2 * M + 2))
    for row, rng in zip(normals, rngs, strict=True):
        rng.standard_normal(out=row)
    h_tilde = (normals[:, 0] + 1j * normals[:, 1]) / np.sqrt(2.0)
    h_nlos = (normals[:, 2 : M + 2] + 1j * normals[:, M + 2 :]) / np.sqrt(2.0)
    return h_tilde, rg_channel(scenario, h_nlos)


def rg_los(scenario: Any) -> tuple[Any, Any]:
    """The deterministic parts of eq. (4) at the user ``scenario.w_G``: the path-loss amplitude
    ``sqrt(rho d_RG^-alpha)`` and the LoS array response ``a(phi_RG)`` (..., M). A scenario whose
    w_G holds arrays (users that move, ``ris_uav_env.mobility``) gives them per position; JAX
    positions give JAX arrays (``ris_uav_env.functional``)."""
    d_RG = rg_distance(scenario)
    xp = namespace(d_RG)
    phi_RG = (scenario.w_G[0] - scenario.w_R[0]) / d_RG
    if xp is not np:
        phi_RG = xp.asarray(phi_RG)
    return xp.sqrt(scenario.rho * d_RG**-scenario.alpha), ula_response(phi_RG, scenario.M, scenario.d_over_lambda)


def rg_channel(scenario: Any, h_nlos: Any) -> Any:
    """h_RG of eq. (4) from its CN(0, I) NLoS part ``h_nlos`` (..., M) at the user ``scenario.w_G``
    (NumPy, or JAX where ``h_nlos`` or the scenario's positions are JAX arrays)."""
    amplitude, h_los = rg_los(scenario)
    xp = namespace(h_nlos, amplitude)
    beta = scenario.beta
    # eq. (4): path loss times the Rician mix of the LoS array response and CN(0, I) NLoS.
    return xp.asarray(amplitude)[..., None] * (xp.sqrt(beta / (1 + beta)) * h_los + xp.sqrt(1 / (1 + beta)) * h_nlos)


def rg_nlos(scenario: Any, h_rg: ArrayLike) -> NDArray[np.complex128]:
    """The NLoS part of ``h_rg`` at the user ``scenario.w_G``: eq. (4) solved for it (``rg_channel``'s inverse)."""
    amplitude, h_los = rg_los(scenario)
    xp = namespace(h_rg, amplitude)
    beta = scenario.beta
    return (xp.asarray(h_rg) / xp.asarray(amplitude)[..., None] - xp.sqrt(beta / (1 + beta)) * h_los) / xp.sqrt(
        1 / (1 + beta)
    )


def _cn(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.complex128]:
    """Zero-mean unit-variance circularly symmetric complex Gaussian samples."""
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2.0)


def gains(scenario: Scenario, channel: Channel) -> tuple[float, float]:
    """A = sqrt(rho) |h_tilde| and B = sqrt(rho) sum_i |h_RG,i| of eq. (13), both amplitudes."""
    A, B = gains_of(scenario, channel.h_tilde, channel.h_rg)
    return float(A), float(B)


def gains_of(scenario: Scenario, h_tilde: ArrayLike, h_rg: ArrayLike) -> tuple[NDArray, NDArray]:
    """``gains`` of channels given as arrays, h_tilde (...,) and h_RG (..., M): A and B (...,)."""
    xp = namespace(h_tilde, h_rg)
    sqrt_rho = xp.sqrt(scenario.rho)
    return sqrt_rho * xp.abs(h_tilde), sqrt_rho * xp.sum(xp.abs(h_rg), axis=-1)


def check_channel_snr(scenario: Scenario, channel: Channel, what: str, z_R: float | None = None) -> None:
    """Raise ``ValueError`` naming the entry of ``channel`` (``what``) whose magnitude would
    overflow the SNR anywhere the UAV can fly: ``Scenario.peak_snr`` (an upper bound of eq. (5)
    with any phases) of its gains above ``scenario.SNR_MAX``, where rewards would be inf (or
    Python's float power would raise) and observations NaN. ``z_R`` is the highest RIS of the
    instances the channel may serve, m (default the scenario's)."""
    with np.errstate(over="ignore", invalid="ignore"):
        A, B = gains_of(scenario, channel.h_tilde, channel.h_rg)
        peak = scenario.peak_snr(A, B, z_R)
        direct_alone = scenario.peak_snr(A, 0.0, z_R)
    if not peak <= SNR_MAX:
        name, size = (
            ("h_tilde", abs(channel.h_tilde)) if not direct_alone <= SNR_MAX else ("h_rg", np.max(np.abs(channel.h_rg)))
        )
        raise ValueError(
            f"{what} {name}: |{name}| = {size:.3g} makes the SNR overflow (eq. 5 reaches {float(peak):.3g} >"
            f" {SNR_MAX:.0e} at the closest distances); installed channels must keep the rates finite"
        )


def snr_aligned(scenario: Scenario, A: ArrayLike, B: ArrayLike, d_UG: ArrayLike, d_UR: ArrayLike) -> NDArray:
    """SNR with the optimal phases: gamma0 |A d_UG^(-kappa/2) + B / d_UR|^2 (eq. 13), linear."""
    return scenario.gamma0 * (A * power(d_UG, -0.5 * scenario.kappa) + over(B, d_UR)) ** 2


def optimal_phases(scenario: Scenario, channel: Channel, x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
    """RIS phases theta_i[n] of eq. (12) in [0, 2 pi), rad, shape ``x.shape + (M,)`` (NumPy or JAX
    arrays: ``ris_uav_env.multi_uav`` aligns the RIS under both)."""
    xp = namespace(x, y, channel.h_rg)
    _, d_UR = distances(scenario, x, y)
    phi_UR = xp.asarray((scenario.w_R[0] - xp.asarray(x)) / d_UR)
    i = np.arange(scenario.M)
    theta = (
        xp.angle(channel.h_tilde)[..., None]
        + xp.angle(channel.h_rg)
        + 2 * np.pi * scenario.d_over_lambda * (phi_UR[..., None] * i)
    )
    return xp.mod(theta, 2 * np.pi)


def cascade_polar(scenario: Scenario, channel: Channel) -> tuple[NDArray, NDArray, NDArray]:
    """The per-flight parts of the cascaded coefficients in polar form: element i's
    ``c_i[n] = conj(h_RG,i) h_UR,i[n]`` (eqs. 3-4) is ``magnitude_i / d_UR[n] *
    exp(j (angle_i + slope_i phi_UR[n]))`` with ``phi_UR[n] = (x_R - x[n]) / d_UR[n]``.

    Returns ``magnitude = sqrt(rho) |h_RG,i|`` (amplitude times m), ``angle = -arg h_RG,i``
    (rad), both (..., M), and ``slope = -2 pi (d / lambda) (i - 1)`` (rad), (M,)."""
    xp = namespace(channel.h_rg)
    magnitude = xp.sqrt(scenario.rho) * xp.abs(channel.h_rg)
    slope = -2 * np.pi * scenario.d_over_lambda * np.arange(scenario.M)
    return magnitude, -xp.angle(channel.h_rg), slope


def cascade_coefficients(
    scenario: Scenario, channel: Channel, x: ArrayLike, y: ArrayLike
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """The pieces of eq. (5)'s amplitude at (x, y): the direct U-G term ``a0 = h_UG[n]`` (eq. 2)
    and element i's cascaded coefficient ``c_i = conj(h_RG,i) h_UR,i[n]`` (eqs. 3-4, from
    ``cascade_polar``), so that the amplitude with phases theta is ``a0 + sum_i c_i
    e^{j theta_i}``. Amplitudes, dimensionless; ``a0`` has shape ``x.shape``, ``c`` shape
    ``x.shape + (M,)``. ``received_amplitude`` and the discrete phase rules
    (``ris_uav_env.phases``) read them from here."""
    xp = namespace(x, y, channel.h_rg)
    d_UG, d_UR = distances(scenario, x, y)
    phi_UR = xp.asarray((scenario.w_R[0] - xp.asarray(x)) / d_UR)
    h_UG = xp.sqrt(scenario.rho * power(d_UG, -scenario.kappa)) * channel.h_tilde  # eq. (2)
    magnitude, angle, slope = cascade_polar(scenario, channel)
    c = magnitude / xp.asarray(d_UR)[..., None] * xp.exp(1j * (angle + slope * phi_UR[..., None]))
    return h_UG, c


def received_amplitude(
    scenario: Scenario, channel: Channel, x: ArrayLike, y: ArrayLike, theta: ArrayLike
) -> NDArray[np.complex128]:
    """h_UG[n] + h_RG^H Theta[n] h_UR[n] of eq. (5), for phases ``theta`` of shape (..., M)."""
    a0, c = cascade_coefficients(scenario, channel, x, y)
    return amplitude_with(a0, c, theta)


def amplitude_with(a0: ArrayLike, c: ArrayLike, theta: ArrayLike) -> NDArray[np.complex128]:
    """``a0 + sum_i c_i e^{j theta_i}``: eq. (5)'s amplitude from ``cascade_coefficients``."""
    xp = namespace(a0, c, theta)
    return a0 + xp.sum(c * xp.exp(1j * xp.asarray(theta)), axis=-1)


def snr_full(scenario: Scenario, channel: Channel, x: ArrayLike, y: ArrayLike, theta: ArrayLike) -> NDArray:
    """SNR gamma_UG[n] = P |h_UG + h_RG^H Theta h_UR|^2 / sigma^2 of eq. (5), linear."""
    amplitude = received_amplitude(scenario, channel, x, y, theta)
    return scenario.gamma0 * namespace(amplitude).abs(amplitude) ** 2


def rate(snr: ArrayLike) -> NDArray:
    """Achievable rate log2(1 + SNR) of eq. (6), bps/Hz (``math`` for one slot, as ``_xp.ops``
    would pick, without its call on the single env's hot path; ``jax.numpy`` for JAX arrays)."""
    if type(snr) is float:
        return math.log1p(snr) / _LN2
    if isinstance(snr, np.ndarray):
        return np.log1p(snr) / _LN2
    return namespace(snr).log1p(snr) / _LN2 if is_jax(snr) else math.log1p(snr) / _LN2


def hover_rate(scenario: Any, A: Any, B: Any, point: tuple[Any, Any]) -> Any:
    """Rate when hovering above ``point`` (m) with the optimal phases (eq. 13), bps/Hz.

    Floats in, float out; a ``ScenarioBatch`` and arrays in, an array out."""
    return rate(snr_aligned(scenario, A, B, *distances(scenario, *point)))


def check_trajectory(scenario: Scenario, trajectory: ArrayLike) -> NDArray[np.float64]:
    """Return ``trajectory`` as a float array of shape (N, 2); raise ``ValueError`` otherwise
    (a complex one too: a float conversion would drop its imaginary part)."""
    raw = np.asarray(trajectory)
    if raw.dtype.kind == "c":
        raise ValueError("trajectory must be real positions in m, got complex values")
    q = np.asarray(raw, dtype=float)
    if q.shape != (scenario.N, 2):
        raise ValueError(f"trajectory must have shape (N, 2) = ({scenario.N}, 2), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("trajectory must be finite")
    return q
