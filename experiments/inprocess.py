"""Plant and FSW in one process, one thread, over the in-memory transport: the same MAVLink bytes as UDP,
stepped in lockstep. For fast end-to-end tests, tuning and `booster compare`; the UDP runs must give the same
trajectory. It joins plant and FSW, so it lives beside them, never inside either."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from booster import protocol as p
from booster.link import MavEndpoint, MemoryTransport
from booster.mission import Mission
from fsw.executive import Executive, ExecutiveTiming
from fsw.params import ParamStore
from fsw.thesis_pitch import build_flight_software
from plant.actuators import ActuatorCommand
from plant.hil_codec import HilEncoder, statustext
from plant.simulation import FrameOutput, Plant
from plant.touchdown import Touchdown
from plant.truth_log import TruthLog

AUTOSTART_S = 0.5  # plant time of the automatic arm and start (the mission may set its own)


@dataclass
class InProcessRun:
    plant: Plant
    executive: Executive
    truth: TruthLog
    touchdown: Touchdown | None
    frames: int


def fly_inprocess(
    mission: Mission,
    seed: int,
    out_dir: Path | None = None,
    max_frames: int | None = None,
    on_frame: Callable[[FrameOutput, Executive], None] | None = None,
) -> InProcessRun:
    """on_frame: called once per frame after the FSW answered it, with the plant's frame (its truth) and the
    executive (the FSW's state for that frame): for recording, never for steering."""
    plant = Plant(mission, seed)
    encoder = HilEncoder(mission.sensors.reference, mission.environment.earth_radius_m)
    plant_side, fsw_side = MemoryTransport.pair()
    _, fsw_gcs = MemoryTransport.pair()
    params = ParamStore({"SEQ_AUTOSTART_S": AUTOSTART_S, **mission.fsw.parameters})
    fsw = build_flight_software(mission, params)
    executive = Executive(
        fsw,
        MavEndpoint(fsw_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        MavEndpoint(fsw_gcs, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        pace_standby=False,
        timing=ExecutiveTiming(linger_s=0.0),
    )
    plant_ep = MavEndpoint(plant_side, p.SYSID_PLANT, p.COMPID_PLANT)
    truth = TruthLog()
    out = plant.observe()
    command: ActuatorCommand | None = None
    frames = 0
    while True:
        truth.append(out.truth)
        for message in encoder.frame_messages(out):
            plant_ep.send(message)
        executive.take_frames()
        for message in plant_ep.recv(0.0):
            if message.get_type() == "HIL_ACTUATOR_CONTROLS" and message.time_usec == out.truth.time_usec:
                controls = p.validate_controls(list(message.controls), ideal_wrench=plant.ideal_wrench)
                command = ActuatorCommand.from_controls(controls, plant.scaling, plant.ideal_wrench)
        if on_frame is not None:
            on_frame(out, executive)
        frames += 1
        if out.touchdown is not None or out.timed_out or (max_frames is not None and frames >= max_frames):
            break
        plant.advance(command)
        out = plant.observe()
    # As the HIL server does: the last frame, then how the run ended.
    ended = (
        f"{p.PLANT_TOUCHDOWN_PREFIX} {out.touchdown.outcome}"
        if out.touchdown is not None
        else f"{p.PLANT_END_PREFIX} timeout"
    )
    for message in [*encoder.frame_messages(out), statustext(ended)]:
        plant_ep.send(message)
    executive.take_frames()
    executive._linger()
    if out_dir is not None:
        truth.write(out_dir / "truth.csv")
        executive.write_outputs(out_dir, "in-process")
    return InProcessRun(plant, executive, truth, out.touchdown, frames)
