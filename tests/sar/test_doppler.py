"""pcassoc.sar.corrections.doppler: signs from simulated compression, the TOPS Doppler, and
gecoris's published formulas on the real reflector."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from conftest import one_line, shared_file
from pcassoc.constants import SPEED_OF_LIGHT_M_S
from pcassoc.errors import InputError
from pcassoc.sar.corrections.doppler import (DopplerBurst, DopplerHistory,
                                             doppler_range_correction_m,
                                             fm_rate_mismatch_correction_s)


def _peak_s(signal: np.ndarray, step_s: float) -> float:
    """Time of the amplitude peak, parabola through the three samples around it."""
    a = np.abs(signal)
    k = int(np.argmax(a))
    y0, y1, y2 = a[k - 1], a[k], a[k + 1]
    return (k + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) * step_s


@pytest.mark.parametrize("doppler_hz", [2e6, -2e6, -7e5])
def test_range_compression_of_a_doppler_shifted_echo_peaks_early_by_f_over_kr(doppler_hz):
    """An up-chirp echo of a target at τ_0 carrying the Doppler f, compressed with the
    transmitted chirp (FFT correlation, 1 GHz sampling): the peak lies at τ_0 − f / K_r.
    The correction puts the range back: (c/2) τ_peak + correction = (c/2) τ_0."""
    rate_hz_s, length_s, tau_0, step_s = 4e12, 10e-6, 30e-6, 1e-9
    t = np.arange(2**16) * step_s
    centre = tau_0 + length_s / 2
    echo = np.where(np.abs(t - centre) <= length_s / 2,
                    np.exp(1j * np.pi * rate_hz_s * (t - centre) ** 2), 0) \
        * np.exp(2j * np.pi * doppler_hz * t)
    pulse = np.where(t <= length_s, np.exp(1j * np.pi * rate_hz_s * (t - length_s / 2) ** 2), 0)
    compressed = np.fft.ifft(np.fft.fft(echo) * np.conj(np.fft.fft(pulse)))
    tau_peak = _peak_s(compressed, step_s)
    assert tau_peak - tau_0 == pytest.approx(-doppler_hz / rate_hz_s, abs=0.2e-9)
    c = SPEED_OF_LIGHT_M_S
    assert c / 2 * tau_peak + doppler_range_correction_m(doppler_hz, rate_hz_s) \
        == pytest.approx(c / 2 * tau_0, abs=0.05)


@pytest.mark.parametrize("true_rate, processed_rate, centroid_hz", [
    (-2000.0, -2100.0, 500.0), (-2000.0, -1900.0, -300.0), (-2190.0, -2200.0, 700.0)])
def test_azimuth_compression_with_a_wrong_fm_rate_moves_the_target(true_rate, processed_rate,
                                                                    centroid_hz):
    """An azimuth chirp of rate k (target at η = 0) seen by the beam around the Doppler
    f_c, compressed with the rate K: its response's centre (energy centroid: the response
    is slightly defocused) lies at f_c (1/k − 1/K); the correction removes it."""
    prf, n = 5e3, 2**15
    eta = (np.arange(n) - n // 2) / prf
    beam_centre = centroid_hz / true_rate  # where the instantaneous Doppler is f_c
    signal = np.where(np.abs(eta - beam_centre) <= 0.5, np.exp(1j * np.pi * true_rate * eta**2),
                      0)
    f = np.fft.fftfreq(n, 1 / prf)
    compressed = np.fft.fftshift(np.fft.ifft(np.fft.fft(np.fft.ifftshift(signal))
                                             * np.exp(1j * np.pi * f**2 / processed_rate)))
    power = np.abs(compressed) ** 2
    near = np.abs(eta) < 0.2
    centre = float((eta[near] * power[near]).sum() / power[near].sum())
    expected = centroid_hz * (1 / true_rate - 1 / processed_rate)  # first order in 1/k − 1/K
    assert centre == pytest.approx(expected, rel=1e-3, abs=1e-6)
    assert centre + fm_rate_mismatch_correction_s(centroid_hz, processed_rate, true_rate) \
        == pytest.approx(0.0, abs=1e-3 * abs(expected) + 1e-6)


def _burst(mid="2020-01-01T00:00:01"):
    return DopplerBurst(np.datetime64(mid, "ns"), 5.35e-3, (20.0, 800.0, 0.0), 5.35e-3,
                        (-2200.0, 0.0, 0.0))


def test_tops_doppler_runs_with_the_steering_across_the_burst():
    """Hand numbers: |V| = 7600 m/s, k_ψ = 0.0171 rad/s, λ = 0.0555 m give
    k_s = 2·7600·0.0171/0.0555 = 4683.2 Hz/s and k_t = k_a k_s / (k_a − k_s) with
    k_a = −2200: 1496.8 Hz/s; at the first range sample η_ref = 0, so 0.4 s after the
    burst's middle f = 20 + 1496.8 × 0.4 = 618.7 Hz; without steering f = f_DC."""
    history = DopplerHistory((_burst(),), 0.0171, 7.79e11, 5.35e-3)
    when = np.datetime64("2020-01-01T00:00:01.4", "ns")
    f, k_a = history.doppler_hz(np.array([when]), np.array([5.35e-3]), np.array([7600.0]),
                                0.0555)
    k_s = 2 * 7600 * 0.0171 / 0.0555
    k_t = -2200 * k_s / (-2200 - k_s)
    assert k_t == pytest.approx(1496.8, abs=0.1)
    assert f[0] == pytest.approx(20.0 + k_t * 0.4, rel=1e-9)
    assert k_a[0] == -2200.0
    flat = DopplerHistory((_burst(),), 0.0, 7.79e11, 5.35e-3)
    f0, _ = flat.doppler_hz(np.array([when]), np.array([5.36e-3]), np.array([7600.0]), 0.0555)
    assert f0[0] == pytest.approx(20.0 + 800.0 * 1e-5, rel=1e-12)


def test_each_target_takes_the_burst_whose_middle_is_nearest():
    history = DopplerHistory((_burst("2020-01-01T00:00:01"),
                              DopplerBurst(np.datetime64("2020-01-01T00:00:03.75", "ns"),
                                           5.35e-3, (-50.0,), 5.35e-3, (-2200.0,))),
                             0.0, 7.79e11, 5.35e-3)
    times = np.array(["2020-01-01T00:00:02.3", "2020-01-01T00:00:02.5"], dtype="datetime64[ns]")
    f, _ = history.doppler_hz(times, np.full(2, 5.35e-3), np.full(2, 7600.0), 0.0555)
    assert f.tolist() == [20.0, -50.0]


def test_a_doppler_table_reads_back_and_bad_ones_are_named():
    """to_mapping → from_mapping is a round trip (labelled as one); errors name the key."""
    history = DopplerHistory((_burst(),), 0.0171, 7.79e11, 5.35e-3)
    assert DopplerHistory.from_mapping(history.to_mapping(), "p.toml: doppler") == history
    table = history.to_mapping()
    table["bursts"][0]["dc_coefficients"] = []
    with pytest.raises(InputError) as error:
        DopplerHistory.from_mapping(table, "p.toml: doppler")
    one_line(error, "p.toml: doppler.bursts[0].dc_coefficients", "list of numbers")
    with pytest.raises(InputError) as error:
        DopplerHistory.from_mapping({**history.to_mapping(), "chirp_rate_hz_s": 0.0}, "x")
    one_line(error, "chirp_rate_hz_s")


@pytest.mark.shared_data
def test_the_reflector_s_terms_agree_with_gecoris_s_published_formulas():
    """gecoris's ``dopplerRgCorrection`` and ``FMmismatchCorrection`` (s1Utils.py, GPL-3.0;
    written out here from the station log's raw polynomials, not copied) give the same
    terms as pcassoc at every good epoch of LHE-KU-1: the Doppler range within 2 mm
    (gecoris leaves η_ref out of it), the FM-rate term within 5 % (it takes η_ref from mid
    range with the opposite sign: a few hertz)."""
    from pcassoc.sar.gecoris import read_gecoris_station
    from pcassoc.sar.positioning import Corrections, ground_speed_m_s, radar_to_ecef

    log = shared_file("corner_reflectors/gecoris/LHE-KU-1_s1_asc175.json.gz")
    station = read_gecoris_station(log)
    raw = json.loads(gzip.decompress(log.read_bytes()))
    metadata = raw["stacks"][0]["stack"]["metadata"]
    good = [r for r in raw["stacks"][0]["data"]["array"] if r[2]]
    c = SPEED_OF_LIGHT_M_S
    for k in range(0, len(good), 5):
        product, (_, _, line, pixel) = station.products[k], station.peaks[k]
        m = metadata[good[k][0]]
        got = radar_to_ecef(product, np.array([line]), np.array([pixel]), np.zeros(1), 460.0,
                            Corrections(solid_earth_tide=False, calibration=False))
        # gecoris: one-way times, seconds of the day
        t_az = m["azimuth0time"] + line / m["PRF"]
        t_r = m["range0time"] + pixel / m["RSR"]
        mid = m["azimuth0time"] + m["nAzimuth"] / 2 / m["PRF"]
        fms, dcs = m["azFmRateArray"], m["dcPolyArray"]
        index = int(np.argmin([abs(np.mod(e["t"], 86400) - t_az) for e in fms]))
        fm, dc = fms[index], dcs[index]

        def poly(e, tau):
            return e["c0"] + e["c1"] * (tau - e["t0"]) + e["c2"] * (tau - e["t0"]) ** 2

        k_a, f_dc = poly(fm, 2 * t_r), poly(dc, 2 * t_r)
        _, velocity = product.orbit.interpolate(product.orbit.seconds(
            product.first_line_time) + (mid - m["azimuth0time"]))
        k_rot = 2 * np.linalg.norm(velocity) * m["steeringRate"] / m["wavelength"]
        k_t = k_a * k_rot / (k_a - k_rot)
        gecoris_range_m = c * (f_dc + k_t * (t_az - mid)) / m["chirpRate"] / 2
        assert got.range_shift_m["doppler_range"][0] == pytest.approx(gecoris_range_m,
                                                                      abs=0.002)
        mid_range = 2 * m["range0time"] + m["nRange"] / 2 / m["RSR"]
        reference = f_dc / k_a - poly(dc, mid_range) / poly(fm, mid_range)
        f = f_dc + k_t * (t_az - mid - reference)
        position, vel, acc = product.orbit.interpolate(got.azimuth_time_s, derivatives=2)
        los = position[0] - got.xyz_ecef[0]
        k_geo = -2 / (m["wavelength"] * np.linalg.norm(los)) * (los @ acc[0] + vel[0] @ vel[0])
        gecoris_fm_s = f * (1 / -k_a - 1 / -k_geo)  # added to the predicted azimuth time
        speed = ground_speed_m_s(product, got.azimuth_time_s, got.xyz_ecef)[0]
        ours_s = got.azimuth_shift_m["fm_rate_mismatch"][0] / speed  # on the measured time
        assert -ours_s == pytest.approx(gecoris_fm_s, rel=0.05, abs=2e-8)
