"""open_product recognises each format by its content."""

from __future__ import annotations

import pytest

from conftest import shared_file
from pcassoc import open_product
from pcassoc.errors import ProductError


@pytest.mark.parametrize("relative, sensor", [
    ("sar/depsi_doris/example.res", "SENTINEL-1B"),
    ("sar/envisat_pyrosar/ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_"
     "00001672562030318361237.N1", "ENVISAT-ASAR"),
    ("sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml",
     "SENTINEL-1A"),
])
def test_each_format_is_recognised(relative, sensor):
    product = open_product(shared_file(relative))
    assert product.sensor == sensor
    assert len(product.orbit.time_s) >= 5


def test_not_a_product(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    with pytest.raises(ProductError, match="not a SAR product") as caught:
        open_product(text)
    assert str(text) in str(caught.value)
    with pytest.raises(ProductError, match="no such file"):
        open_product(tmp_path / "absent.N1")
