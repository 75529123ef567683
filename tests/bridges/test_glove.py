"""Glove datagrams: JSON or float32, range checks, a real UDP receiver, staleness, rate-limited warnings."""

from __future__ import annotations

import logging
import socket
import struct

import pytest
from polling import wait_for

from server.bridges.errors import BridgeError
from server.bridges.glove import STALE_AFTER_S, GloveReceiver, parse_glove_datagram, parse_glove_url


def test_json_and_float32_datagrams():
    assert parse_glove_datagram(b"[0.1, 0.8, 0.8, 0.3]") == (0.1, 0.8, 0.8, 0.3)
    assert parse_glove_datagram(b" [0, 1, 1, 0]\n") == (0.0, 1.0, 1.0, 0.0)
    packed = struct.pack("<4f", 0.25, 0.5, 0.75, 1.0)
    assert parse_glove_datagram(packed) == (0.25, 0.5, 0.75, 1.0)


def test_float32_that_happen_to_start_with_a_bracket():
    packed = struct.pack("<4f", 0.5, 0.5, 0.5, 0.5)
    packed = b"[" + packed[1:]  # the first float's low byte is 0x5b: still 4 floats in [0, 1]
    values = parse_glove_datagram(packed)
    assert values[1:] == (0.5, 0.5, 0.5) and 0.0 <= values[0] <= 1.0


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"[0.1, 0.2, 0.3]", "4 numbers"),
        (b"[0.1, 0.2, 0.3, 1.5]", r"\[0, 1\]"),
        (b'[0.1, "a", 0.3, 0.4]', "4 numbers"),
        (b"[true, 0, 0, 0]", "4 numbers"),
        (b"hello", "neither a JSON array nor 4 little-endian float32"),
        (struct.pack("<4f", 0.1, float("nan"), 0.1, 0.1), r"\[0, 1\]"),
        (b"", "neither"),
    ],
)
def test_bad_datagrams_say_why(data, message):
    with pytest.raises(ValueError, match=message):
        parse_glove_datagram(data)


def test_glove_url():
    assert parse_glove_url("udp://127.0.0.1:9870") == ("127.0.0.1", 9870)
    for bad in ("tcp://127.0.0.1:1", "udp://127.0.0.1", "127.0.0.1:9870", "udp://host:port"):
        with pytest.raises(BridgeError, match="udp://HOST:PORT"):
            parse_glove_url(bad)


def test_receiver_takes_the_newest_and_counts_bad_ones():
    glove = GloveReceiver("127.0.0.1", 0).start()
    try:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for data in (b"[0.1, 0.1, 0.1, 0.1]", b"junk", b"[0.9, 0.8, 0.7, 0.6]"):
            sender.sendto(data, glove.address)
        sender.close()
        assert wait_for(lambda: glove.received + glove.bad == 3)
        assert glove.latest() == (0.9, 0.8, 0.7, 0.6)
        assert (glove.received, glove.bad) == (2, 1)
    finally:
        glove.close()


def test_stale_values_are_dropped_and_warnings_rate_limited(caplog):
    now = [100.0]
    glove = GloveReceiver("127.0.0.1", 0, clock=lambda: now[0])
    try:
        glove.handle(b"[0.5, 0.5, 0.5, 0.5]")
        now[0] += STALE_AFTER_S / 2
        assert glove.latest() == (0.5, 0.5, 0.5, 0.5)
        now[0] += STALE_AFTER_S
        assert glove.latest() is None
        with caplog.at_level(logging.WARNING, logger="server.bridges.glove"):
            for _ in range(50):
                glove.handle(b"bad")
            now[0] += 10.0
            glove.handle(b"bad")
        assert glove.bad == 51
        warnings = [r.getMessage() for r in caplog.records]
        assert len(warnings) == 2 and "51 so far" in warnings[-1]
    finally:
        glove.close()


def test_a_taken_port_is_a_clear_error():
    first = GloveReceiver("127.0.0.1", 0)
    try:
        with pytest.raises(BridgeError, match="cannot listen for the glove"):
            GloveReceiver("127.0.0.1", first.address[1])
    finally:
        first.close()
