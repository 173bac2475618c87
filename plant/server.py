"""`booster plant`: the physics as a MAVLink HIL server (PX4's simulator API over UDP).

Lockstep (default): the plant's time is the only clock. Frame k's sensors go out and the plant waits for the
HIL_ACTUATOR_CONTROLS that echoes frame k's time_usec; a late answer makes it resend frame k (the same
bytes), and a FSW that stays silent is reported within a bounded wall time instead of hanging. Real-time:
frames are paced to the wall clock times a speed factor and the newest valid command is held.
Bad actuator messages (malformed, out of range, not finite) are counted and never integrated.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from booster import protocol as p
from booster.heap import freeze_startup_heap
from booster.link import MavEndpoint, MavMessage, Transport
from booster.mission import Mission
from plant.actuators import ActuatorCommand
from plant.hil_codec import HilEncoder, statustext
from plant.simulation import FrameOutput, Plant
from plant.truth_log import TruthLog, write_touchdown

log = logging.getLogger("booster.plant")


@dataclass(slots=True)
class ServerStats:
    hil_frames: int = 0
    hil_resends: int = 0
    rejected_actuator_messages: int = 0
    stale_actuator_messages: int = 0
    malformed_datagrams: int = 0
    last_rejection: str = ""
    wall_time_s: float = 0.0
    # Lockstep: the wall time from sending frames to their accepted answers, summed (the rest of wall_time_s is
    # the plant's own: physics, sensors, encoding, the truth log, and waiting for the FSW's first datagram).
    answer_wait_s: float = 0.0
    exchange_wall_s: list[float] = field(default_factory=list)  # lockstep: each frame's, when recorded


@dataclass(frozen=True, slots=True)
class ServerResult:
    outcome: str
    reason: str
    stats: ServerStats


@dataclass(frozen=True, slots=True)
class LinkTiming:
    resend_s: float = p.LOCKSTEP_RESEND_S
    silent_s: float = p.PEER_SILENT_S
    first_contact_s: float = p.FIRST_CONTACT_S


class HilServer:
    def __init__(
        self,
        plant: Plant,
        endpoint: MavEndpoint,
        *,
        realtime: bool = False,
        speed: float = 1.0,
        timing: LinkTiming = LinkTiming(),
        clock: Callable[[], float] = time.monotonic,
        record_exchange: bool = False,
    ) -> None:
        self.plant = plant
        self.endpoint = endpoint
        self.realtime = realtime
        self.speed = speed
        self.timing = timing
        self.clock = clock
        self.record_exchange = record_exchange
        self.stats = ServerStats()
        self.truth = TruthLog(eager=True)
        mission = plant.mission
        self._encoder = HilEncoder(mission.sensors.reference, mission.environment.earth_radius_m)
        self._command: ActuatorCommand | None = None
        self._last_heard = 0.0

    # --- receiving ----------------------------------------------------------------------------------------
    def _accept(self, message: MavMessage, frame_usec: int | None) -> bool:
        """Handle one message; True when it is the valid actuator answer for `frame_usec` (None: any)."""
        if message.get_type() != "HIL_ACTUATOR_CONTROLS":
            return False
        if frame_usec is not None and message.time_usec != frame_usec:
            self.stats.stale_actuator_messages += 1  # an answer to a frame already settled (a resend's twin)
            return False
        try:
            controls = p.validate_controls(list(message.controls), ideal_wrench=self.plant.ideal_wrench)
        except p.ActuatorValueError as error:
            self.stats.rejected_actuator_messages += 1
            self.stats.last_rejection = str(error)
            log.warning("rejected: %s", error)
            return False
        self._command = ActuatorCommand.from_controls(controls, self.plant.scaling, self.plant.ideal_wrench)
        return True

    def _receive(self, timeout_s: float, frame_usec: int | None) -> bool:
        messages = self.endpoint.recv(timeout_s)
        if messages:
            self._last_heard = self.clock()
        answered = False
        for message in messages:
            answered = self._accept(message, frame_usec) or answered
        self.stats.malformed_datagrams = self.endpoint.counters.malformed_datagrams
        return answered

    def wait_for_contact(self) -> bool:
        """Wait for the FSW's first datagram (over UDP this is also how the plant learns its address)."""
        deadline = self.clock() + self.timing.first_contact_s
        while self.clock() < deadline:
            if self.endpoint.recv(min(0.1, max(0.0, deadline - self.clock()))):
                self._last_heard = self.clock()
                return True
        return False

    # --- the loops ----------------------------------------------------------------------------------------
    def _send_frame(self, out: FrameOutput) -> list[bytes]:
        """The frame's sensor messages in one datagram, then its truth in another, logged here too: the FSW's
        cycle starts on the first while the plant encodes, sends and logs the second (one datagram instead
        of four, and the truth off the lockstep's critical path). Returns what a resend repeats."""
        sensors = b"".join(self.endpoint.pack(m) for m in self._encoder.sensor_messages(out))
        self.endpoint.send_bytes(sensors)
        self.endpoint.send_bytes(self.endpoint.pack(self._encoder.hil_state_quaternion(out.truth)))
        self.truth.append(out.truth)
        return [sensors]

    def _silent(self) -> bool:
        return self.clock() - self._last_heard > self.timing.silent_s

    def _lockstep_exchange(self, out: FrameOutput) -> str | None:
        """Send frame k, wait for its answer; None when answered, else why not."""
        packets = self._send_frame(out)
        self.plant.prepare_next_frame()  # while the FSW computes its answer
        sent_at = last_send = self.clock()
        while True:
            remaining = self.timing.resend_s - (self.clock() - last_send)
            if self._receive(max(0.0, remaining), out.truth.time_usec):
                waited = self.clock() - sent_at
                self.stats.answer_wait_s += waited
                if self.record_exchange:
                    self.stats.exchange_wall_s.append(waited)
                return None
            if self._silent():
                return (
                    f"FSW silent for {self.timing.silent_s:g} s at frame {self.plant.frames} "
                    f"(t = {out.truth.t_s:.2f} s): no valid HIL_ACTUATOR_CONTROLS"
                )
            if self.clock() - last_send >= self.timing.resend_s:
                for packet in packets:
                    self.endpoint.send_bytes(packet)
                self.stats.hil_resends += 1
                last_send = self.clock()

    def _realtime_exchange(self, out: FrameOutput, deadline: float) -> str | None:
        self._send_frame(out)
        self.plant.prepare_next_frame()
        while True:
            remaining = deadline - self.clock()
            if remaining <= 0.0:
                break
            self._receive(remaining, None)
        if self._silent():
            return f"FSW silent for {self.timing.silent_s:g} s at t = {out.truth.t_s:.2f} s"
        return None

    def run(self) -> ServerResult:
        freeze_startup_heap()
        started = self.clock()
        outcome, reason = "error", "FSW never made contact"
        try:
            if not self.wait_for_contact():
                reason = f"no FSW contact within {self.timing.first_contact_s:g} s"
                log.error(reason)
                return ServerResult(outcome, reason, self.stats)
            out = self.plant.observe()
            frame_period_s = self.plant.frame_dt_s / self.speed
            deadline = self.clock() + frame_period_s
            while True:
                self.stats.hil_frames += 1
                if out.touchdown is not None or out.timed_out:
                    self._send_frame(out)  # the FSW sees the last frame, then hears how it ended
                    break
                problem = self._realtime_exchange(out, deadline) if self.realtime else self._lockstep_exchange(out)
                if problem is not None:
                    outcome, reason = "error", problem
                    log.error(problem)
                    return ServerResult(outcome, reason, self.stats)
                deadline += frame_period_s
                self.plant.advance(self._command)
                out = self.plant.observe()
            if out.touchdown is not None:
                outcome, reason = out.touchdown.outcome, out.touchdown.outcome_reason
                notice = f"{p.PLANT_TOUCHDOWN_PREFIX} {outcome} t={out.touchdown.time_s:.2f}"
            else:
                outcome = "timeout"
                reason = f"no touchdown within the {self.plant.mission.simulation.time_limit_s:g} s time limit"
                notice = f"{p.PLANT_END_PREFIX} timeout"
            for _ in range(3):  # UDP may drop one; the FSW de-duplicates by text
                self.endpoint.send(statustext(notice))
            return ServerResult(outcome, reason, self.stats)
        finally:
            self.stats.wall_time_s = self.clock() - started

    def write_outputs(self, out_dir: Path, result: ServerResult, seed: int) -> None:
        self.truth.write(out_dir / "truth.csv")
        write_touchdown(
            out_dir / "touchdown.json",
            self.plant.finished,
            result.outcome,
            result.reason,
            self.plant.mission.name,
            seed,
        )
        # The link figures go beside the verdict for the run's report.
        path = out_dir / "touchdown.json"
        body = json.loads(path.read_text(encoding="utf-8"))
        stats = asdict(self.stats)
        stats.pop("exchange_wall_s")
        body["link"] = stats
        body["mission_time_s"] = self.plant.mission_time_s
        path.write_text(json.dumps(body, indent=2) + "\n", encoding="utf-8")


def serve(
    mission: Mission,
    *,
    seed: int,
    out_dir: Path,
    realtime: bool,
    speed: float,
    transport: Transport,
) -> int:
    """Run the HIL server until touchdown, time limit or a lost FSW; 0 when landed, 1 otherwise."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s plant %(levelname)s %(message)s", stream=sys.stderr)
    plant = Plant(mission, seed)
    endpoint = MavEndpoint(transport, p.SYSID_PLANT, p.COMPID_PLANT)
    server = HilServer(plant, endpoint, realtime=realtime, speed=speed)
    log.info("%s: serving %s, seed %d", mission.name, "real time" if realtime else "lockstep", seed)
    result = ServerResult("error", "interrupted", server.stats)
    try:
        result = server.run()
    except KeyboardInterrupt:
        result = ServerResult("error", "interrupted", server.stats)
        raise
    finally:
        server.write_outputs(out_dir, result, seed)
        endpoint.close()
        log.info(
            "%s: %s (%s); %d frames, %d resends, %d rejected, %d malformed; truth in %s",
            mission.name,
            result.outcome,
            result.reason,
            server.stats.hil_frames,
            server.stats.hil_resends,
            server.stats.rejected_actuator_messages,
            server.stats.malformed_datagrams,
            out_dir,
        )
    return 0 if result.outcome == "landed" else 1
