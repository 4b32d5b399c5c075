"""The Doppler of a focused target, and the two timing terms it causes (docs/method.md §1).

A focused SLC keeps, at every target, the Doppler frequency f its echoes had.  In TOPS
(Sentinel-1 IW/EW) the antenna sweeps in azimuth, so f runs across each burst: with η the
zero-Doppler time of the target from the burst's middle and τ its two-way range time
(ESA, "Definition of the TOPS SLC deramping function", S1-TN-MDA-52-7445)::

    k_s   = 2 |V| k_ψ / λ                       steering: antenna rate k_ψ (rad/s), speed |V|
    k_t   = k_a k_s / (k_a − k_s)               the Doppler rate across the burst
    η_ref = −f_DC(τ) / k_a(τ) + f_DC(τ_0) / k_a(τ_0)   τ_0 the first range sample
    f     = f_DC(τ) + k_t(τ) (η − η_ref)

with f_DC the burst's Doppler-centroid polynomial and k_a its azimuth FM-rate polynomial,
both in (τ − t0) as annotated.  Without steering (k_ψ = 0, StripMap) f = f_DC.

**Range–Doppler coupling.**  Inside one pulse the target's range changes, so its echo
comes back shifted in frequency by f.  For a chirp of rate K_r the baseband echo
exp(jπK_r(t − τ_0)²)·exp(j2π f t) has the instantaneous frequency K_r(t − (τ_0 − f/K_r)):
it is the chirp of a target at τ_0 − f / K_r, and that is where range compression puts
the peak.  The measured range is short by (c/2) f / K_r (long when f < 0), so the
correction adds it: r ← r + (c/2) f / K_r (:func:`doppler_range_correction_m`; gecoris
and the ESA point-target analyses use this sign; the sign is also checked in the tests by
compressing a simulated echo).

**Azimuth FM-rate mismatch.**  The processor compresses each target with the annotated
FM rate k_a, computed for a model Earth; the target's own rate k_geo = −2 (|V|² +
(S − P)·A) / (λ R) differs with its height and position.  An azimuth chirp of rate k_geo
seen around the Doppler f and compressed with rate k_a peaks at η_0 + f (1/k_geo − 1/k_a)
(stationary phase of the residual quadratic phase), so the correction is
η ← η − f (1/k_geo − 1/k_a) (:func:`fm_rate_mismatch_correction_s`, the ETAD ATBD's
term, as gecoris's ``FMmismatchCorrection``).

A product carries what this needs as a :class:`DopplerHistory` in
``metadata["doppler"]`` (read from the Sentinel-1 annotation, a gecoris station log, or a
TOML ``[doppler]`` table).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ...constants import SPEED_OF_LIGHT_M_S
from ...errors import InputError

__all__ = ["DopplerBurst", "DopplerHistory", "doppler_range_correction_m",
           "fm_rate_mismatch_correction_s", "geometric_fm_rate_hz_s", "nearest_in_time"]


def nearest_in_time(times: np.ndarray, when: np.ndarray) -> np.ndarray:
    """(N,) index into ``times`` (K,) of the one nearest each of ``when`` (N,), both
    datetime64 (a burst's estimate, the burst of a target)."""
    times = np.asarray(times, dtype="datetime64[ns]")
    when = np.atleast_1d(np.asarray(when, dtype="datetime64[ns]"))
    return np.argmin(np.abs((when[:, None] - times[None, :]).astype(np.int64)), axis=1)


@dataclass(frozen=True)
class DopplerBurst:
    """One burst's Doppler polynomials.

    Attributes
    ----------
    mid_time : numpy.datetime64
        Zero-Doppler time of the burst's middle line, UTC.
    dc_t0_s, dc_coefficients : float, tuple of float
        Doppler centroid f_DC(τ) = Σ c_k (τ − t0)^k, Hz, τ two-way range time (s).
    fm_t0_s, fm_coefficients : float, tuple of float
        Azimuth FM rate k_a(τ) = Σ c_k (τ − t0)^k, Hz/s (negative).
    """

    mid_time: np.datetime64
    dc_t0_s: float
    dc_coefficients: tuple[float, ...]
    fm_t0_s: float
    fm_coefficients: tuple[float, ...]

    def doppler_centroid_hz(self, tau_s: np.ndarray) -> np.ndarray:
        """f_DC at two-way range times ``tau_s`` (s), Hz."""
        return np.polynomial.polynomial.polyval(np.asarray(tau_s) - self.dc_t0_s,
                                                self.dc_coefficients)

    def fm_rate_hz_s(self, tau_s: np.ndarray) -> np.ndarray:
        """k_a at two-way range times ``tau_s`` (s), Hz/s."""
        return np.polynomial.polynomial.polyval(np.asarray(tau_s) - self.fm_t0_s,
                                                self.fm_coefficients)


@dataclass(frozen=True)
class DopplerHistory:
    """What the Doppler of a focused target follows from, for one product.

    Attributes
    ----------
    bursts : tuple of DopplerBurst
        In time order (one for a StripMap product or a single-burst crop).
    steering_rate_rad_s : float
        Azimuth antenna steering rate k_ψ (0 for StripMap).
    chirp_rate_hz_s : float
        Range chirp rate K_r of the transmitted pulse (``txPulseRampRate``).
    first_range_time_s : float
        Two-way range time τ_0 of the first sample (the reference of η_ref).
    """

    bursts: tuple[DopplerBurst, ...]
    steering_rate_rad_s: float
    chirp_rate_hz_s: float
    first_range_time_s: float

    def __post_init__(self) -> None:
        if not self.bursts:
            raise InputError("doppler: at least one burst is needed")
        if not (np.isfinite(self.chirp_rate_hz_s) and self.chirp_rate_hz_s != 0):
            raise InputError(f"doppler: chirp_rate_hz_s must be a non-zero rate, got "
                             f"{self.chirp_rate_hz_s}")
        if not np.isfinite(self.steering_rate_rad_s):
            raise InputError("doppler: steering_rate_rad_s must be finite")

    def _burst(self, time_utc: np.ndarray) -> np.ndarray:
        """(N,) index of the burst whose middle is nearest each time."""
        return nearest_in_time([b.mid_time for b in self.bursts], time_utc)

    def doppler_hz(self, time_utc: np.ndarray, tau_s: np.ndarray, speed_m_s: np.ndarray,
                   wavelength_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(f, k_a): each target's Doppler, Hz, and the annotated FM rate there, Hz/s.

        ``time_utc`` (N,) datetime64 zero-Doppler times, ``tau_s`` (N,) two-way range
        times, ``speed_m_s`` (N,) the satellite's speed |V| (module doc)."""
        time_utc = np.atleast_1d(np.asarray(time_utc, dtype="datetime64[ns]"))
        tau_s = np.atleast_1d(np.asarray(tau_s, dtype=np.float64))
        f = np.empty(len(tau_s))
        k_a = np.empty(len(tau_s))
        which = self._burst(time_utc)
        for k in np.unique(which):
            burst = self.bursts[k]
            rows = which == k
            tau = tau_s[rows]
            f_dc = burst.doppler_centroid_hz(tau)
            rate = burst.fm_rate_hz_s(tau)
            k_s = 2.0 * np.asarray(speed_m_s)[rows] * self.steering_rate_rad_s / wavelength_m
            k_t = rate * k_s / (rate - k_s)
            tau_0 = self.first_range_time_s
            eta_ref = (-f_dc / rate + burst.doppler_centroid_hz(tau_0)
                       / burst.fm_rate_hz_s(tau_0))
            eta = (time_utc[rows] - burst.mid_time) / np.timedelta64(1, "s")
            f[rows] = f_dc + k_t * (eta - eta_ref)
            k_a[rows] = rate
        return f, k_a

    def to_mapping(self) -> dict:
        """A TOML-ready table (the keys of :meth:`from_mapping`)."""
        return {"steering_rate_rad_s": self.steering_rate_rad_s,
                "chirp_rate_hz_s": self.chirp_rate_hz_s,
                "first_range_time_s": self.first_range_time_s,
                "bursts": [{"mid_time": str(b.mid_time), "dc_t0_s": b.dc_t0_s,
                            "dc_coefficients": list(b.dc_coefficients), "fm_t0_s": b.fm_t0_s,
                            "fm_coefficients": list(b.fm_coefficients)} for b in self.bursts]}

    @classmethod
    def from_mapping(cls, table: Mapping, where: str) -> DopplerHistory:
        """From a ``[doppler]`` table: ``steering_rate_rad_s``, ``chirp_rate_hz_s``,
        ``first_range_time_s`` and ``[[doppler.bursts]]`` with ``mid_time`` (UTC),
        ``dc_t0_s``, ``dc_coefficients``, ``fm_t0_s``, ``fm_coefficients``."""
        def number(mapping: Mapping, key: str, at: str) -> float:
            value = mapping.get(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{at}.{key}: expected a number, got {value!r}")
            return float(value)

        def numbers(mapping: Mapping, key: str, at: str) -> tuple[float, ...]:
            value = mapping.get(key)
            if not (isinstance(value, list) and value and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                raise InputError(f"{at}.{key}: expected a list of numbers, got {value!r}")
            return tuple(float(v) for v in value)

        if not isinstance(table, Mapping):
            raise InputError(f"{where}: expected a table")
        bursts = table.get("bursts")
        if not isinstance(bursts, list) or not bursts:
            raise InputError(f"{where}.bursts: expected a list of burst tables")
        parsed = []
        for k, burst in enumerate(bursts):
            at = f"{where}.bursts[{k}]"
            if not isinstance(burst, Mapping):
                raise InputError(f"{at}: expected a table")
            try:
                mid = np.datetime64(str(burst.get("mid_time")).rstrip("Z"), "ns")
            except ValueError:
                raise InputError(f"{at}.mid_time: expected a UTC time, got "
                                 f"{burst.get('mid_time')!r}") from None
            if np.isnat(mid):
                raise InputError(f"{at}.mid_time: expected a UTC time")
            parsed.append(DopplerBurst(mid, number(burst, "dc_t0_s", at),
                                       numbers(burst, "dc_coefficients", at),
                                       number(burst, "fm_t0_s", at),
                                       numbers(burst, "fm_coefficients", at)))
        return cls(tuple(parsed), number(table, "steering_rate_rad_s", where),
                   number(table, "chirp_rate_hz_s", where),
                   number(table, "first_range_time_s", where))


def doppler_range_correction_m(doppler_hz: np.ndarray, chirp_rate_hz_s: float) -> np.ndarray:
    """(c/2) f / K_r, metres: what range–Doppler coupling took off the measured range,
    added back to it (module doc)."""
    return 0.5 * SPEED_OF_LIGHT_M_S * np.asarray(doppler_hz) / chirp_rate_hz_s


def geometric_fm_rate_hz_s(position_m: np.ndarray, velocity_m_s: np.ndarray,
                           acceleration_m_s2: np.ndarray, target_m: np.ndarray,
                           wavelength_m: float) -> np.ndarray:
    """(N,) azimuth FM rate of targets at their zero-Doppler time, Hz/s:
    k = −2 (|V|² + (S − P)·A) / (λ |S − P|), all (N, 3) ECEF."""
    los = np.asarray(position_m) - np.asarray(target_m)
    distance = np.linalg.norm(los, axis=1)
    return -2.0 * (np.einsum("ni,ni->n", velocity_m_s, velocity_m_s)
                   + np.einsum("ni,ni->n", los, acceleration_m_s2)) / (wavelength_m * distance)


def fm_rate_mismatch_correction_s(doppler_hz: np.ndarray, annotated_hz_s: np.ndarray,
                                  geometric_hz_s: np.ndarray) -> np.ndarray:
    """−f (1/k_geo − 1/k_a), seconds: added to the measured azimuth time (module doc)."""
    return -np.asarray(doppler_hz) * (1.0 / np.asarray(geometric_hz_s)
                                      - 1.0 / np.asarray(annotated_hz_s))
