"""Sub-pixel peak of a point scatterer in an SLC chip, its SCR and position precision.

Method (paper §1, "Sub-pixel peak"): interpolate the complex chip by zero-padding its 2-D
spectrum, take the amplitude maximum of the oversampled chip, and estimate the
signal-to-clutter ratio (SCR) that sets the precision of that position.

Interpolation
-------------
The band-limited (Fourier) interpolant of an N-sample axis is

    f(x) = 1/N · Σ_k w_k · S_k · exp(2πi k x / N),   k = c − ⌊N/2⌋ … c + ⌊N/2⌋,

with S the DFT of the samples (S_k = S_{k mod N}), c an integer band centre and, for even
N, the two end bins (the same alias, c ± N/2) each given half weight w = 1/2.  Sampling
f at x = j / oversample is *exactly* what zero-padding the ``fftshift``-ed spectrum
symmetrically gives, with the even-N Nyquist bin split between the two ends as
:func:`scipy.signal.resample` does (tested against it).  Without the split, an even axis
would keep the Nyquist bin on the negative side only: a real chip would interpolate to
complex values and the peak of a symmetric target would move.

The full 128× grid of a 64 × 48 chip would hold 50 million complex samples (0.8 GB), so
the interpolant is evaluated where it matters, by matrix DFTs (the "matrix-multiply
DFT" of Guizar-Sicairos et al. 2008): first on a 4× grid over the whole chip (or the
search window), then on the 1/oversample grid over ±0.5 pixel around that coarse maximum.
The samples are the zero-padded FFT's samples, not an approximation of them.

Band centre: an SLC's spectrum need not be centred on zero frequency (Doppler centroid
in azimuth, a demodulation offset in range).  Zero-padding must go into the spectral
gap, not through the occupied band, so c is the spectral centroid estimated from the
lag-one correlation ρ1 = Σ z*[k] z[k+1] / Σ |z|² (Madsen 1989), rounded to a whole DFT
bin; a whole-bin shift keeps the chip periodic (no leakage), unlike demodulating by a
fractional frequency.  It is applied only when |ρ1| ≥ 0.25: a flat (unweighted,
full-band) spectrum or one dominated by white noise gives |ρ1| ≈ 0 and a meaningless
phase, and then the band stays centred on zero frequency.  Real SLC clutter passes
through the same transfer function as the target, so it supports the estimate (ALOS
PALSAR chip of the tests: |ρ1| ≈ 0.47 in azimuth, 0.21 in range).  A real (amplitude)
chip has a Hermitian spectrum: c = 0.

Refinement: the grid maximum is refined by a 2-D quadratic least-squares fit to the 3×3
amplitudes around it (within one oversampled cell; skipped when the fit is not a
maximum).  At 128× this changes the position by < 1/256 pixel; it matters at small
oversampling factors.  :func:`peak_position_sigma_px` still adds the grid quantisation,
which is then conservative.

Conventions and traps
---------------------
- Coordinates are the chip's pixel coordinates, 0-based, with the *centre* of pixel 0
  at 0.0 (so the sample ``chip[i, j]`` sits at (i, j)); the first axis is line
  (azimuth), the second pixel (range).  A chip cut at (line0, pixel0) of an image gives
  image coordinates ``line0 + peak.line``, ``pixel0 + peak.pixel``.
- The interpolant is periodic over the chip: a target within a few pixels of the chip
  edge is smeared with the opposite edge.  Cut the chip with the target near its middle.
- A pixel is taken as one resolution cell (the clutter guard box and the precision model
  count in pixels).  For an SLC sampled finer than its resolution, widen the guard and
  scale the precision by resolution / pixel spacing.
"""

from __future__ import annotations

import logging
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Peak", "peak_position_sigma_px", "subpixel_peak"]

log = logging.getLogger(__name__)

MIN_CHIP_SIZE = 4
"""Smallest chip side (lines and pixels) accepted."""

CLUTTER_GUARD_PX = 3
"""Half-size, in pixels (≈ resolution cells), of the box around the peak kept out of the
clutter estimate."""

MAX_OVERSAMPLE = 4096
"""Largest oversampling factor accepted (the fine grid has (oversample + 3)² samples)."""

BAND_CENTRE_MIN_CORRELATION = 0.25
"""Smallest lag-one correlation coefficient |ρ1| for which the band is re-centred."""

_COARSE_OVERSAMPLE = 4


@dataclass(frozen=True)
class Peak:
    """The sub-pixel peak of a point scatterer in a chip.

    Attributes
    ----------
    line, pixel : float
        Peak position in the chip's pixel coordinates (0-based; the centre of pixel 0 is
        0.0), along the first (line, azimuth) and second (pixel, range) axis.
    amplitude : float
        Amplitude of the interpolated (oversampled) chip at the peak, in the chip's units.
    scr_db : float
        Signal-to-clutter ratio estimate, dB: peak power over the mean clutter power
        (see :func:`subpixel_peak`).  NaN when the chip has no pixel outside the guard
        box; inf when the clutter is exactly zero.
    oversample : int
        Oversampling factor used; the position grid is 1/oversample pixel.
    """

    line: float
    pixel: float
    amplitude: float
    scr_db: float
    oversample: int

    def __post_init__(self) -> None:
        if not (np.isfinite(self.line) and np.isfinite(self.pixel)):
            raise InputError(f"Peak: expected a finite position, got line={self.line!r}, "
                             f"pixel={self.pixel!r}")
        if not (np.isfinite(self.amplitude) and self.amplitude >= 0.0):
            raise InputError(f"Peak: expected a finite amplitude >= 0, got {self.amplitude!r}")
        _check_oversample(self.oversample)


def subpixel_peak(chip: np.ndarray, oversample: int = 128, *,
                  window: int | tuple[int, int] | None = None,
                  refine: bool = True,
                  clutter_guard_px: int = CLUTTER_GUARD_PX) -> Peak:
    """Sub-pixel peak of the brightest point target in a chip, by FFT oversampling.

    Parameters
    ----------
    chip : (L, P) array
        Complex SLC chip, lines (azimuth) × pixels (range), L, P ≥ 4.  A real array is
        taken as a real signal (e.g. an amplitude chip); a structured array with fields
        ``r`` and ``i`` (the NISAR / isce3 complex float16 layout) as complex.
    oversample : int
        Integer oversampling factor per axis (the paper: 128, a 1/128-pixel grid).
    window : int or (int, int), optional
        Half-size in pixels (lines, pixels) of the search box, centred on the chip centre
        ((L − 1)/2, (P − 1)/2); the peak is searched only there, while the whole chip is
        interpolated and used for the clutter.  Use it when a brighter scatterer may sit
        near the chip edge.  Default: the whole chip.
    refine : bool
        Refine the grid maximum by a 2-D quadratic fit within one oversampled cell.
    clutter_guard_px : int
        Half-size of the box around the peak excluded from the clutter estimate, pixels.

    Returns
    -------
    Peak
        Position (line, pixel) in chip pixel coordinates, peak amplitude, SCR in dB.

    Notes
    -----
    SCR estimator (as in Ketelaar 2009 and Dheenathayalan et al. 2018):
    ``SCR = |f(peak)|² / mean(|chip|²)`` over the original chip samples outside the box
    of ± ``clutter_guard_px`` pixels around the rounded peak.  The peak power includes the
    clutter under the peak (an upward bias of 10·log10(1 + 1/SCR) dB on average).  The
    target's own sidelobes outside the box count as clutter: for an unweighted sinc
    response in a 64 × 48 chip that floors the estimate near 47 dB; weighted (low
    sidelobe) SLCs and larger chips raise the floor.

    Examples
    --------
    >>> def target(n, x0):  # a point response band-limited to 80 % of the band
    ...     k = np.fft.fftfreq(n, 1 / n)
    ...     return np.fft.ifft(np.where(abs(k) <= 0.4 * n, np.exp(-2j * np.pi * k * x0 / n), 0))
    >>> chip = 1000 * np.outer(target(64, 20.37), target(48, 11.81))
    >>> p = subpixel_peak(chip)
    >>> round(p.line, 4), round(p.pixel, 4), p.oversample
    (20.37, 11.81, 128)
    """
    z = _as_chip(chip)
    _check_oversample(oversample)
    guard = _check_guard(clutter_guard_px)
    n_lines, n_pixels = z.shape
    search = _search_box(window, z.shape)

    is_real = not np.iscomplexobj(z)
    spectrum = np.fft.fft2(z)
    if is_real:
        centre = (0, 0)
    else:
        centre = (_band_centre(z, 0), _band_centre(z, 1))

    # coarse stage: a 4x grid over the search box
    coarse = min(_COARSE_OVERSAMPLE, oversample)
    lines_c = _grid(search[0], coarse)
    pixels_c = _grid(search[1], coarse)
    amp_c = np.abs(_evaluate(spectrum, centre, lines_c, pixels_c))
    i, j = np.unravel_index(np.argmax(amp_c), amp_c.shape)

    # fine stage: the 1/oversample grid over +-0.5 pixel (+1 cell) around the coarse max
    half = oversample // 2 + 1
    k_line = int(round(lines_c[i] * oversample)) + np.arange(-half, half + 1)
    k_pixel = int(round(pixels_c[j] * oversample)) + np.arange(-half, half + 1)
    lines_f = k_line / oversample
    pixels_f = k_pixel / oversample
    amp_f = np.abs(_evaluate(spectrum, centre, lines_f, pixels_f))
    i, j = np.unravel_index(np.argmax(amp_f), amp_f.shape)
    line, pixel = float(lines_f[i]), float(pixels_f[j])
    amplitude = float(amp_f[i, j])

    if refine and 0 < i < amp_f.shape[0] - 1 and 0 < j < amp_f.shape[1] - 1:
        d_line, d_pixel = _quadratic_offset(amp_f[i - 1:i + 2, j - 1:j + 2])
        if d_line != 0.0 or d_pixel != 0.0:
            line += d_line / oversample
            pixel += d_pixel / oversample
            value = abs(_evaluate(spectrum, centre, np.array([line]), np.array([pixel]))[0, 0])
            amplitude = max(amplitude, float(value))

    # the interpolant is periodic: report the position inside the chip, [-0.5, N - 0.5)
    line = (line + 0.5) % n_lines - 0.5
    pixel = (pixel + 0.5) % n_pixels - 0.5

    scr_db = _scr_db(z, amplitude, line, pixel, guard)
    log.debug("sub-pixel peak at line %.4f, pixel %.4f (x%d), SCR %.1f dB",
              line, pixel, oversample, scr_db)
    return Peak(line=line, pixel=pixel, amplitude=amplitude, scr_db=scr_db,
                oversample=int(oversample))


def peak_position_sigma_px(scr_db: np.ndarray | float, oversample: np.ndarray | int = 128
                           ) -> np.ndarray | float:
    """Theoretical 1-σ of a point target's peak position, in pixels, per axis.

    ``σ² = σ_SCR² + σ_q²`` with

    - ``σ_SCR = sqrt(3) / (π · sqrt(2 · SCR))``: the Cramér-Rao-type bound for the
      position of a sinc-shaped point response in white clutter (Stein 1981; Bamler &
      Eineder 2005), SCR linear, in resolution cells (= pixels here);
    - ``σ_q = (1 / oversample) / sqrt(12)``: the uniform quantisation of the
      1/oversample grid (conservative when the peak is refined).

    Scalars give a float, arrays an array of the broadcast shape (like a NumPy ufunc).
    For an SLC sampled finer than its resolution, scale σ_SCR by resolution / spacing.

    Parameters
    ----------
    scr_db : float or array
        Signal-to-clutter ratio, dB (inf allowed: quantisation only).
    oversample : int or array
        Oversampling factor(s) of the peak search, ≥ 1.

    Examples
    --------
    >>> round(peak_position_sigma_px(30.0, 128), 4)  # a trihedral CR at 30 dB
    0.0125
    >>> peak_position_sigma_px([20.0, 40.0], 128).round(4).tolist()
    [0.0391, 0.0045]
    """
    scr = np.asarray(scr_db, dtype=np.float64)
    factor = np.asarray(oversample, dtype=np.float64)
    if np.any(np.isnan(scr)):
        raise InputError("peak_position_sigma_px: scr_db contains NaN")
    if np.any(~np.isfinite(factor)) or np.any(factor < 1.0):
        raise InputError(f"peak_position_sigma_px: expected oversample >= 1, got {oversample!r}")
    scr_linear = 10.0 ** (scr / 10.0)
    sigma_scr = np.sqrt(3.0) / (np.pi * np.sqrt(2.0 * scr_linear))
    sigma_q = (1.0 / factor) / np.sqrt(12.0)
    sigma = np.hypot(sigma_scr, sigma_q)
    if sigma.ndim == 0:
        return float(sigma)
    return sigma


# --- helpers -------------------------------------------------------------------------


def _as_chip(chip: np.ndarray) -> np.ndarray:
    """The chip as a float64 or complex128 2-D array, validated."""
    arr = np.asarray(chip)
    if arr.dtype.names is not None:
        if {"r", "i"} <= set(arr.dtype.names):
            arr = arr["r"].astype(np.float64) + 1j * arr["i"].astype(np.float64)
        else:
            raise InputError(f"chip: expected a numeric array or fields ('r', 'i'), got "
                             f"fields {arr.dtype.names}")
    if arr.ndim != 2:
        raise InputError(f"chip: expected a 2-D array (lines, pixels), got shape {arr.shape}")
    if arr.shape[0] < MIN_CHIP_SIZE or arr.shape[1] < MIN_CHIP_SIZE:
        raise InputError(f"chip: expected at least {MIN_CHIP_SIZE} x {MIN_CHIP_SIZE} "
                         f"samples, got {arr.shape[0]} x {arr.shape[1]}")
    if np.iscomplexobj(arr):
        arr = arr.astype(np.complex128)
    elif arr.dtype.kind in "biuf":
        arr = arr.astype(np.float64)
    else:
        raise InputError(f"chip: expected real or complex numbers, got dtype {arr.dtype}")
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(v) for v in np.argwhere(bad)[0])
        raise InputError(f"chip: {int(bad.sum())} NaN or infinite samples (first at "
                         f"line {first[0]}, pixel {first[1]}); mask or cut the chip")
    return arr


def _check_oversample(oversample: object) -> None:
    if isinstance(oversample, bool) or not isinstance(oversample, numbers.Integral):
        raise InputError(f"oversample: expected an integer >= 1, got {oversample!r}")
    if not 1 <= int(oversample) <= MAX_OVERSAMPLE:
        raise InputError(f"oversample: expected an integer in 1..{MAX_OVERSAMPLE}, "
                         f"got {oversample}")


def _check_guard(guard: object) -> int:
    if isinstance(guard, bool) or not isinstance(guard, numbers.Integral) or int(guard) < 0:
        raise InputError(f"clutter_guard_px: expected an integer >= 0, got {guard!r}")
    return int(guard)


def _search_box(window: int | tuple[int, int] | None, shape: tuple[int, ...]
                ) -> tuple[tuple[int, int], tuple[int, int]]:
    """Inclusive (first, last) sample of the search box on each axis."""
    if window is None:
        return (0, shape[0] - 1), (0, shape[1] - 1)
    halves = (window, window) if np.ndim(window) == 0 else tuple(window)  # type: ignore[arg-type]
    if len(halves) != 2 or not all(isinstance(h, numbers.Integral) and not isinstance(h, bool)
                                   and h >= 0 for h in halves):
        raise InputError(f"window: expected a half-size >= 0 in pixels, or (lines, pixels), "
                         f"got {window!r}")
    box = []
    for size, h in zip(shape, halves):
        mid = (size - 1) / 2.0
        first = max(0, int(np.ceil(mid - h)))
        last = min(size - 1, int(np.floor(mid + h)))
        box.append((first, last))
    return box[0], box[1]


def _grid(span: tuple[int, int], factor: int) -> np.ndarray:
    """Positions first − 0.5 … last + 0.5 on a 1/factor grid (whole multiples of 1/factor)."""
    first, last = span
    k = np.arange(int(np.floor((first - 0.5) * factor)), int(np.ceil((last + 0.5) * factor)) + 1)
    return k / factor


def _band_centre(z: np.ndarray, axis: int) -> int:
    """Spectral centroid along an axis, in whole DFT bins (lag-one correlation phase)."""
    n = z.shape[axis]
    a = np.take(z, np.arange(1, n), axis=axis)
    b = np.take(z, np.arange(0, n - 1), axis=axis)
    corr = np.vdot(b, a)  # sum conj(z[k]) z[k+1]
    energy = float(np.vdot(z, z).real)
    if energy == 0.0 or abs(corr) < BAND_CENTRE_MIN_CORRELATION * energy:
        return 0  # flat (full-band) or white spectrum: no centroid to speak of
    return int(round(np.angle(corr) / (2.0 * np.pi) * n))


def _dft_matrix(n: int, centre: int, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(len(positions), K) matrix of the band-limited interpolant, and the K bin indices."""
    half = n // 2
    k = np.arange(centre - half, centre + half + 1)  # N + 1 bins if N even, N if odd
    weights = np.ones(k.size)
    if n % 2 == 0:
        weights[0] = weights[-1] = 0.5  # the Nyquist bin split between the two band ends
    phase = np.exp(2j * np.pi * np.outer(positions, k) / n)
    return phase * weights / n, np.mod(k, n)


def _evaluate(spectrum: np.ndarray, centre: tuple[int, int], lines: np.ndarray,
              pixels: np.ndarray) -> np.ndarray:
    """The interpolated chip on the grid lines × pixels (chip pixel coordinates)."""
    a, k_line = _dft_matrix(spectrum.shape[0], centre[0], lines)
    b, k_pixel = _dft_matrix(spectrum.shape[1], centre[1], pixels)
    return a @ spectrum[np.ix_(k_line, k_pixel)] @ b.T


def _quadratic_offset(values: np.ndarray) -> tuple[float, float]:
    """Offset (cells, each within ±1) of the maximum of a quadratic fitted to 3×3 values."""
    u, v = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij")
    design = np.stack([np.ones(9), u.ravel(), v.ravel(), u.ravel() ** 2,
                       u.ravel() * v.ravel(), v.ravel() ** 2], axis=1)
    c = np.linalg.lstsq(design, values.ravel(), rcond=None)[0]
    hessian = np.array([[2.0 * c[3], c[4]], [c[4], 2.0 * c[5]]])
    if not (hessian[0, 0] < 0.0 and np.linalg.det(hessian) > 0.0):
        return 0.0, 0.0  # not a maximum: keep the grid point
    offset = np.linalg.solve(hessian, -c[1:3])
    if np.any(np.abs(offset) > 1.0):
        return 0.0, 0.0
    return float(offset[0]), float(offset[1])


def _scr_db(z: np.ndarray, amplitude: float, line: float, pixel: float, guard: int) -> float:
    """10·log10(peak power / mean clutter power outside the ±guard box around the peak)."""
    n_lines, n_pixels = z.shape
    rows = np.abs(np.arange(n_lines) - int(round(line))) > guard
    cols = np.abs(np.arange(n_pixels) - int(round(pixel))) > guard
    outside = rows[:, None] | cols[None, :]
    if not outside.any():
        log.warning("no clutter pixels outside the +-%d px box in a %d x %d chip: SCR is NaN",
                    guard, n_lines, n_pixels)
        return float("nan")
    clutter = float(np.mean(np.abs(z[outside]) ** 2))
    peak_power = amplitude ** 2
    if clutter == 0.0:
        return float("inf")
    if peak_power == 0.0:
        return float("-inf")
    return float(10.0 * np.log10(peak_power / clutter))
