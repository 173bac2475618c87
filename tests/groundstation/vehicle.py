"""A vehicle for ground-station tests: the FSW's real ground link (fsw/ground_link.py) serviced in a thread over
an in-memory pipe, with a fake application whose answers the test sets. The bytes are real MAVLink 2."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from booster import protocol as p
from booster.link import MavEndpoint, MemoryTransport, mavlink
from fsw.ground_link import GroundLink
from fsw.params import ParamStore
from groundstation.client import GcsTiming, GroundStation
from groundstation.tlog import TlogWriter
from tests.fsw.test_ground_link import FakeCommands, snapshot

SERVICE_PERIOD_S = 0.002  # the vehicle's cycle: fast, so the tests are quick
# Short waits: an in-memory vehicle answers within a cycle, and the failure tests wait out every retry.
FAST = GcsTiming(
    ack_timeout_s=0.1,
    param_timeout_s=0.1,
    mission_timeout_s=0.1,
    reason_wait_s=0.1,
    heartbeat_s=0.05,
    vehicle_lost_s=1.0,
)


@dataclass
class LossyTransport:
    """The ground station's end of the pipe, dropping the first `drop` outgoing packets that `match`."""

    inner: MemoryTransport
    match: Callable[[bytes], bool] = lambda _: False
    drop: int = 0
    dropped: list[bytes] = field(default_factory=list)

    def send(self, data: bytes) -> None:
        if self.drop > 0 and self.match(data):
            self.drop -= 1
            self.dropped.append(data)
            return
        self.inner.send(data)

    def recv(self, timeout_s: float) -> bytes | None:
        return self.inner.recv(timeout_s)

    def close(self) -> None:
        self.inner.close()


def is_message(message_id: int) -> Callable[[bytes], bool]:
    """Matches a MAVLink 2 packet of this message id (bytes 7..9, little endian)."""
    return lambda data: len(data) > 10 and data[0] == 0xFD and int.from_bytes(data[7:10], "little") == message_id


@dataclass
class Vehicle:
    link: GroundLink
    commands: FakeCommands
    params: ParamStore
    transport: LossyTransport


@contextmanager
def vehicle(tlog: TlogWriter | None = None, *, silent: bool = False) -> Iterator[tuple[GroundStation, Vehicle]]:
    """A ground station and a serviced vehicle on the two ends of one pipe; `silent`: the vehicle never runs."""
    vehicle_end, gcs_end = MemoryTransport.pair()
    params = ParamStore()
    commands = FakeCommands()
    link = GroundLink(MavEndpoint(vehicle_end, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT), params, commands)
    transport = LossyTransport(gcs_end)
    gs = GroundStation(transport, tlog, timing=FAST)
    stop = threading.Event()

    def run() -> None:
        start = time.monotonic()
        while not stop.is_set():
            link.service(time.monotonic() - start, snapshot())
            time.sleep(SERVICE_PERIOD_S)

    thread = threading.Thread(target=run, daemon=True)
    if not silent:
        thread.start()
    try:
        yield gs, Vehicle(link, commands, params, transport)
    finally:
        stop.set()
        if thread.is_alive():
            thread.join(2.0)


MISSION_COUNT_ID = mavlink.MAVLINK_MSG_ID_MISSION_COUNT
COMMAND_LONG_ID = mavlink.MAVLINK_MSG_ID_COMMAND_LONG
