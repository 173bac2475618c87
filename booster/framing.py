"""MAVLink 2 packets to and from pymavlink's message objects without pymavlink's byte-by-byte parser.

pymavlink feeds a datagram through its stream parser one call per byte and re-slices its buffer on each: 11-25
us per message, a tenth of a lockstep frame on the two processes' critical path (several messages a frame each
way). A UDP datagram holds whole packets, so they can be cut at their length fields instead. The layouts, CRC
extras and message classes stay pymavlink's (one place for the dialect); only the framing is done here, and
the result is the same object, and for packing the same bytes, as pymavlink gives (tests/test_framing.py).

Anything this does not cover (MAVLink 1, signed packets, message ids the dialect lacks, a bad CRC, a truncated
packet, signing on the way out) returns None, and the caller falls back to pymavlink, whose answer (including
its bad-data objects and error counts) then stands as before.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

from fastcrc import crc16  # pymavlink's own CRC when installed (it depends on it); an explicit pin here
from pymavlink.dialects.v20 import development as mavlink

MavMessage = Any
_MAGIC_V2 = 0xFD
_HEADER_LEN = 10  # magic, length, incompat and compat flags, seq, system, component, 3-byte message id
_CRC_LEN = 2
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_mcrf4xx = crc16.mcrf4xx
_CRC_INIT = 0xFFFF  # as pymavlink's x25crc starts it


@dataclass(frozen=True, slots=True)
class _Layout:
    """One message type's payload: how wire order maps to the constructor's, from pymavlink's class."""

    cls: type
    msg_id: int
    crc_extra: bytes
    unpacker: struct.Struct
    # Decoding: per constructor argument, (first index into the unpacked tuple, element count; 0 for a scalar).
    fields: tuple[tuple[int, int], ...]
    identity: bool  # the unpacked tuple is already the constructor's arguments
    has_text: bool  # char arrays come out as bytes, stripped of their trailing NULs
    # Encoding: the wire-order attributes to pack and their array lengths (0 for a scalar). A string is packed
    # from the bytes the constructor kept (`_<field>_raw`), as pymavlink's generated `pack` does.
    wire: tuple[tuple[str, int], ...]
    # All the wire-order attributes in one call, when none is an array (most telemetry): a tuple to pack as is.
    scalars: attrgetter[Any] | None


def _layout(cls: type) -> _Layout:
    c: Any = cls
    lengths, orders = list(c.lengths), list(c.orders)
    # Wire-order field k (ordered_fieldnames) fills `lengths[k]` consecutive slots of the unpacked tuple; a
    # char array is one bytes slot (its length is 1 there), as pymavlink's decode reads them.
    starts = [sum(lengths[:k]) for k in range(len(lengths))]
    fields = tuple((starts[k], lengths[k] if lengths[k] > 1 else 0) for k in orders)
    identity = all(n == 0 for _, n in fields) and [s for s, _ in fields] == list(range(len(fields)))
    # (Not `array_lengths`: its order is the constructor's in some classes and the wire's in others.)
    types = dict(zip(c.fieldnames, c.fieldtypes, strict=True))
    wire = tuple(
        (f"_{name}_raw" if types[name] == "char" else name, n if n > 1 else 0)
        for name, n in zip(c.ordered_fieldnames, lengths, strict=True)
    )
    text = "s" in c.unpacker.format
    scalars = attrgetter(*(name for name, _ in wire)) if len(wire) > 1 and all(n == 0 for _, n in wire) else None
    return _Layout(cls, int(c.id), bytes((c.crc_extra,)), c.unpacker, fields, identity, text, wire, scalars)


_LAYOUTS: dict[int, _Layout] = {msg_id: _layout(cls) for msg_id, cls in mavlink.mavlink_map.items()}
# By class for encoding: an instance's `id` can be a field (HIL_SENSOR's sensor id shadows the message id).
_BY_CLASS: dict[type, _Layout] = {layout.cls: layout for layout in _LAYOUTS.values()}


def decode_datagram(data: bytes) -> list[MavMessage] | None:
    """Every packet of a datagram of whole MAVLink 2 packets, unsigned and of the dialect's types, with valid
    CRCs; None for anything else (the caller's pymavlink then parses the datagram)."""
    out: list[MavMessage] = []
    i, size = 0, len(data)
    while i < size:
        if size - i < _HEADER_LEN + _CRC_LEN or data[i] != _MAGIC_V2 or data[i + 2] != 0:
            return None  # short, MAVLink 1 or garbage, or incompatibility flags (signing) set
        mlen = data[i + 1]
        end = i + _HEADER_LEN + mlen + _CRC_LEN
        if end > size:
            return None
        msg_id = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
        layout = _LAYOUTS.get(msg_id)
        if layout is None:
            return None
        body_end = end - _CRC_LEN
        crc = data[body_end] | (data[body_end + 1] << 8)
        if _mcrf4xx(layout.crc_extra, _mcrf4xx(data[i + 1 : body_end], _CRC_INIT)) != crc:
            return None
        payload = data[i + _HEADER_LEN : body_end]
        need = layout.unpacker.size
        if mlen < need:
            payload = payload + bytes(need - mlen)  # MAVLink 2 drops trailing zeros from the payload
        elif mlen > need:
            payload = payload[:need]
        values = layout.unpacker.unpack(payload)
        if layout.identity:
            args: list[Any] = list(values)
        else:
            args = [values[start] if n == 0 else list(values[start : start + n]) for start, n in layout.fields]
        if layout.has_text:
            args = [a.rstrip(b"\x00") if isinstance(a, bytes) else a for a in args]
        message = layout.cls(*args)
        packet = bytearray(data[i:end])
        message._signed = False
        message._msgbuf = packet
        message._payload = packet[6:-_CRC_LEN]  # as pymavlink's decode slices it
        message._crc = crc
        message._header = mavlink.MAVLink_header(msg_id, 0, data[i + 3], mlen, data[i + 4], data[i + 5], data[i + 6])
        out.append(message)
        i = end
    return out


def single_packet_id(data: bytes) -> int | None:
    """The message id of a datagram that is exactly one valid packet `decode_datagram` takes (MAVLink 2,
    unsigned, of the dialect, its CRC checked); None for anything else. Lets a receiver keep a packet it only
    logs as bytes, and decode it later."""
    size = len(data)
    if (
        size < _HEADER_LEN + _CRC_LEN
        or data[0] != _MAGIC_V2
        or data[2] != 0
        or size != _HEADER_LEN + data[1] + _CRC_LEN
    ):
        return None
    msg_id = data[7] | (data[8] << 8) | (data[9] << 16)
    layout = _LAYOUTS.get(msg_id)
    if layout is None:
        return None
    crc = data[size - 2] | (data[size - 1] << 8)
    if _mcrf4xx(layout.crc_extra, _mcrf4xx(data[1 : size - _CRC_LEN], _CRC_INIT)) != crc:
        return None
    return msg_id


def encode(message: MavMessage, mav: Any) -> bytes | None:
    """The packet pymavlink's `message.pack(mav)` gives, for an unsigned link; None otherwise (then pymavlink
    packs and signs). Unlike pymavlink it leaves the message's own buffers alone: nothing reads them from a sent
    message."""
    layout = _BY_CLASS.get(type(message))
    if layout is None or mav.signing.sign_outgoing:
        return None
    if layout.scalars is not None:
        payload = layout.unpacker.pack(*layout.scalars(message))
    else:
        values: list[Any] = []
        for name, n in layout.wire:
            value = getattr(message, name)
            if n:
                values.extend(value[:n])
            else:
                values.append(value)
        payload = layout.unpacker.pack(*values)
    # MAVLink 2 drops the payload's trailing zeros, but keeps its first byte.
    payload = payload.rstrip(b"\x00") or payload[:1]
    plen = len(payload)
    msg_id = layout.msg_id
    header = _HEADER.pack(
        _MAGIC_V2, plen, 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16
    )
    body = header + payload
    return body + _CRC.pack(_mcrf4xx(layout.crc_extra, _mcrf4xx(body[1:], _CRC_INIT)))
