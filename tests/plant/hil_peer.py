"""A minimal FSW stand-in for the HIL server tests: answers every HIL_SENSOR over real UDP, and can drop,
corrupt or stop its answers on chosen frames."""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

from booster import protocol as p
from booster.link import MavEndpoint, UdpTransport, mavlink

SEPARATE_ONLY = [0.0] * p.N_CHANNELS
SEPARATE_ONLY[p.Channel.SEPARATION] = 1.0


@dataclass
class PeerScript:
    drop_first_answer: set[int] = field(default_factory=set)  # frame indices whose first answer is lost
    garbage_before: set[int] = field(default_factory=set)  # frames preceded by bad datagrams
    silent_after: int | None = None  # stop answering after this frame index


class EchoPeer(threading.Thread):
    def __init__(self, plant_port: int, script: PeerScript | None = None) -> None:
        super().__init__(daemon=True)
        self.transport = UdpTransport(p.LOCALHOST, 0, remote=(p.LOCALHOST, plant_port))
        self.endpoint = MavEndpoint(self.transport, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
        self.script = script or PeerScript()
        self.frames_seen: list[int] = []  # distinct time_usec, in order
        self.statustexts: list[str] = []
        self._dropped: set[int] = set()
        self._halt = threading.Event()

    def stop(self) -> None:
        self._halt.set()

    def _answer(self, time_usec: int, controls: list[float]) -> None:
        self.endpoint.send(
            mavlink.MAVLink_hil_actuator_controls_message(time_usec, controls, p.HIL_MODE_ARMED, p.HIL_FLAG_LOCKSTEP)
        )

    def _send_garbage(self, time_usec: int) -> None:
        self.transport.send(b"\x00\x01 not mavlink at all")
        good = self.endpoint.pack(
            mavlink.MAVLink_hil_actuator_controls_message(time_usec, SEPARATE_ONLY, 0, p.HIL_FLAG_LOCKSTEP)
        )
        self.transport.send(good[: len(good) // 2])  # truncated
        corrupted = bytearray(good)
        corrupted[-1] ^= 0xFF  # bad checksum
        self.transport.send(bytes(corrupted))
        for bad_index, bad_value in ((0, math.nan), (0, 2.0), (int(p.Channel.ENGINES), 2.0), (3, math.inf)):
            controls = list(SEPARATE_ONLY)
            controls[bad_index] = bad_value
            self._answer(time_usec, controls)

    def run(self) -> None:
        self.endpoint.send(mavlink.MAVLink_heartbeat_message(23, 0, 0, 0, 0, 3))
        while not self._halt.is_set():
            for message in self.endpoint.recv(0.05):
                kind = message.get_type()
                if kind == "STATUSTEXT":
                    self.statustexts.append(message.text)
                    continue
                if kind != "HIL_SENSOR":
                    continue
                usec = message.time_usec
                if not self.frames_seen or self.frames_seen[-1] != usec:
                    self.frames_seen.append(usec)
                index = len(self.frames_seen) - 1
                script = self.script
                if script.silent_after is not None and index > script.silent_after:
                    continue
                if index in script.drop_first_answer and index not in self._dropped:
                    self._dropped.add(index)
                    continue
                if index in script.garbage_before and index not in self._dropped:
                    self._dropped.add(index)
                    self._send_garbage(usec)
                self._answer(usec, SEPARATE_ONLY)
        self.transport.close()
