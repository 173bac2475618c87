"""booster/framing.py against pymavlink itself: the same bytes out, the same messages in, and pymavlink's
answer wherever the fast path declines."""

from __future__ import annotations

import io
import struct
from typing import Any

import hypothesis.strategies as st
import pytest
from hypothesis import given, settings
from pymavlink.dialects.v20 import development as mavlink

from booster import framing
from booster.link import MavEndpoint, MemoryTransport

_INTS = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}
# The flight's own traffic first, then every other type of the dialect.
HOT = ("HIL_SENSOR", "HIL_GPS", "DISTANCE_SENSOR", "HIL_STATE_QUATERNION", "HIL_ACTUATOR_CONTROLS", "HEARTBEAT")
CLASSES = sorted(mavlink.mavlink_map.values(), key=lambda c: (c.msgname not in HOT, c.id))


def _scalar(ctype: str) -> st.SearchStrategy[Any]:
    if ctype in _INTS:
        low, high = _INTS[ctype]
        # Zeros often: MAVLink 2 drops a payload's trailing zero bytes, and the decoder must pad them back.
        return st.one_of(st.just(0), st.integers(low, high))
    if ctype == "float":
        return st.one_of(st.just(0.0), st.floats(width=32, allow_nan=False))
    if ctype == "double":
        return st.one_of(st.just(0.0), st.floats(allow_nan=False))
    raise AssertionError(f"unknown MAVLink field type {ctype}")


def _field(ctype: str, length: int) -> st.SearchStrategy[Any]:
    if ctype == "char":
        alphabet = st.characters(min_codepoint=32, max_codepoint=126)
        # Any length: the struct packs it into the field's size, and both decoders read the same bytes.
        return st.text(alphabet, max_size=60).map(lambda s: s.encode())
    if length:
        return st.lists(_scalar(ctype), min_size=length, max_size=length)
    return _scalar(ctype)


@st.composite
def messages(draw: st.DrawFn, classes: list[Any]) -> Any:
    cls = draw(st.sampled_from(classes))
    args = []
    for name, ctype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        # The array length of a field, from the wire-order table (pymavlink's own `lengths`; 1 for a string).
        length = cls.lengths[cls.ordered_fieldnames.index(name)]
        args.append(draw(_field(ctype, length if length > 1 else 0)))
    return cls(*args)


def _link(system: int = 7, component: int = 3) -> Any:
    return mavlink.MAVLink(None, srcSystem=system, srcComponent=component)


def _reference_parse(data: bytes) -> list[Any]:
    link = _link()
    link.robust_parsing = True  # as the endpoint parses
    return list(link.parse_buffer(data) or [])


def _same_message(fast: Any, slow: Any) -> None:
    assert type(fast) is type(slow)
    assert fast.to_dict() == slow.to_dict()
    assert vars(fast._header) == vars(slow._header)
    assert (fast._msgbuf, fast._payload, fast._crc, fast._signed) == (
        slow._msgbuf,
        slow._payload,
        slow._crc,
        slow._signed,
    )
    assert fast.get_srcSystem() == slow.get_srcSystem() and fast.get_srcComponent() == slow.get_srcComponent()


@settings(max_examples=400, deadline=None)
@given(messages(CLASSES))
def test_encoding_gives_pymavlinks_bytes(message: Any) -> None:
    link = _link()
    fast = framing.encode(message, link)
    assert fast == message.pack(link)


@settings(max_examples=400, deadline=None)
@given(st.lists(messages(CLASSES), min_size=1, max_size=4))
def test_decoding_gives_pymavlinks_messages(batch: list[Any]) -> None:
    """Datagrams of one to four packets (the plant's sensor frame is three), text messages included."""
    link = _link()
    data = b"".join(m.pack(link) for m in batch)
    fast = framing.decode_datagram(data)
    slow = _reference_parse(data)
    assert fast is not None and len(fast) == len(slow) == len(batch)
    for f, s in zip(fast, slow, strict=True):
        _same_message(f, s)


def test_strings_are_packed_as_pymavlink_packs_them() -> None:
    """From the bytes given to the constructor: a name of exactly the field's size has no terminating NUL."""
    for text in (b"", b"pitch_deg", b"0123456789", b"0123456789-too-long"):
        message = mavlink.MAVLink_named_value_float_message(1234, text, 2.5)
        assert framing.encode(message, _link()) == message.pack(_link())


def test_signed_links_are_left_to_pymavlink() -> None:
    link = _link()
    link.signing.sign_outgoing = True
    assert framing.encode(mavlink.MAVLink_heartbeat_message(1, 2, 3, 4, 5, 3), link) is None
    flagged = bytearray(mavlink.MAVLink_heartbeat_message(1, 2, 3, 4, 5, 3).pack(_link()))
    flagged[2] = mavlink.MAVLINK_IFLAG_SIGNED
    assert framing.decode_datagram(bytes(flagged)) is None


def _sensor_packet() -> bytes:
    message = mavlink.MAVLink_hil_sensor_message(10, 0.1, 0.2, -9.8, 0.0, 0.0, 0.0, 0, 0, 0, 1013.0, 0, 12.0, 15.0, 7)
    packet: bytes = message.pack(_link())
    return packet


@pytest.mark.parametrize(
    ("name", "damage"),
    [
        ("a flipped payload bit (CRC)", lambda b: b[:12] + bytes([b[12] ^ 1]) + b[13:]),
        ("a truncated packet", lambda b: b[:-3]),
        ("trailing garbage", lambda b: b + b"\x01\x02"),
        ("MAVLink 1 magic", lambda b: b"\xfe" + b[1:]),
        ("an unknown message id", lambda b: b[:7] + struct.pack("<HB", 0xFFFF, 0xFF) + b[10:]),
        ("a lone magic byte", lambda b: b"\xfd"),
    ],
)
def test_damaged_datagrams_fall_back_to_pymavlink(name: str, damage: Any) -> None:
    """Declined here, so the endpoint's pymavlink decides: bad data counted as malformed, good packets kept."""
    data = damage(_sensor_packet())
    assert framing.decode_datagram(data) is None, name
    a, b = MemoryTransport.pair()
    receiver = MavEndpoint(b, 1, 1)
    a.send(data)
    received = receiver.recv(0.0)
    assert [m.get_type() for m in received] == [
        m.get_type() for m in _reference_parse(data) if m.get_type() != "BAD_DATA"
    ]
    if name != "an unknown message id":
        assert receiver.counters.malformed_datagrams == 1


def test_the_endpoint_sends_and_reads_the_same_bytes_as_pymavlink() -> None:
    """The endpoint's own round trip, and its packing of a text message (pymavlink's path) beside it."""
    a, b = MemoryTransport.pair()
    sender, receiver = MavEndpoint(a, 9, 1), MavEndpoint(b, 1, 1)
    controls = mavlink.MAVLink_hil_actuator_controls_message(123, [0.25] * 16, 129, 1)
    text = mavlink.MAVLink_statustext_message(6, b"LANDING_BURN", 0, 0)
    data = sender.pack(controls) + sender.pack(text)
    written = io.BytesIO()
    reference = mavlink.MAVLink(written, srcSystem=9, srcComponent=1)
    reference.send(controls)
    reference.send(text)
    assert data == written.getvalue()  # the sequence numbers too: 0, then 1
    sender.send_bytes(data)
    got = receiver.recv(0.0)
    assert [m.get_type() for m in got] == ["HIL_ACTUATOR_CONTROLS", "STATUSTEXT"]
    assert got[0].controls == [0.25] * 16 and got[1].text == "LANDING_BURN"
    assert receiver.counters.malformed_datagrams == 0


def test_each_packet_of_an_endpoint_carries_the_next_sequence_number() -> None:
    """A receiver counts lost packets by the gaps in the 8-bit sequence (pymavlink's mavutil, QGroundControl):
    an endpoint that sent every packet as 0 would look to them like a link losing 255 of every 256."""
    a, b = MemoryTransport.pair()
    sender = MavEndpoint(a, 9, 1)
    heartbeat = mavlink.MAVLink_heartbeat_message(1, 2, 3, 4, 5, 3)
    text = mavlink.MAVLink_statustext_message(6, b"x" * 50, 0, 0)  # not all of them by the fast path
    sender.send(heartbeat)
    sender.send_batch([heartbeat, text] * 150)
    received = []
    while (datagram := b.recv(0.0)) is not None:
        received.extend(_reference_parse(datagram))
    assert len(received) == 301
    assert [m.get_seq() for m in received] == [k % 256 for k in range(301)]


@settings(max_examples=200, deadline=None)
@given(st.lists(messages(CLASSES), min_size=1, max_size=2))
def test_a_single_packet_datagram_is_told_by_its_id_and_anything_else_is_not(batch: list[Any]) -> None:
    """What `decode_datagram` would take as exactly one packet, and nothing more: a receiver may keep such a
    datagram undecoded and decode it later."""
    link = _link()
    data = b"".join(m.pack(link) for m in batch)
    expected = framing.decode_datagram(data)
    assert expected is not None
    assert framing.single_packet_id(data) == (type(batch[0]).id if len(batch) == 1 else None)


@pytest.mark.parametrize(
    "damage",
    [
        lambda b: b[:12] + bytes([b[12] ^ 1]) + b[13:],  # a flipped payload bit (CRC)
        lambda b: b[:-3],
        lambda b: b + b"\x01\x02",
        lambda b: b"\xfe" + b[1:],  # MAVLink 1 magic
        lambda b: b[:7] + struct.pack("<HB", 0xFFFF, 0xFF) + b[10:],  # an unknown message id
        lambda b: b[:2] + bytes([mavlink.MAVLINK_IFLAG_SIGNED]) + b[3:],  # signed
        lambda b: b"\xfd",
    ],
)
def test_a_damaged_packet_is_not_taken_for_a_single_one(damage: Any) -> None:
    assert framing.single_packet_id(_sensor_packet()) == mavlink.MAVLINK_MSG_ID_HIL_SENSOR
    assert framing.single_packet_id(damage(_sensor_packet())) is None
