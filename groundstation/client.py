"""The ground station's MAVLink client: heartbeat, vehicle discovery, parameters, mission upload, commands.

It behaves like any GCS towards the vehicle: its own HEARTBEAT (MAV_TYPE_GCS) at 1 Hz once the vehicle is
known, every command retried while no COMMAND_ACK comes, every negative answer turned into words (the
MAV_RESULT / MAV_MISSION_RESULT name and the reason the vehicle gave in its STATUSTEXT). Every packet sent
or received goes to the tlog, and every received message to the flight state and the listeners (the rerun
sink), also while an operation waits for its answer, so no telemetry is lost during the setup.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from booster import protocol as p
from booster.link import MavEndpoint, MavMessage, Transport, mavlink
from groundstation.telemetry import Event, FlightState, Text
from groundstation.tlog import TlogWriter


class GcsError(Exception):
    """A ground-station operation failed; the message says what and why, in words."""


class NoVehicleError(GcsError):
    pass


class CommandRefusedError(GcsError):
    pass


class MissionRejectedError(GcsError):
    pass


class ParamRejectedError(GcsError):
    pass


@dataclass(frozen=True, slots=True)
class GcsTiming:
    """Wall-clock timing of the client's waits and retries."""

    heartbeat_s: float = 1.0  # our HEARTBEAT period (MAVLink's 1 Hz)
    ack_timeout_s: float = 0.5  # a COMMAND_ACK later than this: send the command again
    command_tries: int = 5
    param_timeout_s: float = 0.5  # PARAM_VALUE echo / list progress
    param_tries: int = 5
    mission_timeout_s: float = 1.0  # MISSION_REQUEST / MISSION_ACK
    mission_tries: int = 5
    reason_wait_s: float = 0.3  # after a negative answer, how long the vehicle's STATUSTEXT reason is waited for
    vehicle_lost_s: float = p.PEER_SILENT_S  # no HEARTBEAT for this long: the link is lost


class Listener(Protocol):
    def on_message(self, message: MavMessage, state: FlightState) -> None: ...

    def on_event(self, event: Event) -> None: ...


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums[enum].get(value)
    return entry.name.removeprefix(prefix) if entry is not None else str(value)


def result_name(result: int) -> str:
    return _enum_name("MAV_RESULT", result, "MAV_RESULT_")


def command_name(command: int) -> str:
    return _enum_name("MAV_CMD", command, "MAV_CMD_")


def mission_result_name(result: int) -> str:
    return _enum_name("MAV_MISSION_RESULT", result, "MAV_MISSION_")


def _float32(value: float) -> float:
    result: float = struct.unpack("<f", struct.pack("<f", value))[0]
    return result


class GroundStation:
    def __init__(
        self,
        transport: Transport,
        tlog: TlogWriter | None = None,
        *,
        timing: GcsTiming = GcsTiming(),
        clock: Callable[[], float] = time.monotonic,
        listeners: tuple[Listener, ...] = (),
    ) -> None:
        self.endpoint = MavEndpoint(transport, p.SYSID_GCS, p.COMPID_GCS)
        self.tlog = tlog
        self.timing = timing
        self.clock = clock
        self.listeners = listeners
        self.state = FlightState()
        self.vehicle: tuple[int, int] | None = None  # (system, component) from its first HEARTBEAT
        self.last_vehicle_heartbeat: float | None = None
        self.params: dict[str, float] = {}
        self.received = 0  # messages from the vehicle
        self.sent = 0
        self.negative_answers: list[str] = []  # every refusal, in words, in the order they came
        self._next_heartbeat = 0.0

    # --- plumbing --------------------------------------------------------------------------------------
    def send(self, message: MavMessage) -> None:
        data = self.endpoint.send(message)
        self.sent += 1
        if self.tlog is not None:
            self.tlog.write(data)

    def _heartbeat_due(self) -> None:
        now = self.clock()
        if self.vehicle is None or now < self._next_heartbeat:
            return
        self._next_heartbeat = now + self.timing.heartbeat_s
        self.send(
            mavlink.MAVLink_heartbeat_message(
                type=mavlink.MAV_TYPE_GCS,
                autopilot=mavlink.MAV_AUTOPILOT_INVALID,
                base_mode=0,
                custom_mode=0,
                system_status=mavlink.MAV_STATE_ACTIVE,
                mavlink_version=3,
            )
        )

    def pump(self, timeout_s: float) -> list[MavMessage]:
        """Receive one datagram (waiting up to `timeout_s`), log and dispatch it; keep our heartbeat going."""
        self._heartbeat_due()
        messages = self.endpoint.recv(max(0.0, timeout_s))
        for message in messages:
            self._dispatch(message)
        return messages

    def _dispatch(self, message: MavMessage) -> None:
        if self.tlog is not None:
            self.tlog.write(bytes(message.get_msgbuf()))
        self.received += 1
        if message.get_type() == "HEARTBEAT" and message.type != mavlink.MAV_TYPE_GCS:
            if self.vehicle is None:
                self.vehicle = (message.get_srcSystem(), message.get_srcComponent())
            self.last_vehicle_heartbeat = self.clock()
        events = self.state.handle(message)
        for listener in self.listeners:
            listener.on_message(message, self.state)
            for event in events:
                listener.on_event(event)

    def _wait(self, match: Callable[[MavMessage], bool], timeout_s: float) -> MavMessage | None:
        deadline = self.clock() + timeout_s
        while True:
            remaining = deadline - self.clock()
            if remaining <= 0.0:
                return None
            for message in self.pump(min(remaining, 0.05)):
                if match(message):
                    return message

    def _reason(self, since_index: int) -> str:
        """The vehicle's STATUSTEXT about a refusal (the first warning after the request): it is sent right after
        the answer, so wait a moment for it."""
        deadline = self.clock() + self.timing.reason_wait_s
        while True:
            for text in self.state.texts[since_index:]:
                if text.severity <= mavlink.MAV_SEVERITY_WARNING:
                    return text.text
            if self.clock() >= deadline:
                return ""
            self.pump(0.02)

    def _refused(self, what: str, reason: str) -> str:
        words = f"{what}: {reason}" if reason else what
        self.negative_answers.append(words)
        return words

    @property
    def target(self) -> tuple[int, int]:
        if self.vehicle is None:
            raise GcsError("no vehicle yet")
        return self.vehicle

    def vehicle_lost(self) -> bool:
        last = self.last_vehicle_heartbeat
        return last is None or self.clock() - last > self.timing.vehicle_lost_s

    # --- the vehicle ----------------------------------------------------------------------------------
    def wait_vehicle(self, timeout_s: float, alive: Callable[[], str | None] = lambda: None) -> tuple[int, int]:
        """Wait for the vehicle's HEARTBEAT; `alive` may end the wait early with a reason (a dead process)."""
        deadline = self.clock() + timeout_s
        while self.vehicle is None:
            problem = alive()
            if problem is not None:
                raise NoVehicleError(f"no vehicle: {problem}")
            if self.clock() > deadline:
                raise NoVehicleError(
                    f"no vehicle: no HEARTBEAT on UDP port {self._port()} within {timeout_s:g} s "
                    "(is the flight software running and sending to this port?)"
                )
            self.pump(0.1)
        return self.vehicle

    def _port(self) -> str:
        port = getattr(self.endpoint.transport, "local_port", None)
        return str(port) if port is not None else "(in memory)"

    # --- parameters -----------------------------------------------------------------------------------
    def download_params(self) -> dict[str, float]:
        """Every parameter: PARAM_REQUEST_LIST, then PARAM_REQUEST_READ for any index that did not come."""
        system, component = self.target
        values: dict[int, tuple[str, float]] = {}
        count: int | None = None

        def collect(message: MavMessage) -> bool:
            nonlocal count
            if message.get_type() != "PARAM_VALUE":
                return False
            count = int(message.param_count)
            values[int(message.param_index)] = (_param_id(message.param_id), float(message.param_value))
            return count is not None and len(values) >= count

        for _ in range(self.timing.param_tries):
            self.send(mavlink.MAVLink_param_request_list_message(system, component))
            if self._wait_quiet(collect):
                break
            if count is not None:
                break  # a list is coming: the gaps are read one by one below
        if count is None:
            raise GcsError(f"parameter download: no PARAM_VALUE after {self.timing.param_tries} requests")
        for index in range(count):
            for _ in range(self.timing.param_tries):
                if index in values:
                    break
                self._read_index(index, collect, values)
            if index not in values:
                raise GcsError(f"parameter download: index {index} of {count} never came")
        self.params = {name: value for name, value in (values[i] for i in range(count))}
        return self.params

    def _read_index(
        self, index: int, collect: Callable[[MavMessage], bool], values: dict[int, tuple[str, float]]
    ) -> None:
        system, component = self.target
        self.send(mavlink.MAVLink_param_request_read_message(system, component, b"", index))
        self._wait(lambda m: collect(m) or index in values, self.timing.param_timeout_s)

    def _wait_quiet(self, done: Callable[[MavMessage], bool]) -> bool:
        """Pump until `done` or no PARAM_VALUE for a timeout; True when done."""
        last = self.clock()
        while self.clock() - last < self.timing.param_timeout_s:
            for message in self.pump(0.05):
                if message.get_type() == "PARAM_VALUE":
                    last = self.clock()
                if done(message):
                    return True
        return False

    def set_param(self, name: str, value: float) -> float:
        """PARAM_SET and check the echo; a refused value comes back as the old one, with a reason."""
        system, component = self.target
        wanted = _float32(value)
        for _ in range(self.timing.param_tries):
            texts_before = len(self.state.texts)
            self.send(
                mavlink.MAVLink_param_set_message(
                    system, component, name.encode("ascii"), value, mavlink.MAV_PARAM_TYPE_REAL32
                )
            )
            echo = self._wait(
                lambda m: m.get_type() == "PARAM_VALUE" and _param_id(m.param_id) == name,
                self.timing.param_timeout_s,
            )
            if echo is None:
                reason = self._reason(texts_before)
                if reason:
                    raise ParamRejectedError(self._refused(f"PARAM_SET {name}={value:g} refused", reason))
                continue
            got = float(echo.param_value)
            self.params[name] = got
            if got == wanted or math.isclose(got, wanted, rel_tol=1e-6, abs_tol=0.0):
                return got
            reason = self._reason(texts_before)
            raise ParamRejectedError(
                self._refused(f"PARAM_SET {name}={value:g} refused (vehicle kept {got:g})", reason)
            )
        raise ParamRejectedError(
            self._refused(f"PARAM_SET {name}={value:g}", f"no PARAM_VALUE echo after {self.timing.param_tries} tries")
        )

    # --- mission --------------------------------------------------------------------------------------
    def upload_landing_target(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """The mission protocol's upload of one MAV_CMD_NAV_LAND item, retried on silence."""
        system, component = self.target
        item = mavlink.MAVLink_mission_item_int_message(
            target_system=system,
            target_component=component,
            seq=0,
            frame=mavlink.MAV_FRAME_GLOBAL_INT,
            command=p.MAV_CMD_NAV_LAND,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=math.nan,  # yaw: the vehicle's choice
            x=round(lat_deg * 1e7),
            y=round(lon_deg * 1e7),
            z=alt_m,
            mission_type=mavlink.MAV_MISSION_TYPE_MISSION,
        )
        texts_before = len(self.state.texts)

        def answer(m: MavMessage) -> bool:
            return m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")

        for _ in range(self.timing.mission_tries):
            self.send(mavlink.MAVLink_mission_count_message(system, component, 1, mavlink.MAV_MISSION_TYPE_MISSION))
            reply = self._wait(answer, self.timing.mission_timeout_s)
            if reply is None:
                continue
            for _ in range(self.timing.mission_tries):
                if reply is not None and reply.get_type() == "MISSION_ACK":
                    return self._mission_ack(reply, texts_before)
                if reply is not None and reply.seq != 0:
                    raise MissionRejectedError(self._refused("mission upload", f"vehicle asked for item {reply.seq}"))
                self.send(item)
                reply = self._wait(answer, self.timing.mission_timeout_s)
            raise MissionRejectedError(self._refused("mission upload", "no MISSION_ACK for the landing item"))
        raise MissionRejectedError(
            self._refused("mission upload", f"no answer to MISSION_COUNT after {self.timing.mission_tries} tries")
        )

    def _mission_ack(self, ack: MavMessage, texts_before: int) -> None:
        if ack.type == mavlink.MAV_MISSION_ACCEPTED:
            return
        reason = self._reason(texts_before)
        what = f"mission rejected ({mission_result_name(ack.type)})"
        raise MissionRejectedError(self._refused(what, reason))

    # --- commands -------------------------------------------------------------------------------------
    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG, resent (confirmation counting up) until its COMMAND_ACK comes; the MAV_RESULT."""
        system, component = self.target
        padded = (*params, *([0.0] * (7 - len(params))))
        for confirmation in range(self.timing.command_tries):
            self.send(mavlink.MAVLink_command_long_message(system, component, command, confirmation, *padded))
            ack = self._wait(
                lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, self.timing.ack_timeout_s
            )
            if ack is not None:
                return int(ack.result)
        raise CommandRefusedError(
            self._refused(f"{command_name(command)}", f"no COMMAND_ACK after {self.timing.command_tries} tries")
        )

    def command_accepted(self, command: int, *params: float, retry_while_busy_s: float = 0.0) -> None:
        """A command that must be accepted; TEMPORARILY_REJECTED is retried for up to `retry_while_busy_s`."""
        deadline = self.clock() + retry_while_busy_s
        while True:
            texts_before = len(self.state.texts)
            result = self.command(command, *params)
            if result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
                return
            if result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and self.clock() < deadline:
                self._wait(lambda _: False, 0.2)
                continue
            reason = self._reason(texts_before)
            raise CommandRefusedError(self._refused(f"{command_name(command)} {result_name(result)}", reason))

    def arm(self, nav_wait_s: float) -> None:
        self.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, retry_while_busy_s=nav_wait_s)

    def mission_start(self) -> None:
        self.command_accepted(mavlink.MAV_CMD_MISSION_START, 0.0, 0.0)

    def texts_since(self, index: int) -> list[Text]:
        return self.state.texts[index:]


def _param_id(raw: str | bytes) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw
    return text.split("\0", 1)[0]
