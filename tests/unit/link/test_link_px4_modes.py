import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.px4_modes import canonical_mode_name, decode_custom_mode, encode_custom_mode

# PX4_CONTRACT.md §1.2, confirmed there against mavutil.interpret_px4_mode
TABLE = {"MANUAL": 65536, "ALTCTL": 131072, "POSCTL": 196608, "READY": 17039360, "TAKEOFF": 33816576,
         "HOLD": 50593792, "MISSION": 67371008, "RTL": 84148224, "LAND": 100925440, "OFFBOARD": 393216,
         "STABILIZED": 458752}


@pytest.mark.parametrize("name, value", TABLE.items())
def test_contract_table(name, value):
    assert encode_custom_mode(name) == value
    assert decode_custom_mode(value) == name


def test_aliases_and_case():
    assert canonical_mode_name("loiter") == "HOLD"
    assert encode_custom_mode("auto.land") == TABLE["LAND"]


def test_auto_sub_zero_is_mission_and_unknown_is_named():
    assert decode_custom_mode(4 << 16) == "MISSION"
    assert decode_custom_mode(42 << 16) == "UNKNOWN(42,0)"


def test_unknown_name():
    with pytest.raises(ConfigError, match="unknown PX4 mode"):
        encode_custom_mode("FLY_FAST")
