"""Cross range, the third radar coordinate, and its precision (paper eqs. 7–12).

Cross range c is measured perpendicular to the line of sight in the zero-Doppler plane,
positive upwards (the convention of :mod:`pcassoc.sar.covariance`), relative to a
reference point R.  PSI gives it as a look-angle change, ``c_P = r_P · θ_PR`` (eq. 7),
or equivalently from a height difference: ``c = Δh / sin θ``.

Geometry of ``c = Δh / sin θ``
------------------------------
In the zero-Doppler plane let the line of sight from the sensor to the target point down
at incidence θ from the local vertical: its unit vector is ``(sin θ, −cos θ)`` in
(ground range, up).  The cross-range direction is perpendicular to it, pointing up:
``(cos θ, sin θ)`` — elevation θ above the horizontal (90° − θ from the vertical).  Two points at the
same slant range and azimuth but different look angles are separated, to first order,
along this direction only, so a cross-range offset c changes height by ``Δh = c · sin θ``
(and ground range by ``c · cos θ``).  Hence ``c = Δh / sin θ``.  Assumptions: the range
is kept (the offset is a pure look-angle change), ``|c| ≪ r`` (arc ≈ chord), and θ is the
incidence on the local ellipsoid at the point; Earth curvature between P and R is ignored.
The same projection turns a reference-height error σ_H,R into σ_c,R = σ_H,R / sin θ_R
(docs/method.md §2).

Precision
---------
``σ_c² = σ_c,orb² + σ_c,SCR² + σ_c,R²`` (eqs. 8–12), see :func:`cross_range_sigma_m`;
for a stack of interferograms, :func:`cross_range_least_squares`.

Phase convention
----------------
The interferometric phase of interferogram k, relative to R, is taken as
``φ_k = −(4π / λ) · (B⊥,k / r) · c`` — the usual height-to-phase relation
``φ = −4π B⊥ h / (λ r sin θ)`` with ``h = c sin θ``.  A processor with the opposite sign
convention for B⊥ (or for the phase) should flip the sign of its baselines.

Units: SI everywhere (m, rad); SCR is a linear power ratio, in dB only in ``*_db`` names;
angles in degrees only in ``*_deg`` names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = [
    "MIN_SCR_DB",
    "CrossRangeSigma",
    "cross_range_from_height",
    "cross_range_from_look_angle",
    "cross_range_least_squares",
    "cross_range_sigma_m",
    "height_from_cross_range",
    "phase_sigma_rad",
    "scr_from_db",
]

#: Lowest SCR (dB) for which the phase-precision approximation is used (docs/method.md §2).
MIN_SCR_DB = 1.0


# --------------------------------------------------------------------------- checks
def _array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array of at least one dimension."""
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numbers, got {value!r}") from exc
    return arr


def _where(index: tuple[int, ...]) -> str:
    if len(index) == 1:
        return f"row {index[0]}"
    return f"row {index[0]}, column {', '.join(str(i) for i in index[1:])}"


def _check_finite(name: str, arr: np.ndarray) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}: {_where(index)} must be finite, got {arr[index]}")


def _check_positive(name: str, arr: np.ndarray, unit: str) -> None:
    _check_finite(name, arr)
    bad = arr <= 0
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}: {_where(index)} must be > 0 {unit}, got {arr[index]}")


def _sin_incidence(name: str, incidence_deg: object) -> np.ndarray:
    theta = _array(name, incidence_deg)
    _check_finite(name, theta)
    bad = (theta <= 0) | (theta >= 90)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"{name}: {_where(index)} must be in (0, 90) deg, got {theta[index]}")
    return np.sin(np.radians(theta))


def _broadcast(**arrays: np.ndarray) -> list[np.ndarray]:
    try:
        return list(np.broadcast_arrays(*arrays.values()))
    except ValueError as exc:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in arrays.items())
        raise InputError(f"shape mismatch: cannot broadcast {shapes}") from exc


# --------------------------------------------------------------------------- geometry
def cross_range_from_look_angle(slant_range_m: np.ndarray,
                                look_angle_change_rad: np.ndarray) -> np.ndarray:
    """Cross range c_P = r_P · θ_PR (paper eq. 7), metres.

    Parameters
    ----------
    slant_range_m : (N,) array_like
        Slant range r_P of each scatterer, m.
    look_angle_change_rad : (N,) array_like
        Look-angle change θ_PR relative to the reference point R (from PSI), rad.

    Returns
    -------
    (N,) ndarray
        Cross range relative to R, m, positive upwards.

    Examples
    --------
    >>> cross_range_from_look_angle(850e3, 1e-4).round(6).tolist()
    [85.0]
    """
    r = _array("slant_range_m", slant_range_m)
    dtheta = _array("look_angle_change_rad", look_angle_change_rad)
    _check_positive("slant_range_m", r, "m")
    _check_finite("look_angle_change_rad", dtheta)
    r, dtheta = _broadcast(slant_range_m=r, look_angle_change_rad=dtheta)
    return r * dtheta


def cross_range_from_height(relative_height_m: np.ndarray,
                            incidence_deg: np.ndarray) -> np.ndarray:
    """Cross range of a height difference Δh to the reference point, c = Δh / sin θ, m.

    See the module docstring for the derivation: the cross-range axis is perpendicular to
    the line of sight in the zero-Doppler plane, so at fixed range a cross-range step c
    rises by c · sin θ.

    Parameters
    ----------
    relative_height_m : (N,) array_like
        Height of the scatterer minus that of the reference point, m.
    incidence_deg : (N,) array_like or scalar
        Local incidence angle θ, degrees, in (0, 90).

    Returns
    -------
    (N,) ndarray
        Cross range, m.

    Examples
    --------
    >>> cross_range_from_height(50.0, 24.2).round(2).tolist()  # a target 50 m high
    [121.97]
    """
    dh = _array("relative_height_m", relative_height_m)
    _check_finite("relative_height_m", dh)
    sin_t = _sin_incidence("incidence_deg", incidence_deg)
    dh, sin_t = _broadcast(relative_height_m=dh, incidence_deg=sin_t)
    return dh / sin_t


def height_from_cross_range(cross_range_m: np.ndarray,
                            incidence_deg: np.ndarray) -> np.ndarray:
    """Height relative to the reference point of a cross range, Δh = c · sin θ, m.

    The inverse of :func:`cross_range_from_height`.

    Examples
    --------
    >>> height_from_cross_range(cross_range_from_height(50.0, 24.2), 24.2).round(9).tolist()
    [50.0]
    """
    c = _array("cross_range_m", cross_range_m)
    _check_finite("cross_range_m", c)
    sin_t = _sin_incidence("incidence_deg", incidence_deg)
    c, sin_t = _broadcast(cross_range_m=c, incidence_deg=sin_t)
    return c * sin_t


# --------------------------------------------------------------------------- phase
def scr_from_db(scr_db: np.ndarray) -> np.ndarray:
    """Signal-to-clutter ratio as a linear power ratio, 10^(SCR_dB / 10).

    Examples
    --------
    >>> scr_from_db([10.0, 20.0]).tolist()
    [10.0, 100.0]
    """
    db = _array("scr_db", scr_db)
    _check_finite("scr_db", db)
    return 10.0 ** (db / 10.0)


def phase_sigma_rad(scr: np.ndarray) -> np.ndarray:
    """Interferometric phase precision from the SCR, σ_φ ≈ sqrt(2 / (2·SCR − 0.55)), rad.

    As stated in docs/method.md §2; the approximation is used only for
    SCR > 1 dB.

    Parameters
    ----------
    scr : (N,) array_like
        Signal-to-clutter ratio, **linear** power ratio (use :func:`scr_from_db`).

    Raises
    ------
    InputError
        For a non-finite SCR or one at or below 1 dB (naming the first bad row).

    Examples
    --------
    >>> phase_sigma_rad(scr_from_db(15.0)).round(4).tolist()
    [0.1786]
    """
    s = _array("scr", scr)
    _check_finite("scr", s)
    limit = 10.0 ** (MIN_SCR_DB / 10.0)
    bad = s <= limit
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        value = s[index]
        db = f"{10 * np.log10(value):.2f} dB" if value > 0 else "not a positive ratio"
        raise InputError(
            f"scr: {_where(index)} must be > {MIN_SCR_DB:g} dB ({limit:.4f} linear) for the "
            f"phase-precision approximation, got {value} ({db}); pass a linear ratio, "
            "not dB (see scr_from_db)")
    return np.sqrt(2.0 / (2.0 * s - 0.55))


# --------------------------------------------------------------------------- precision
@dataclass(frozen=True)
class CrossRangeSigma:
    """1-sigma cross-range precision and its three parts (paper eqs. 8–12), m, (N,)."""

    total_m: np.ndarray
    orbit_m: np.ndarray
    scr_m: np.ndarray
    reference_m: np.ndarray

    def __post_init__(self) -> None:
        shapes = {a.shape for a in (self.total_m, self.orbit_m, self.scr_m, self.reference_m)}
        if len(shapes) != 1:
            raise InputError(f"CrossRangeSigma: parts must share one shape, got {shapes}")


def cross_range_sigma_m(cross_range_m: np.ndarray, slant_range_m: np.ndarray,
                        perpendicular_baseline_m: np.ndarray, wavelength_m: float,
                        phase_sigma_rad: np.ndarray, baseline_sigma_m: np.ndarray,
                        reference_height_sigma_m: np.ndarray,
                        reference_incidence_deg: np.ndarray) -> CrossRangeSigma:
    """Cross-range precision σ_c = sqrt(σ_c,orb² + σ_c,SCR² + σ_c,R²) (paper eqs. 8–12).

    - σ_c,orb = |c_P⁰| / B⊥⁰ · σ_ε⊥: an orbit error ε⊥ in the perpendicular baseline
      scales the estimated cross range by (1 + ε⊥ / B⊥).
    - σ_c,SCR = λ r_P / (4π |B⊥|) · σ_φ: the phase noise mapped through
      φ = −(4π/λ)(B⊥/r) c.
    - σ_c,R = σ_H,R / sin θ_inc,R: the height error of the reference point, projected on
      cross range as in :func:`cross_range_from_height`.

    The same (effective) baseline B⊥ is used for the orbit and the SCR term.  All array
    arguments broadcast against each other (scalars or (N,)).

    Parameters
    ----------
    cross_range_m : (N,) array_like
        A-priori cross range c_P⁰ relative to the reference point, m.
    slant_range_m : (N,) array_like
        Slant range r_P, m.
    perpendicular_baseline_m : (N,) array_like or scalar
        Perpendicular baseline B⊥ (a mean or effective value for a stack), m, non-zero.
    wavelength_m : float
        Radar wavelength λ, m.
    phase_sigma_rad : (N,) array_like
        Interferometric phase precision σ_φ, rad (see :func:`phase_sigma_rad`).
    baseline_sigma_m : (N,) array_like or scalar
        Precision σ_ε⊥ of the perpendicular baseline (orbit error), m.
    reference_height_sigma_m : (N,) array_like or scalar
        Height precision σ_H,R of the reference point, m.
    reference_incidence_deg : (N,) array_like or scalar
        Incidence angle at the reference point, degrees.

    Returns
    -------
    CrossRangeSigma
        ``total_m`` and the parts ``orbit_m``, ``scr_m``, ``reference_m``, each (N,), m.

    Examples
    --------
    >>> s = cross_range_sigma_m(cross_range_from_height(50.0, 24.2), 850e3, 450.0,
    ...                         0.05623, phase_sigma_rad(scr_from_db(15.0)), 0.1,
    ...                         0.008, 24.2)
    >>> [round(float(x[0]), 3) for x in (s.orbit_m, s.scr_m, s.reference_m, s.total_m)]
    [0.027, 1.51, 0.02, 1.51]
    """
    c0 = _array("cross_range_m", cross_range_m)
    _check_finite("cross_range_m", c0)
    r = _array("slant_range_m", slant_range_m)
    _check_positive("slant_range_m", r, "m")
    b_perp = _array("perpendicular_baseline_m", perpendicular_baseline_m)
    _check_finite("perpendicular_baseline_m", b_perp)
    if (b_perp == 0).any():
        index = tuple(int(i) for i in np.argwhere(b_perp == 0)[0])
        raise InputError(f"perpendicular_baseline_m: {_where(index)} must be non-zero, "
                         "got 0 m (no height sensitivity)")
    lam = _array("wavelength_m", wavelength_m)
    _check_positive("wavelength_m", lam, "m")
    if lam.size != 1:
        raise InputError(f"wavelength_m: expected one value, got shape {lam.shape}")
    sigma_phi = _array("phase_sigma_rad", phase_sigma_rad)
    _check_positive("phase_sigma_rad", sigma_phi, "rad")
    sigma_eps = _array("baseline_sigma_m", baseline_sigma_m)
    sigma_h = _array("reference_height_sigma_m", reference_height_sigma_m)
    for name, arr in (("baseline_sigma_m", sigma_eps), ("reference_height_sigma_m", sigma_h)):
        _check_finite(name, arr)
        if (arr < 0).any():
            index = tuple(int(i) for i in np.argwhere(arr < 0)[0])
            raise InputError(f"{name}: {_where(index)} must be >= 0 m, got {arr[index]}")
    sin_t = _sin_incidence("reference_incidence_deg", reference_incidence_deg)
    c0, r, b_perp, sigma_phi, sigma_eps, sigma_h, sin_t = _broadcast(
        cross_range_m=c0, slant_range_m=r, perpendicular_baseline_m=b_perp,
        phase_sigma_rad=sigma_phi, baseline_sigma_m=sigma_eps,
        reference_height_sigma_m=sigma_h, reference_incidence_deg=sin_t)
    b_abs = np.abs(b_perp)
    orbit = np.abs(c0) / b_abs * sigma_eps
    scr = lam[0] * r / (4.0 * np.pi * b_abs) * sigma_phi
    reference = sigma_h / sin_t
    total = np.sqrt(orbit**2 + scr**2 + reference**2)
    return CrossRangeSigma(total_m=total, orbit_m=orbit, scr_m=scr, reference_m=reference)


# --------------------------------------------------------------------------- stack
def cross_range_least_squares(phase_rad: np.ndarray, perpendicular_baselines_m: np.ndarray,
                              slant_range_m: np.ndarray, wavelength_m: float,
                              phase_sigma_rad: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Cross range of each scatterer from a stack of K interferograms, weighted LSQ.

    Model, per scatterer n and interferogram k (see the module's phase convention)::

        φ_nk = a_nk · c_n + e_nk,   a_nk = −(4π / λ) · B⊥,k / r_n,   e_nk ~ N(0, σ_nk²)

    with weights w_nk = 1/σ_nk² the estimate and its precision are::

        ĉ_n = Σ_k w_nk a_nk φ_nk / Σ_k w_nk a_nk²,   σ_ĉ,n = (Σ_k w_nk a_nk²)^(−1/2)

    For one σ_φ per scatterer (the usual case) the weights cancel in ĉ and::

        σ_ĉ = (λ r / 4π) · σ_φ / sqrt(Σ_k B⊥,k²)

    For a single interferogram (K = 1) sqrt(Σ B⊥²) = |B⊥|, so
    σ_ĉ = λ r σ_φ / (4π |B⊥|): exactly σ_c,SCR of :func:`cross_range_sigma_m`.
    With K baselines the precision depends on their root-sum-square, not on one B⊥.

    Assumptions: the phases are unwrapped, referenced to the reference point R (whose
    cross range is 0), and free of atmosphere, orbit error and deformation (or already
    corrected for them); the model has no phase offset, so B⊥,k must be measured from
    the same master as the phases.  The σ returned covers phase noise only (add
    σ_c,orb and σ_c,R as in :func:`cross_range_sigma_m`).

    Parameters
    ----------
    phase_rad : (N, K) array_like
        Unwrapped interferometric phase of each scatterer relative to R, rad.
    perpendicular_baselines_m : (K,) array_like
        Perpendicular baseline of each interferogram, m (the sign convention above).
    slant_range_m : (N,) array_like or scalar
        Slant range of each scatterer, m.
    wavelength_m : float
        Radar wavelength λ, m.
    phase_sigma_rad : (N,) or (N, K) array_like or scalar
        Phase precision σ_φ per scatterer, or per scatterer and interferogram, rad.

    Returns
    -------
    c_m : (N,) ndarray
        Cross range relative to R, m, positive upwards.
    sigma_c_m : (N,) ndarray
        Its 1-sigma precision from the phase noise, m.

    Raises
    ------
    InputError
        For a shape mismatch (naming the arguments), a non-finite value (naming the
        argument, row and column), all-zero baselines, or non-positive ranges/sigmas.

    Examples
    --------
    >>> b = np.array([-300.0, 100.0, 450.0])
    >>> phase = -4 * np.pi / 0.05623 * b / 850e3 * 20.0  # a scatterer at c = 20 m
    >>> c, s = cross_range_least_squares(phase[None, :], b, 850e3, 0.05623, 0.1)
    >>> c.round(6).tolist(), s.round(3).tolist()
    ([20.0], [0.692])
    """
    phase = _array("phase_rad", phase_rad)
    if phase.ndim != 2:
        raise InputError(f"phase_rad: expected shape (N, K), got {phase.shape}")
    n, k = phase.shape
    b_perp = _array("perpendicular_baselines_m", perpendicular_baselines_m)
    if b_perp.shape != (k,):
        raise InputError(f"perpendicular_baselines_m: expected shape ({k},) to match "
                         f"phase_rad {phase.shape}, got {b_perp.shape}")
    _check_finite("perpendicular_baselines_m", b_perp)
    if not (b_perp**2).sum() > 0:
        raise InputError("perpendicular_baselines_m: all baselines are 0 m "
                         "(sum of B⊥² is 0), cross range is not observable")
    _check_finite("phase_rad", phase)
    r = _array("slant_range_m", slant_range_m)
    if r.shape not in ((1,), (n,)):
        raise InputError(f"slant_range_m: expected shape ({n},) to match phase_rad "
                         f"{phase.shape}, got {r.shape}")
    _check_positive("slant_range_m", r, "m")
    lam = _array("wavelength_m", wavelength_m)
    if lam.size != 1:
        raise InputError(f"wavelength_m: expected one value, got shape {lam.shape}")
    _check_positive("wavelength_m", lam, "m")
    sigma = _array("phase_sigma_rad", phase_sigma_rad)
    if sigma.ndim == 1:
        if sigma.shape not in ((1,), (n,)):
            raise InputError(f"phase_sigma_rad: expected shape ({n},) or ({n}, {k}) to "
                             f"match phase_rad {phase.shape}, got {sigma.shape}")
        sigma = sigma[:, None]
    elif sigma.shape != (n, k):
        raise InputError(f"phase_sigma_rad: expected shape ({n},) or ({n}, {k}) to "
                         f"match phase_rad {phase.shape}, got {sigma.shape}")
    _check_positive("phase_sigma_rad", sigma, "rad")

    design = -4.0 * np.pi / lam[0] * b_perp[None, :] / np.broadcast_to(r, (n,))[:, None]
    weights = np.broadcast_to(1.0 / sigma**2, (n, k))
    normal = (weights * design**2).sum(axis=1)
    c = (weights * design * phase).sum(axis=1) / normal
    return c, 1.0 / np.sqrt(normal)
