import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.url import parse_url


@pytest.mark.parametrize("url, direction, host, port", [
    ("udpin:0.0.0.0:14540", "in", "0.0.0.0", 14540),
    ("udpout:127.0.0.1:14580", "out", "127.0.0.1", 14580),
    ("udpin://0.0.0.0:14540", "in", "0.0.0.0", 14540),
    ("udpout://127.0.0.1:14580", "out", "127.0.0.1", 14580),
    ("udp://:14540", "in", "0.0.0.0", 14540),
    ("udp://127.0.0.1:14540", "in", "127.0.0.1", 14540),
    ("udpin://localhost:0", "in", "localhost", 0),
    ("UDPIN://[::1]:14540", "in", "::1", 14540),
])
def test_accepted_forms(url, direction, host, port):
    ep = parse_url(url)
    assert (ep.direction, ep.host, ep.port) == (direction, host, port)


@pytest.mark.parametrize("url, words", [
    ("sctp://127.0.0.1:5760", "scheme 'sctp'"),
    ("tcp://:5760", "tcp needs a host"),
    ("tcp://127.0.0.1:0", "invalid TCP port 0"),
    ("tcpin://127.0.0.1:70000", "TCP port"),
    ("serial:///dev/ttyUSB0:", "baud rate must be a positive integer"),
    ("serial:///dev/ttyUSB0:fast", "baud rate must be a positive integer"),
    ("serial:///dev/ttyUSB0:12345", "baud rate 12345 is not supported"),
    ("serial://", "expected serial:///dev/PATH"),
    ("serial:ttyUSB0", "expected serial:///dev/PATH"),
    ("udpin://127.0.0.1", "cannot parse"),
    ("udpout://:14540", "needs a host"),
    ("udpout://0.0.0.0:14540", "wildcard"),
    ("udpin://127.0.0.1:70000", "port"),
    ("", "cannot parse"),
    ("udpin://bad host:1", "invalid host"),
])
def test_rejected_with_a_message_naming_the_problem(url, words):
    with pytest.raises(ConfigError, match=words):
        parse_url(url)


@pytest.mark.parametrize("url, transport, direction, host, port", [
    ("tcp://127.0.0.1:5760", "tcp", "out", "127.0.0.1", 5760),
    ("tcp:localhost:5760", "tcp", "out", "localhost", 5760),
    ("tcpin://0.0.0.0:5760", "tcp", "in", "0.0.0.0", 5760),
    ("tcpin://:5760", "tcp", "in", "127.0.0.1", 5760),   # loopback by default
    ("TCPIN://[::1]:0", "tcp", "in", "::1", 0),
])
def test_tcp_forms(url, transport, direction, host, port):
    ep = parse_url(url)
    assert (ep.transport, ep.direction, ep.host, ep.port, ep.stream) == (transport, direction, host, port, True)


@pytest.mark.parametrize("url, path, baud", [
    ("serial:///dev/ttyAMA0:921600", "/dev/ttyAMA0", 921600),
    ("serial:///dev/ttyUSB0", "/dev/ttyUSB0", 57600),          # MAVSDK's default rate
    ("serial:/dev/serial/by-id/usb-PX4_FMU-if00:115200", "/dev/serial/by-id/usb-PX4_FMU-if00", 115200),
])
def test_serial_forms(url, path, baud):
    ep = parse_url(url)
    assert (ep.transport, ep.path, ep.baud, ep.stream) == ("serial", path, baud, True)


def test_udp_is_not_a_stream():
    assert parse_url("udpin://127.0.0.1:14540").stream is False
