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
    ("tcp://127.0.0.1:5760", "scheme 'tcp'"),
    ("serial:///dev/ttyUSB0:57600", "scheme 'serial'"),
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
