import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.sensors import SensorProfile, sensor_profile


def test_asar_profile_and_its_deviation_mode():
    asar = sensor_profile("ENVISAT-ASAR")
    assert asar.bistatic_azimuth and asar.lo_drift
    assert (asar.azimuth_calibration_m, asar.range_calibration_m) == (1.58, 2.84)
    assert asar.correction_mode(np.datetime64("2003-11-20")) == "full"
    assert asar.correction_mode(np.datetime64("2007-02-21")) == "deviation"


def test_names_as_products_spell_them():
    assert sensor_profile("SENTINEL-1A").name == "SENTINEL-1"
    assert sensor_profile("sentinel-1b").name == "SENTINEL-1"
    with pytest.raises(InputError, match="unknown sensor"):
        sensor_profile("TERRASAR-X")
    with pytest.raises(InputError, match="atmosphere_mode"):
        SensorProfile("X", atmosphere_mode="half")


def test_a_platform_of_the_mission_has_its_own_calibration():
    import dataclasses

    s1 = dataclasses.replace(sensor_profile("SENTINEL-1"), azimuth_calibration_m=0.1,
                             range_calibration_m=0.2,
                             calibration_by_platform={"sentinel-1b": (0.44, 0.07)})
    assert s1.calibration_m("SENTINEL-1B") == (0.44, 0.07)
    assert s1.calibration_m("SENTINEL-1A") == (0.1, 0.2)  # no own offsets: the mission's
