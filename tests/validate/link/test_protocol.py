"""The link's wire format, tag, sequence guard, addresses and keys (no sockets)."""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.validate.link.cases import KEY
from trajbench.errors import InputError
from trajbench.validate.link import keys
from trajbench.validate.link.protocol import (
    BODIES,
    HEADER,
    MAGIC,
    SIZES,
    Ack,
    AckStatus,
    BadTag,
    Header,
    Hello,
    MalformedPacket,
    PacketType,
    ProtocolError,
    SequenceGuard,
    Setpoint,
    State,
    Stop,
    decode,
    encode,
    parse_address,
    parse_host_port,
    tag,
)

DOCUMENTED_SIZES = {"HELLO": 64, "ACK": 296, "SETPOINT": 112, "STATE": 216, "STOP": 48}
"""Packet sizes [bytes] as docs/link.md lists them."""


def _setpoint() -> Setpoint:
    header = Header(PacketType.SETPOINT, 0x1122334455667788, 7, 123_456_789)
    return Setpoint(header, (0.1, -0.2, 1.25, 0.0), (0.5, 0.0, -1.5, 2.0))


def _state() -> State:
    header = Header(PacketType.STATE, 99, 3, 5)
    return State(header, 7, 6, 123, 40_000_000, 30_000_000, (0.1, 0.2, 0.3, 0.4),
                 (1.0, 2.0, 3.0, 4.0), (5.0, -6.0, 7.0, -8.0), 0x000F0083, 2, 1,
                 (1, 2, 3, 4, 5, 6, 7), 42)  # fmt: skip


def test_sizes_are_the_documented_ones() -> None:
    assert HEADER.size == 32
    assert {t.name: n for t, n in SIZES.items()} == DOCUMENTED_SIZES
    for kind, body in BODIES.items():
        assert (HEADER.size + body.size) % 8 == 0, f"{kind.name} tag not 8-byte aligned"


def test_hmac_tag_is_rfc4231_truncated() -> None:
    """Known answer: RFC 4231 test case 2 (key "Jefe"), HMAC-SHA256 truncated to 128 bits."""
    assert tag(b"Jefe", b"what do ya want for nothing?").hex() == (
        "5bdcc146bf60754e6a042426089575c7"
    )


def test_setpoint_bytes_at_documented_offsets() -> None:
    data = encode(_setpoint(), KEY)
    assert data[0:4] == MAGIC
    assert data[4] == 3 and data[5] == 3 and data[6] == 4 and data[7] == 0
    assert struct.unpack_from("<Q", data, 8)[0] == 0x1122334455667788
    assert struct.unpack_from("<I", data, 16)[0] == 7
    assert struct.unpack_from("<Q", data, 24)[0] == 123_456_789
    assert struct.unpack_from("<4d", data, 32) == (0.1, -0.2, 1.25, 0.0)
    assert struct.unpack_from("<4d", data, 64) == (0.5, 0.0, -1.5, 2.0)
    assert data[96:] == tag(KEY, data[:96])


def test_state_bytes_at_documented_offsets() -> None:
    data = encode(_state(), KEY)
    assert struct.unpack_from("<IIQQQ", data, 32) == (7, 6, 123, 40_000_000, 30_000_000)
    assert struct.unpack_from("<4d", data, 128) == (5.0, -6.0, 7.0, -8.0)
    assert struct.unpack_from("<IBB", data, 160) == (0x000F0083, 2, 1)
    assert struct.unpack_from("<7II", data, 168) == (1, 2, 3, 4, 5, 6, 7, 42)


def test_ack_lead_at_documented_offset() -> None:
    """Version 3: the ACK's uint32 at 276 (reserved in version 2) is lead_ns."""
    ack = Ack(Header(PacketType.ACK, 5, 1, 2), 9, 100.0, AckStatus.OK, 0, 50_000_000, 10_000_000,
              *[(0.0,) * 4] * 5, 1e-6, 0.02, (0,) * 7, 110_000_000)  # fmt: skip
    data = encode(ack, KEY)
    assert struct.unpack_from("<I", data, 276)[0] == 110_000_000
    assert decode(data, KEY).lead_ns == 110_000_000


@pytest.mark.parametrize(("session", "seq"), [(7, 0), (0, 3)])
def test_a_hello_with_a_session_or_seq_is_malformed(session, seq) -> None:
    data = encode(Hello(Header(PacketType.HELLO, session, seq, 1), 5, 100.0), KEY)
    with pytest.raises(MalformedPacket, match=f"HELLO with session {session} and seq {seq}"):
        decode(data, KEY)


@pytest.mark.parametrize(
    "packet",
    [
        Hello(Header(PacketType.HELLO, 0, 0, 1), 2**64 - 1, 250.0),
        Ack(
            Header(PacketType.ACK, 5, 1, 2),
            9,
            100.0,
            AckStatus.BUSY,
            1,
            50_000_000,
            0,
            (0.1, 0.2, 0.3, 0.4),
            (-1.5, -1.5, 0.0, -1.5),
            (1.0, 1.0, 2.5, 1.5),
            (2.0, 2.0, 4.0, 4.0),
            (7.5, 7.5, 16.0, 24.0),
            1e-6,
            0.02,
            (0, 1, 2, 3, 4, 5, 2**32 - 1),
            110_000_000,
        ),
        _setpoint(),
        _state(),
        Stop(Header(PacketType.STOP, 5, 2**32 - 1, 3)),
    ],
    ids=lambda p: type(p).__name__,
)
def test_round_trip(packet) -> None:
    data = encode(packet, KEY)
    assert len(data) == SIZES[packet.header.type]
    assert decode(data, KEY) == packet


def test_every_bit_flip_is_detected() -> None:
    data = encode(_setpoint(), KEY)
    for bit in range(len(data) * 8):
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(ProtocolError):
            decode(bytes(bad), KEY)


def test_another_key_is_refused() -> None:
    with pytest.raises(BadTag):
        decode(encode(_setpoint(), KEY), bytes(32))


@pytest.mark.parametrize(
    ("mutate", "what"),
    [
        (lambda d: d[:-1], "SETPOINT of 111 bytes"),
        (lambda d: d[:20], "shorter than"),
        (lambda d: b"XXXX" + d[4:], "magic"),
        (lambda d: d[:4] + b"\x01" + d[5:], "version 1"),
        (lambda d: d[:5] + b"\x09" + d[6:], "unknown packet type"),
        (lambda d: d[:6] + b"\x05" + d[7:], "joint count"),
        (lambda d: d + bytes(8), "expected 112"),
    ],
)
def test_malformed_is_named(mutate, what) -> None:
    with pytest.raises(MalformedPacket, match=what):
        decode(mutate(encode(_setpoint(), KEY)), KEY)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_decode_of_any_bytes_raises_only_protocol_errors(data: bytes) -> None:
    with contextlib.suppress(ProtocolError):
        decode(data, KEY)


def test_sequence_guard_is_strictly_increasing() -> None:
    guard = SequenceGuard()
    assert [guard.fresh(s) for s in (1, 2, 2, 1, 5, 3, 6)] == [
        True, True, False, False, True, False, True,
    ]  # fmt: skip


def test_addresses() -> None:
    assert parse_address("udp://127.0.0.1:9870") == ("127.0.0.1", 9870)
    assert parse_address("udp://[::1]:9") == ("::1", 9)
    assert parse_host_port("localhost:1") == ("localhost", 1)
    for bad in ("tcp://127.0.0.1:9870", "udp://127.0.0.1", "udp://:5", "127.0.0.1:9870"):
        with pytest.raises(InputError, match=r"udp://HOST:PORT|host and a port"):
            parse_address(bad)
    with pytest.raises(InputError, match="host and a port"):
        parse_host_port("127.0.0.1:99999")


def test_key_file_round_trip_and_mode(tmp_path) -> None:
    path = keys.write_key_file(tmp_path / "link.key")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = keys.load_key(str(path))
    assert len(key) == keys.KEY_BYTES
    with pytest.raises(InputError, match="exists"):
        keys.write_key_file(path)
    assert keys.load_key(str(path)) == key, "a key is never overwritten"


def test_key_from_environment(monkeypatch) -> None:
    monkeypatch.setenv(keys.KEY_ENV, KEY.hex())
    assert keys.load_key(None) == KEY


def test_no_key_is_a_clear_input_error(monkeypatch) -> None:
    monkeypatch.delenv(keys.KEY_ENV, raising=False)
    with pytest.raises(InputError, match="--key-file FILE or set TRAJBENCH_LINK_KEY"):
        keys.load_key(None)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("zz" * 16, "hexadecimal"),
        ("00" * 15, "15 bytes"),
        ("# only\n\n", "no key"),
        ("00" * 32, "all-zero"),
        ("ff" * 16, "one repeated byte"),
    ],
)
def test_bad_key_files(tmp_path, text, match) -> None:
    path = tmp_path / "k"
    path.write_text(text)
    os.chmod(path, 0o600)
    with pytest.raises(InputError, match=match) as info:
        keys.load_key(str(path))
    assert str(path) in str(info.value)


def test_missing_key_file(tmp_path) -> None:
    with pytest.raises(InputError, match="not found"):
        keys.load_key(str(tmp_path / "none"))


def test_readable_key_file_warns(tmp_path, caplog) -> None:
    path = tmp_path / "k"
    path.write_text(KEY.hex())
    os.chmod(path, 0o644)
    with caplog.at_level(logging.WARNING, logger=keys.__name__):
        assert keys.load_key(str(path)) == KEY
    assert [r.getMessage() for r in caplog.records] == [
        f"key file {path} is readable by group or others; run: chmod 600 {path}"
    ]


def test_setpoint_values_survive_exactly() -> None:
    """float64 on the wire: what the client sends is what the server reads, bit for bit."""
    rng = np.random.default_rng(3)
    q, qd = rng.normal(size=4), rng.normal(size=4)
    header = Header(PacketType.SETPOINT, 1, 1, 0)
    back = decode(encode(Setpoint(header, tuple(q), tuple(qd)), KEY), KEY)
    assert back.q == tuple(q) and back.qd == tuple(qd)
