"""Message metadata: ids and classes by name, fields in XML order with C types and units, boot-time getters."""

import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.codec import message_class, message_id
from ddpi_mav.link.message_fields import boot_time_getter, message_fields


def test_message_metadata():
    assert message_id("ATTITUDE") == 30
    names = [f.name for f in message_fields(message_class("ATTITUDE_TARGET"))]
    assert names[:3] == ["time_boot_ms", "type_mask", "q"]
    with pytest.raises(ConfigError):
        message_id("NOT_A_MESSAGE")


def test_message_fields_pair_array_lengths_with_the_right_names():
    fields = {f.name: f for f in message_fields(message_class("ATTITUDE_TARGET"))}
    assert fields["q"].array_length == 4 and fields["q"].c_type == "float"
    assert fields["type_mask"].array_length == 0 and fields["type_mask"].c_type == "uint8_t"
    assert fields["body_roll_rate"].units == "rad/s"


def test_ping_time_is_never_taken_for_vehicle_boot_time():
    # A PING reply echoes the pinger's clock; reading it as boot time corrupts the clock estimate.
    ping = message_class("PING")
    assert boot_time_getter(ping)(ping(time_usec=2_071_000_000, seq=1, target_system=0, target_component=0)) is None
    attitude = message_class("ATTITUDE")
    assert boot_time_getter(attitude)(attitude(1500, 0, 0, 0, 0, 0, 0)) == 1.5
