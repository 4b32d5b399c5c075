"""Sub-pixel peak: planted point targets, scipy equivalence, precision model, the ALOS CR."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.signal import resample

from conftest import one_line, shared_file
from pcassoc.errors import InputError
from pcassoc.sar.peak import Peak, peak_position_sigma_px, subpixel_peak

ALOS_CR = "corner_reflectors/isce3/calib_RSLC_ALPSRP025826990_RIO_BRANCO_CR.h5"
RSLC_HH = "/science/LSAR/RSLC/swaths/frequencyA/HH"

TRUE_LINE, TRUE_PIXEL = 20.37, 11.81


def _sinc_target(shape, line=TRUE_LINE, pixel=TRUE_PIXEL, amplitude=1.0, phase=0.0):
    """An unweighted 2-D sinc point response (truncated to the chip, as in an SLC)."""
    n = np.arange(shape[0])[:, None]
    m = np.arange(shape[1])[None, :]
    return amplitude * np.exp(1j * phase) * np.sinc(n - line) * np.sinc(m - pixel)


def _bandlimited_target(shape, line, pixel, keep=0.8):
    """A point target built in the spectrum: band-limited over ``keep`` of each axis, so the
    Fourier interpolant is exact (a real SLC's spectral gap, without truncation error)."""
    axes = []
    for n, x0 in zip(shape, (line, pixel)):
        k = np.fft.fftfreq(n, 1.0 / n)
        band = np.abs(k) <= keep * n / 2
        spectrum = np.where(band, np.exp(-2j * np.pi * k * x0 / n), 0.0)
        axes.append(np.fft.ifft(spectrum) * n / band.sum())
    return axes[0][:, None] * axes[1][None, :]


def _clutter(shape, power, rng):
    """Circular complex Gaussian clutter with E|c|² = power."""
    return np.sqrt(power / 2.0) * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))


# --- planted truth -----------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(64, 48), (63, 47), (64, 47), (63, 48)])
@pytest.mark.parametrize("kind", ["complex", "real"])
def test_sinc_target_found_within_two_hundredths_even_and_odd(shape, kind):
    chip = _sinc_target(shape, phase=0.7)
    if kind == "real":
        chip = _sinc_target(shape).real
    peak = subpixel_peak(chip)
    assert isinstance(peak, Peak) and peak.oversample == 128
    # the residual (< 0.01 px) is the sinc truncated to the chip, not the interpolation
    assert abs(peak.line - TRUE_LINE) < 0.02
    assert abs(peak.pixel - TRUE_PIXEL) < 0.02
    assert peak.amplitude == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("shape", [(64, 48), (63, 47), (32, 33)])
def test_bandlimited_target_is_recovered_exactly(shape):
    # pixel-centre convention: sample chip[i, j] sits at (i, j); a target at (3.0, 5.0)
    # peaks on that sample, one at 10.5 between samples 10 and 11
    for line, pixel in [(3.0, 5.0), (10.5, 7.25), (TRUE_LINE, TRUE_PIXEL)]:
        peak = subpixel_peak(_bandlimited_target(shape, line, pixel))
        assert peak.line == pytest.approx(line, abs=1e-4)
        assert peak.pixel == pytest.approx(pixel, abs=1e-4)
        assert peak.amplitude == pytest.approx(1.0, abs=1e-6)


def test_grid_without_refinement_is_the_oversampling_grid():
    peak = subpixel_peak(_bandlimited_target((64, 48), TRUE_LINE, TRUE_PIXEL), refine=False)
    assert peak.line * 128 == pytest.approx(round(TRUE_LINE * 128))
    assert peak.pixel * 128 == pytest.approx(round(TRUE_PIXEL * 128))


@pytest.mark.parametrize("scr_db", [15.0, 25.0, 35.0])
def test_point_target_in_clutter_position_and_scr(scr_db):
    rng = np.random.default_rng(20180611)
    shape = (64, 48)
    amplitude = 100.0
    clutter_power = amplitude**2 / 10.0 ** (scr_db / 10.0)
    chip = _sinc_target(shape, amplitude=amplitude, phase=1.1) + _clutter(shape, clutter_power, rng)
    peak = subpixel_peak(chip)
    sigma = peak_position_sigma_px(scr_db, 128)
    tolerance = max(0.02, 4.0 * sigma)  # 0.02 px at 35 dB (σ ≈ 0.007 px)
    assert abs(peak.line - TRUE_LINE) < tolerance
    assert abs(peak.pixel - TRUE_PIXEL) < tolerance
    assert peak.scr_db == pytest.approx(scr_db, abs=2.0)


def test_demodulated_band_for_an_offset_spectrum():
    # a Doppler-centroid offset of 0.3 cycles/line: the band straddles the azimuth
    # Nyquist frequency; padding must go into the spectral gap, not through the band
    shape = (64, 48)
    lines = np.arange(shape[0])[:, None]
    chip = _bandlimited_target(shape, TRUE_LINE, TRUE_PIXEL, keep=0.6)
    chip = chip * np.exp(2j * np.pi * 0.3 * lines)
    peak = subpixel_peak(chip)
    assert peak.line == pytest.approx(TRUE_LINE, abs=1e-3)
    assert peak.pixel == pytest.approx(TRUE_PIXEL, abs=1e-3)
    assert peak.amplitude == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("shape", [(16, 12), (15, 13), (16, 13)])
def test_same_samples_as_scipy_resample_along_both_axes(shape):
    # real chip (Hermitian spectrum): the 4x grid maximum equals scipy.signal.resample's,
    # which splits the even-size Nyquist bin as we do
    rng = np.random.default_rng(7)
    chip = 5.0 * _sinc_target(shape, line=7.3, pixel=5.6).real + rng.standard_normal(shape)
    up = resample(resample(chip, 4 * shape[0], axis=0), 4 * shape[1], axis=1)
    i, j = np.unravel_index(np.argmax(np.abs(up)), up.shape)
    peak = subpixel_peak(chip, 4, refine=False)
    assert (peak.line, peak.pixel) == (i / 4, j / 4)
    assert peak.amplitude == pytest.approx(abs(up[i, j]), rel=1e-10)


def test_search_window_ignores_a_brighter_target_at_the_edge():
    shape = (64, 48)
    chip = _sinc_target(shape, line=30.2, pixel=22.6) + _sinc_target(shape, 4.4, 3.3, 3.0)
    assert subpixel_peak(chip).line == pytest.approx(4.4, abs=0.05)
    peak = subpixel_peak(chip, window=(8, 8))
    assert peak.line == pytest.approx(30.2, abs=0.05)
    assert peak.pixel == pytest.approx(22.6, abs=0.05)


def test_smallest_chip_has_no_clutter_estimate(caplog):
    chip = _bandlimited_target((4, 4), 1.6, 2.2, keep=0.5)
    with caplog.at_level(logging.WARNING, logger="pcassoc.sar.peak"):
        peak = subpixel_peak(chip)
    assert np.isnan(peak.scr_db)
    assert "no clutter pixels" in caplog.text


# --- precision model ---------------------------------------------------------------------


def test_sigma_formula_and_broadcasting():
    scr = 10.0 ** (30.0 / 10.0)
    expected = np.hypot(np.sqrt(3.0) / (np.pi * np.sqrt(2.0 * scr)), 1.0 / 128 / np.sqrt(12.0))
    assert peak_position_sigma_px(30.0, 128) == pytest.approx(expected)
    assert isinstance(peak_position_sigma_px(30.0), float)
    out = peak_position_sigma_px(np.array([[10.0], [20.0]]), np.array([1, 16, 128]))
    assert out.shape == (2, 3)
    assert np.all(np.diff(out, axis=0) < 0) and np.all(np.diff(out, axis=1) < 0)
    # infinite SCR: quantisation only
    assert peak_position_sigma_px(np.inf, 8) == pytest.approx(1.0 / 8 / np.sqrt(12.0))


def test_sigma_matches_monte_carlo_scatter():
    # the CRB-type formula against the spread of estimates of a planted target, 20 dB
    rng = np.random.default_rng(1981)
    shape, scr_db, trials = (32, 32), 20.0, 100
    power = 10.0 ** (-scr_db / 10.0)
    errors = []
    for _ in range(trials):
        chip = _sinc_target(shape, line=15.37, pixel=16.81) + _clutter(shape, power, rng)
        peak = subpixel_peak(chip, 16)
        errors.append((peak.line - 15.37, peak.pixel - 16.81))
    observed = np.std(np.asarray(errors), axis=0)
    predicted = peak_position_sigma_px(scr_db, 16)
    assert np.all(observed / predicted > 0.75) and np.all(observed / predicted < 1.35)


# --- the real ALOS-1 PALSAR corner reflector ---------------------------------------------


@pytest.mark.shared_data
def test_alos_palsar_corner_reflector():
    h5py = pytest.importorskip("h5py")
    with h5py.File(shared_file(ALOS_CR), "r") as f:
        raw = f[RSLC_HH][()]  # complex float16 stored as fields ('r', 'i')
    chip = raw["r"].astype(np.float64) + 1j * raw["i"].astype(np.float64)
    assert chip.shape == (100, 50)

    peak = subpixel_peak(chip)
    print(f"ALOS HH CR: line {peak.line:.3f}, pixel {peak.pixel:.3f}, "
          f"SCR {peak.scr_db:.1f} dB, sigma {peak_position_sigma_px(peak.scr_db):.4f} px")
    # the complex peak agrees with the radar-coded reflector (line ≈ 50.11, column ≈ 25.21)
    assert peak.line == pytest.approx(50.11, abs=0.02)
    assert peak.pixel == pytest.approx(25.21, abs=0.02)
    assert 30.0 < peak.scr_db < 40.0
    # the structured array is accepted as it is stored
    assert subpixel_peak(raw) == peak

    # interpolating the detected amplitude instead (not band-limited: detection doubles
    # the bandwidth, so its Fourier interpolation aliases) gives the reference value
    # (50.07, 25.14) of the data README, 0.07 px off in range
    amplitude_peak = subpixel_peak(np.abs(chip))
    print(f"ALOS HH CR from |chip|: line {amplitude_peak.line:.3f}, "
          f"pixel {amplitude_peak.pixel:.3f}")
    assert amplitude_peak.line == pytest.approx(50.07, abs=0.05)
    assert amplitude_peak.pixel == pytest.approx(25.14, abs=0.05)


# --- bad input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("chip", "parts"),
    [
        (np.ones(16), ("2-D", "(16,)")),
        (np.ones((4, 4, 2)), ("2-D", "(4, 4, 2)")),
        (np.ones((3, 10)), ("at least 4 x 4", "3 x 10")),
        (np.ones((10, 2), dtype=complex), ("at least 4 x 4", "10 x 2")),
        (np.array([["a"] * 4] * 4), ("real or complex",)),
    ],
)
def test_bad_chip(chip, parts):
    with pytest.raises(InputError) as err:
        subpixel_peak(chip)
    one_line(err, "chip", *parts)


def test_nan_in_chip_says_where():
    chip = np.ones((8, 8), dtype=complex)
    chip[2, 5] = np.nan
    with pytest.raises(InputError) as err:
        subpixel_peak(chip)
    one_line(err, "NaN", "line 2, pixel 5")


@pytest.mark.parametrize("oversample", [0, -4, 2.5, 128.0, True, "128", None])
def test_bad_oversample(oversample):
    with pytest.raises(InputError) as err:
        subpixel_peak(np.ones((8, 8)), oversample)
    one_line(err, "oversample", "integer")


@pytest.mark.parametrize("window", [-1, (3,), (2, 1.5), "big"])
def test_bad_window(window):
    with pytest.raises(InputError) as err:
        subpixel_peak(np.ones((8, 8)), window=window)
    one_line(err, "window")


def test_bad_sigma_inputs():
    with pytest.raises(InputError):
        peak_position_sigma_px(np.nan, 128)
    with pytest.raises(InputError):
        peak_position_sigma_px(20.0, 0)
