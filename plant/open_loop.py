"""`booster simulate`: the plant's physics with the mission's open-loop actuator schedule, no sockets."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from booster.mission import Mission
from booster.protocol import N_CHANNELS, Channel, validate_controls
from plant.actuators import ActuatorCommand
from plant.simulation import Plant
from plant.touchdown import Touchdown
from plant.truth_log import TruthLog, write_touchdown


def scheduled_controls(mission: Mission, t_s: float) -> list[float]:
    """The normalised controls in force at mission time t_s: every step up to t_s applied in order.

    Separation is commanded from the start (there is no FSW to release the stage).
    """
    controls = [0.0] * N_CHANNELS
    controls[Channel.SEPARATION] = 1.0
    for step in mission.open_loop.schedule:
        if step.t_s > t_s + 1e-12:
            break
        for name, value in step.controls.items():
            controls[Channel[name]] = value
    return controls


@dataclass(frozen=True, slots=True)
class OpenLoopResult:
    outcome: str
    reason: str
    touchdown: Touchdown | None
    duration_s: float
    frames: int


def run_open_loop(mission: Mission, seed: int, out_dir: Path, duration_s: float | None = None) -> OpenLoopResult:
    plant = Plant(mission, seed)
    log = TruthLog()
    limit_s = min(duration_s, mission.simulation.time_limit_s) if duration_s else mission.simulation.time_limit_s
    ideal = plant.ideal_wrench
    schedule_times = sorted({s.t_s for s in mission.open_loop.schedule})
    command: ActuatorCommand | None = None
    command_from_s = -1.0
    outcome, reason = "timeout", f"no touchdown within {limit_s:g} s"
    try:
        while True:
            t = plant.mission_time_s
            # Rebuild the command only when the schedule moves on: it is constant in between.
            due = max((s for s in schedule_times if s <= t + 1e-12), default=0.0)
            if command is None or due != command_from_s:
                controls = validate_controls(scheduled_controls(mission, t), ideal_wrench=ideal)
                command = ActuatorCommand.from_controls(controls, plant.scaling, ideal)
                command_from_s = due
            frame = plant.step_frame(command)
            log.append(frame.truth)
            if frame.touchdown is not None:
                outcome, reason = frame.touchdown.outcome, frame.touchdown.outcome_reason
                break
            if frame.timed_out or plant.mission_time_s >= limit_s - 1e-9:
                break
    except Exception as error:  # the run still leaves its truth and a verdict behind
        outcome, reason = "error", f"{type(error).__name__}: {error}"
        raise
    finally:
        log.write(out_dir / "truth.csv")
        write_touchdown(out_dir / "touchdown.json", plant.finished, outcome, reason, mission.name, seed)
    return OpenLoopResult(outcome, reason, plant.finished, plant.mission_time_s, plant.frames)
