"""pcassoc.sar.constellation: the Sentinel-1 unit from the orbit's phase."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import one_line, shared_file
from pcassoc.errors import InputError
from pcassoc.sar.constellation import (S1A_ANX_UTC, SENTINEL1_NODAL_PERIOD_S, named_unit,
                                       sentinel1_unit)
from pcassoc.sar.orbit import Orbit

OMEGA_E = 7.2921151467e-5
INCLINATION_DEG = 98.18  # Sentinel-1's reference orbit
RADIUS_M = 7_071_000.0


def circular_state(anx: np.datetime64, seconds_after: float, node_lon_deg: float = 30.0):
    """ECEF state of a circular orbit whose ascending node (at ``anx``, longitude
    ``node_lon_deg`` in the inertial frame aligned with ECEF then) is passed
    ``seconds_after`` before the returned time: Kepler by hand, then the Earth's turn."""
    n = 2 * np.pi / SENTINEL1_NODAL_PERIOD_S
    u = n * seconds_after
    i, node = np.radians(INCLINATION_DEG), np.radians(node_lon_deg)
    in_plane = np.array([np.cos(u), np.sin(u), 0.0])
    rate = np.array([-np.sin(u), np.cos(u), 0.0]) * n
    rot_i = np.array([[1, 0, 0], [0, np.cos(i), -np.sin(i)], [0, np.sin(i), np.cos(i)]])
    rot_node = np.array([[np.cos(node), -np.sin(node), 0], [np.sin(node), np.cos(node), 0],
                         [0, 0, 1]])
    r_inertial = RADIUS_M * rot_node @ rot_i @ in_plane
    v_inertial = RADIUS_M * rot_node @ rot_i @ rate
    turn = OMEGA_E * seconds_after  # ECEF = inertial turned back by the Earth's rotation
    to_ecef = np.array([[np.cos(turn), np.sin(turn), 0], [-np.sin(turn), np.cos(turn), 0],
                        [0, 0, 1]])
    r = to_ecef @ r_inertial
    v = to_ecef @ v_inertial - np.cross([0, 0, OMEGA_E], r)
    when = anx + np.timedelta64(int(seconds_after * 1e9), "ns")
    return when, r, v


@pytest.mark.parametrize("seconds_after", [0.0, 900.0, 2500.0, 5000.0])
def test_a_pass_on_1a_s_lattice_is_1a_and_half_a_revolution_off_its_twin(seconds_after):
    years_later = S1A_ANX_UTC + 300 * 175 * np.timedelta64(int(SENTINEL1_NODAL_PERIOD_S * 1e9),
                                                            "ns")  # 300 cycles: 2033
    for anx, unit in ((S1A_ANX_UTC, "SENTINEL-1A"), (years_later, "SENTINEL-1A")):
        assert sentinel1_unit(*circular_state(anx, seconds_after)) == unit
    half = np.timedelta64(int(SENTINEL1_NODAL_PERIOD_S / 2 * 1e9), "ns")
    back_2020 = S1A_ANX_UTC - 3 * 365 * np.timedelta64(1, "D")
    back_2020 -= (back_2020 - S1A_ANX_UTC) % np.timedelta64(
        int(SENTINEL1_NODAL_PERIOD_S * 1e9), "ns")  # on 1A's lattice again
    assert sentinel1_unit(*circular_state(back_2020 + half, seconds_after)) == "SENTINEL-1B"
    assert sentinel1_unit(*circular_state(years_later + half, seconds_after)) == "SENTINEL-1C"


def test_a_pass_on_neither_lattice_or_in_the_empty_slot_is_refused():
    quarter = np.timedelta64(int(SENTINEL1_NODAL_PERIOD_S / 4 * 1e9), "ns")
    with pytest.raises(InputError) as error:
        sentinel1_unit(*circular_state(S1A_ANX_UTC + quarter, 100.0))
    one_line(error, "revolutions from Sentinel-1A's")
    with pytest.raises(InputError) as error:  # 2023: 1B gone, 1C not launched
        sentinel1_unit(*circular_state(S1A_ANX_UTC + 2 * quarter, 100.0))
    one_line(error, "twin's slot")


def test_named_unit_keeps_a_named_sensor_and_names_a_bare_sentinel_1():
    when, r, v = circular_state(S1A_ANX_UTC, 1200.0)
    orbit = Orbit(when, np.array([0.0, 1.0]), np.array([r, r + v]), np.array([v, v]))
    assert named_unit("ENVISAT-ASAR", orbit) == "ENVISAT-ASAR"
    assert named_unit("SENTINEL-1", orbit) == "SENTINEL-1A"


@pytest.mark.shared_data
def test_real_products_of_both_units_are_named_as_their_files_say():
    """The sarsen annotation (Sentinel-1A, 2022) and the DePSI DORIS file (Sentinel-1B,
    2020) name their unit; the orbit alone gives the same.  Every vector of the 1A
    restituted orbit file is 1A, and its own ascending node (z changing sign upwards,
    found here between its vectors) is the reference's."""
    from pcassoc.sar.products.doris import read_doris
    from pcassoc.sar.products.sentinel1 import read_sentinel1

    for product in (read_sentinel1(shared_file(
            "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml")),
                    read_doris(shared_file("sar/depsi_doris/example.res"))):
        assert named_unit("SENTINEL-1", product.orbit) == product.sensor
    import re

    text = shared_file("sar/s1_orbit/S1A_OPER_AUX_RESORB_OPOD_20230823T162050_"
                       "V20230823T123139_20230823T154909.EOF").read_text()
    times = np.array(re.findall(r"<UTC>UTC=([^<]+)</UTC>", text), dtype="datetime64[ns]")
    values = np.array(re.findall(
        r"<(X|Y|Z|VX|VY|VZ) unit=\"m(?:/s)?\">([^<]+)</", text))[:, 1].astype(float)
    state = values.reshape(-1, 6)
    for k in range(0, len(times), 97):
        assert sentinel1_unit(times[k], state[k, :3], state[k, 3:]) == "SENTINEL-1A"
    up = np.flatnonzero((state[:-1, 2] < 0) & (state[1:, 2] >= 0))[0]
    share = -state[up, 2] / (state[up + 1, 2] - state[up, 2])
    anx = times[up] + (share * (times[up + 1] - times[up])).astype("timedelta64[ns]")
    assert abs((anx - S1A_ANX_UTC) / np.timedelta64(1, "ms")) < 1.0
