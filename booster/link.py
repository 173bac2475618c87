"""MAVLink 2 endpoints over UDP, and an in-memory transport that carries the very same bytes.

A transport moves datagrams; an endpoint turns them into messages and back, one datagram at a time (a UDP
datagram holds whole packets, so a parser never carries a half packet from one datagram into the next).
Malformed datagrams are counted and dropped, never raised.
"""

from __future__ import annotations

import contextlib
import os
import queue
import select
import socket
import time
from dataclasses import dataclass
from typing import Any, Protocol

os.environ.setdefault("MAVLINK20", "1")  # for pymavlink.mavutil users in the same process
# The development dialect: common plus AVAILABLE_MODES and CURRENT_MODE, which the FSW announces.
from pymavlink.dialects.v20 import development as mavlink

from booster import framing

MavMessage = Any  # pymavlink's generated message classes carry no type information
MAX_DATAGRAM = 65_535
# The UDP payload that fits one Ethernet frame (1500 - 20 IP - 8 UDP): a GCS across a LAN gets batched telemetry
# unfragmented, and one lost datagram loses at most this much.
ETHERNET_UDP_PAYLOAD_BYTES = 1472
# In lockstep each process waits for the other about a millisecond a frame: polling the socket for up to this
# long before blocking saves the scheduler's wake-up on each of the two hand-overs (6 -> 9x real time over UDP,
# benchmarks/bench_fsw.py). It yields between polls, so a third busy process is not starved (with a CPU-bound
# process beside it a flight ran at 2.5x without the yield, 6.8x with it); real-time runs block at once.
LOCKSTEP_SPIN_S = 0.002


class Transport(Protocol):
    def send(self, data: bytes) -> None: ...

    def recv(self, timeout_s: float) -> bytes | None: ...

    def close(self) -> None: ...


def bound_udp_socket(host: str, port: int = 0) -> socket.socket:
    """An IPv4 UDP socket bound to (host, port; 0: a free one). A launcher binds the plant's this way and hands
    it over (`booster plant --socket-fd`): the port is known before the plant has started, so the FSW starts
    beside it, and its first datagrams wait in the socket until the plant reads them."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return sock


class UdpTransport:
    """One UDP socket. The peer is given, or learnt from the first datagram received (a server's way)."""

    def __init__(
        self,
        bind_host: str,
        bind_port: int,
        remote: tuple[str, int] | None = None,
        spin_s: float = 0.0,
        *,
        sock: socket.socket | None = None,  # already bound (`inherited`): bind_host and bind_port unused
    ) -> None:
        self.spin_s = spin_s  # how long `recv` polls before it blocks (LOCKSTEP_SPIN_S in lockstep)
        self._sock = bound_udp_socket(bind_host, bind_port) if sock is None else sock
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self._sock.setblocking(False)
        self.remote = remote
        self.foreign_datagrams = 0  # from an address other than the locked peer

    @classmethod
    def inherited(cls, fd: int, spin_s: float = 0.0) -> UdpTransport:
        """The bound UDP socket a launcher passed down as file descriptor `fd`; ValueError if it is none."""
        try:
            sock = socket.socket(fileno=fd)
        except OSError as error:
            raise ValueError(f"file descriptor {fd} is not an open socket ({error.strerror})") from None
        if sock.family != socket.AF_INET or sock.type != socket.SOCK_DGRAM or sock.getsockname()[1] == 0:
            sock.detach()  # not ours to close
            raise ValueError(f"file descriptor {fd} is not a bound IPv4 UDP socket")
        return cls("", 0, spin_s=spin_s, sock=sock)

    @property
    def local_port(self) -> int:
        port: int = self._sock.getsockname()[1]
        return port

    def send(self, data: bytes) -> None:
        if self.remote is None:
            return  # no peer yet: a server has nobody to talk to until someone speaks
        # A loopback peer not up yet, or a full buffer: UDP may drop, and the protocol resends.
        with contextlib.suppress(ConnectionRefusedError, BlockingIOError):
            self._sock.sendto(data, self.remote)

    def _poll(self, for_s: float) -> tuple[bytes, tuple[str, int]] | None:
        end = time.perf_counter() + for_s
        while True:
            try:
                data, address = self._sock.recvfrom(MAX_DATAGRAM)
                return data, address
            except BlockingIOError:
                if time.perf_counter() >= end:
                    return None
                os.sched_yield()  # a third busy process (a test run, a second flight) still gets the core
            except ConnectionRefusedError:
                continue  # ICMP from an earlier send to a closed port

    def recv(self, timeout_s: float) -> bytes | None:
        while True:
            try:
                data, address = self._sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                if timeout_s <= 0.0:
                    return None
                spin_s = min(self.spin_s, timeout_s)
                polled = self._poll(spin_s) if spin_s > 0.0 else None
                if polled is None:
                    ready, _, _ = select.select([self._sock], [], [], timeout_s - spin_s)
                    if not ready:
                        return None
                    timeout_s = 0.0
                    continue
                data, address = polled
            except ConnectionRefusedError:
                continue  # ICMP from an earlier send to a closed port
            if self.remote is None:
                self.remote = (address[0], address[1])
            elif (address[0], address[1]) != self.remote:
                self.foreign_datagrams += 1
                continue
            return data

    def close(self) -> None:
        self._sock.close()


class MemoryTransport:
    """One end of an in-process pipe; `MemoryTransport.pair()` gives both ends. Thread-safe, so a plant and a
    FSW can run in two threads exactly as they would over UDP, or one thread can step both."""

    def __init__(self, inbox: queue.SimpleQueue[bytes], outbox: queue.SimpleQueue[bytes]) -> None:
        self._inbox = inbox
        self._outbox = outbox

    @staticmethod
    def pair() -> tuple[MemoryTransport, MemoryTransport]:
        a_to_b: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        b_to_a: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        return MemoryTransport(b_to_a, a_to_b), MemoryTransport(a_to_b, b_to_a)

    def send(self, data: bytes) -> None:
        self._outbox.put(bytes(data))

    def recv(self, timeout_s: float) -> bytes | None:
        try:
            if timeout_s <= 0.0:
                return self._inbox.get_nowait()
            return self._inbox.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self) -> None:
        while not self._inbox.empty():
            self._inbox.get_nowait()


@dataclass(slots=True)
class LinkCounters:
    datagrams_in: int = 0
    messages_in: int = 0
    malformed_datagrams: int = 0
    messages_out: int = 0


class MavEndpoint:
    """MAVLink 2 framing over a transport, with this side's system and component ids."""

    def __init__(self, transport: Transport, system_id: int, component_id: int) -> None:
        self.transport = transport
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.counters = LinkCounters()

    def pack(self, message: MavMessage) -> bytes:
        """One packet, with this link's next sequence number: a receiver counts lost packets by the gaps
        (pymavlink's `MAVLink.send` steps it, but the endpoint packs and sends in two calls)."""
        fast = framing.encode(message, self.mav)
        data: bytes = fast if fast is not None else message.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def send(self, message: MavMessage) -> bytes:
        data = self.pack(message)
        self.transport.send(data)
        self.counters.messages_out += 1
        return data

    def send_bytes(self, data: bytes) -> None:
        self.transport.send(data)
        self.counters.messages_out += 1

    def send_batch(self, messages: list[MavMessage], max_datagram_bytes: int = ETHERNET_UDP_PAYLOAD_BYTES) -> None:
        """Send `messages` in order, as few datagrams of whole packets as fit `max_datagram_bytes`: one system call
        per datagram, not per message (a telemetry burst is 20-40 messages)."""
        pending: list[bytes] = []
        size = 0
        for message in messages:
            packet = self.pack(message)
            if pending and size + len(packet) > max_datagram_bytes:
                self.transport.send(b"".join(pending))
                pending, size = [], 0
            pending.append(packet)
            size += len(packet)
        if pending:
            self.transport.send(b"".join(pending))
        self.counters.messages_out += len(messages)

    def _parse(self, data: bytes) -> list[MavMessage]:
        fast = framing.decode_datagram(data)
        if fast is not None:
            return fast
        try:
            parsed = self.mav.parse_buffer(data) or []
        except (mavlink.MAVError, ValueError, IndexError, TypeError):
            parsed = None
        leftover = self.mav.buf_len() > 0
        if leftover:
            # A truncated packet: drop it here rather than let it swallow the next datagram.
            self.mav.buf = bytearray()
            self.mav.buf_index = 0
            self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        if parsed is None or leftover or any(isinstance(m, mavlink.MAVLink_bad_data) for m in parsed):
            self.counters.malformed_datagrams += 1
            return [m for m in parsed or () if not isinstance(m, mavlink.MAVLink_bad_data)] if not leftover else []
        return list(parsed)

    def recv(self, timeout_s: float) -> list[MavMessage]:
        """Messages of the next datagram within `timeout_s` (possibly none)."""
        data = self.recv_datagram(timeout_s)
        return [] if data is None else self.parse(data)

    def recv_datagram(self, timeout_s: float) -> bytes | None:
        """The next datagram within `timeout_s`, counted, not yet parsed (`parse` it, or keep it as it came)."""
        data = self.transport.recv(timeout_s)
        if data is not None:
            self.counters.datagrams_in += 1
        return data

    def parse(self, data: bytes) -> list[MavMessage]:
        """The messages of a datagram `recv_datagram` gave (none from a malformed one, counted)."""
        messages = self._parse(data)
        self.counters.messages_in += len(messages)
        return messages

    def close(self) -> None:
        self.transport.close()
