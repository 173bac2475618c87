"""The executive's two phases: the control tasks, then the actuator answer, then the background tasks (the
guidance ahead, the impact prediction and the 10 Hz landing plan), whose results the next cycle reads."""

from __future__ import annotations

import csv
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from booster import protocol as p
from booster.link import MavEndpoint, MemoryTransport
from booster.mission import Mission
from fsw.executive import TELEMETRY_DEFER_MAX_FRAMES, Executive, ExecutiveTiming, Task
from fsw.params import ParamStore
from fsw.thesis_pitch import build_flight_software
from plant import dynamics as dx
from plant.actuators import ActuatorCommand
from plant.hil_codec import HilEncoder, statustext
from plant.simulation import Plant
from tests.conftest import make_mission

CONTROL = ["read_sensors", "estimate", "sequence", "guide", "control_allocate", "command"]


def _recorded(task: Task, events: list[str]) -> Task:
    def run() -> None:
        events.append(task.name)
        task.run()

    return replace(task, run=run)


@dataclass
class Rig:
    """A plant and an executive in one process over in-memory transports, the plant stepped by the test."""

    mission: Mission
    plant: Plant
    encoder: HilEncoder
    executive: Executive
    plant_ep: MavEndpoint
    gcs_side: MemoryTransport

    @classmethod
    def build(cls, mission: Mission) -> Rig:
        plant_side, fsw_side = MemoryTransport.pair()
        fsw_gcs, gcs_side = MemoryTransport.pair()
        executive = Executive(
            build_flight_software(mission, ParamStore(dict(mission.fsw.parameters))),
            MavEndpoint(fsw_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
            MavEndpoint(fsw_gcs, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
            pace_standby=False,
            timing=ExecutiveTiming(linger_s=0.0),
        )
        encoder = HilEncoder(mission.sensors.reference, mission.environment.earth_radius_m)
        plant_ep = MavEndpoint(plant_side, p.SYSID_PLANT, p.COMPID_PLANT)
        return cls(mission, Plant(mission, 1), encoder, executive, plant_ep, gcs_side)


def test_background_tasks_run_after_the_answer_and_at_their_divider() -> None:
    rig = Rig.build(make_mission("terminal_descent"))
    plant, encoder, executive, plant_ep = rig.plant, rig.encoder, rig.executive, rig.plant_ep
    events: list[str] = []
    executive.tasks = tuple(_recorded(task, events) for task in executive.tasks)
    send = executive.plant.send_bytes

    def answer(data: bytes) -> None:
        events.append("answer")
        send(data)

    executive.plant.send_bytes = answer  # type: ignore[method-assign]
    frames = []
    for _ in range(11):
        events.clear()
        for message in encoder.frame_messages(plant.observe()):
            plant_ep.send(message)
        executive.take_frames()
        frames.append(list(events))
        plant.advance(None)
    # The plan's divider is 10: it runs in cycles 0 and 10, the prediction, the guidance and the MPC's sample
    # ahead in every one (the MPC's task returns at once when there is no sample to solve).
    assert frames[0] == [*CONTROL, "answer", "guide_ahead", "control_ahead", "predict", "plan"]
    assert frames[1] == [*CONTROL, "answer", "guide_ahead", "control_ahead", "predict"]
    assert frames[10] == frames[0]
    stats = executive.stats
    assert stats.cycles == 11
    # The cycle's time is both phases; the answer's is the control phase's alone.
    assert all(a <= e for a, e in zip(stats.answer_s, stats.exec_s, strict=True))


def test_the_guidance_runs_once_a_cycle_before_the_control_only_when_the_mode_is_new() -> None:
    """`guide` (before the control) computes only in a cycle whose mode differs from the one the last output
    was made in; otherwise `guide_ahead` (after the answer) made it for this cycle. Either way, once a cycle."""
    mission = make_mission("terminal_descent")
    fsw = build_flight_software(mission, ParamStore(dict(mission.fsw.parameters)))
    calls: list[str] = []
    fsw.task_guide = lambda: calls.append(fsw.sequencer.mode.name)  # type: ignore[method-assign]
    fsw.task_guide_now()
    fsw.task_guide_ahead()
    assert calls == ["STANDBY"]  # the first cycle: no output yet, so before the control
    calls.clear()
    fsw._guided_mode = fsw.sequencer.mode  # as task_guide records it
    for _ in range(3):
        fsw.task_guide_now()
        fsw.task_guide_ahead()
    assert calls == ["STANDBY"] * 3  # ahead, once a cycle
    calls.clear()
    fsw.sequencer.enter(p.FlightMode.COAST, 1.0, "test")
    fsw.task_guide_now()
    assert calls == ["COAST"]  # the new mode's output before the control
    fsw.task_guide_ahead()
    assert calls == ["COAST"]  # and not twice


@pytest.mark.parametrize(("autostart_s", "paced"), [(0.0, True), (5.0, False)])
def test_the_pad_is_paced_to_the_wall_clock_only_while_an_operator_is_awaited(autostart_s: float, paced: bool) -> None:
    """Before separation a lockstep FSW answers no faster than the wall clock when it waits for a GCS (autostart
    0); an unattended run (SEQ_AUTOSTART_S, here later than these frames) has no one to wait for."""
    mission = make_mission("terminal_descent")
    plant = Plant(mission, 1)
    encoder = HilEncoder(mission.sensors.reference, mission.environment.earth_radius_m)
    plant_side, fsw_side = MemoryTransport.pair()
    _, fsw_gcs = MemoryTransport.pair()
    now = [0.0]
    slept: list[float] = []

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        now[0] += seconds

    params = ParamStore({**mission.fsw.parameters, "SEQ_AUTOSTART_S": autostart_s})
    executive = Executive(
        build_flight_software(mission, params),
        MavEndpoint(fsw_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        MavEndpoint(fsw_gcs, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        timing=ExecutiveTiming(linger_s=0.0),
        clock=lambda: now[0],
        sleep=sleep,
    )
    plant_ep = MavEndpoint(plant_side, p.SYSID_PLANT, p.COMPID_PLANT)
    frames = 20
    for _ in range(frames):
        for message in encoder.frame_messages(plant.observe()):
            plant_ep.send(message)
        plant.advance(None)
    plant_ep.send(statustext(f"{p.PLANT_END_PREFIX} timeout"))
    executive.run()
    assert executive.stats.cycles == frames
    assert not executive.fsw.separated
    if paced:
        # Every frame after the first waits out its period: 19 of 10 ms on the fake clock.
        assert sum(slept) == pytest.approx((frames - 1) * executive.fsw.frame_dt_s, rel=1e-9)
    else:
        assert slept == []


def _lockstep_run(queued: bool, frames: int = 40) -> tuple[list[tuple[int, tuple[float, ...]]], list[int]]:
    """The lockstep loop over in-memory transports: every frame queued at once (the plant's next frame always
    waiting), or each sent once the FSW has answered the last and gone idle. Returns the answers (time_usec,
    controls) and the ATTITUDE messages' time_boot_ms."""
    mission = make_mission("terminal_descent")
    plant = Plant(mission, 1)
    encoder = HilEncoder(mission.sensors.reference, mission.environment.earth_radius_m)
    plant_side, fsw_side = MemoryTransport.pair()
    fsw_gcs, gcs_side = MemoryTransport.pair()
    params = ParamStore({**mission.fsw.parameters, "SEQ_AUTOSTART_S": 5.0})  # unattended: not paced
    executive = Executive(
        build_flight_software(mission, params),
        MavEndpoint(fsw_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        MavEndpoint(fsw_gcs, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT),
        timing=ExecutiveTiming(linger_s=0.0),
    )
    plant_ep = MavEndpoint(plant_side, p.SYSID_PLANT, p.COMPID_PLANT)
    datagrams = []
    for _ in range(frames):
        datagrams.append([plant_ep.pack(m) for m in encoder.frame_messages(plant.observe())])
        plant.advance(None)
    end = plant_ep.pack(statustext(f"{p.PLANT_END_PREFIX} timeout"))
    idle = threading.Event()
    service = executive._transmit

    def serviced() -> None:
        service()
        idle.set()  # the loop services the link when it finds nothing waiting, or after an answer it owes

    executive._transmit = serviced  # type: ignore[method-assign]
    answers: list[tuple[int, tuple[float, ...]]] = []

    def answered(count: int) -> None:
        while len(answers) < count:
            for message in plant_ep.recv(5.0):
                if message.get_type() == "HIL_ACTUATOR_CONTROLS":
                    answers.append((message.time_usec, tuple(message.controls)))

    def paced_plant() -> None:
        for k, frame in enumerate(datagrams):
            for data in frame:
                plant_side.send(data)
            answered(k + 1)
            idle.clear()
            assert idle.wait(5.0)
        plant_side.send(end)

    if queued:
        for frame in datagrams:
            for data in frame:
                plant_side.send(data)
        plant_side.send(end)
        executive.run()
        answered(frames)
    else:
        player = threading.Thread(target=paced_plant)
        player.start()
        executive.run()
        player.join(10.0)
    gcs = MavEndpoint(gcs_side, p.SYSID_GCS, p.COMPID_GCS)
    attitude = []
    while (data := gcs_side.recv(0.0)) is not None:
        attitude += [m.time_boot_ms for m in gcs.parse(data) if m.get_type() == "ATTITUDE"]
    return answers, attitude


def test_in_lockstep_the_ground_link_waits_while_the_next_frame_is_already_here() -> None:
    """The link is serviced while the plant steps: with the next frame waiting it waits too, at most
    TELEMETRY_DEFER_MAX_FRAMES frames, and the flight's answers are the same either way."""
    paced_answers, paced = _lockstep_run(queued=False)
    queued_answers, queued = _lockstep_run(queued=True)
    assert queued_answers == paced_answers
    assert len(paced_answers) == 40
    # Idle after every answer, the 10 Hz streams go out in their slot: frame 3 of every ten.
    assert paced == [30, 130, 230, 330]
    # Never idle, each goes out late, by no more than the deferral allows, and none is lost or doubled.
    late_ms = [q - s for q, s in zip(queued, paced, strict=True)]
    assert any(late > 0 for late in late_ms), late_ms
    assert all(0 <= late <= 10 * TELEMETRY_DEFER_MAX_FRAMES for late in late_ms), late_ms


def test_each_frames_truth_packet_is_kept_as_it_came_and_joined_to_its_row_in_the_nav_log(tmp_path: Path) -> None:
    """Sent as the HIL server sends a frame (the sensors in one datagram, the truth alone in the next), the
    truth is kept undecoded and decoded when nav.csv is written: each row gets its own frame's truth, to the
    wire's precision (1e-7 deg of latitude and longitude is about a centimetre; altitude in millimetres)."""
    rig = Rig.build(make_mission("terminal_descent", fsw__parameters={"SEQ_AUTOSTART_S": 0.5}))
    plant, encoder, executive, plant_ep = rig.plant, rig.encoder, rig.executive, rig.plant_ep
    truths = {}
    for _ in range(150):
        out = plant.observe()
        plant_ep.send_bytes(b"".join(plant_ep.pack(m) for m in encoder.sensor_messages(out)))
        plant_ep.send(encoder.hil_state_quaternion(out.truth))
        truths[out.truth.time_usec] = out.truth.state
        executive.take_frames()
        command = None
        while answers := plant_ep.recv(0.0):  # taken as the HIL server takes them: the stage moves
            for message in answers:
                if message.get_type() == "HIL_ACTUATOR_CONTROLS":
                    controls = p.validate_controls(list(message.controls), ideal_wrench=plant.ideal_wrench)
                    command = ActuatorCommand.from_controls(controls, plant.scaling, plant.ideal_wrench)
        plant.advance(command)
    moved = [state[dx.POS_D] for state in truths.values()]
    assert max(moved) - min(moved) > 10.0  # falling: a row joined to another frame's truth would be metres off
    assert executive.plant.counters.malformed_datagrams == 0
    executive.nav_log.write(tmp_path / "nav.csv")
    with (tmp_path / "nav.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert 50 < len(rows) < 150  # the rows from separation on (about 1 s of GPS fixes first)
    for row in rows:
        state = truths[int(row["time_usec"])]
        for column, index in (("truth_n_m", dx.POS_N), ("truth_e_m", dx.POS_E), ("truth_d_m", dx.POS_D)):
            assert abs(float(row[column]) - state[index]) < 0.02, column
        for column, index in (("truth_qw", dx.Q_W), ("truth_qx", dx.Q_X), ("truth_qy", dx.Q_Y), ("truth_qz", dx.Q_Z)):
            assert abs(float(row[column]) - state[index]) < 1e-6, column


def test_the_telemetry_goes_out_in_its_slots_off_the_frame_of_the_gps_update_and_the_landing_plan() -> None:
    """The 10 Hz streams in frame 3 of every ten, the 5 Hz bulk (named values, global position) in frame 6 of
    every twenty; frame 0 carries the GPS update and the landing plan."""
    rig = Rig.build(make_mission("terminal_descent"))
    plant, encoder, executive, plant_ep, gcs_side = rig.plant, rig.encoder, rig.executive, rig.plant_ep, rig.gcs_side
    gcs = MavEndpoint(gcs_side, p.SYSID_GCS, p.COMPID_GCS)
    frames_of: dict[str, list[int]] = {}
    for frame in range(45):
        for message in encoder.frame_messages(plant.observe()):
            plant_ep.send(message)
        executive.take_frames()
        while (data := gcs_side.recv(0.0)) is not None:
            for message in gcs.parse(data):
                frames_of.setdefault(message.get_type(), []).append(frame)
        plant.advance(None)
    for name in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ACTUATOR_OUTPUT_STATUS"):
        assert frames_of[name] == [3, 13, 23, 33, 43], name
    assert frames_of["HEARTBEAT"] == [3]
    assert frames_of["GLOBAL_POSITION_INT"] == [6, 26]
    assert sorted(set(frames_of["NAMED_VALUE_FLOAT"])) == [6, 26]


class _InterruptedCovariance:
    """Stands for the covariance while a Ctrl-C arrives: reading its diagonal raises KeyboardInterrupt."""

    def diagonal(self) -> None:
        raise KeyboardInterrupt


def test_a_ctrl_c_while_a_nav_log_row_is_made_leaves_only_whole_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """nav.csv is written on the way out of a Ctrl-C, which may have come in the middle of a cycle's row: a
    row added in parts was left short, and the file's last row then lacked columns."""
    rig = Rig.build(make_mission("terminal_descent"))
    fsw, log = rig.executive.fsw, rig.executive.nav_log
    log.append(fsw, 10_000, 2e-4)
    covariance = fsw.ekf.P
    monkeypatch.setattr(fsw.ekf, "P", _InterruptedCovariance())
    with pytest.raises(KeyboardInterrupt):
        log.append(fsw, 20_000, 2e-4)
    monkeypatch.setattr(fsw.ekf, "P", covariance)
    log.append(fsw, 30_000, 2e-4)
    log.write(tmp_path / "nav.csv")
    with (tmp_path / "nav.csv").open(newline="") as handle:
        header, *rows = list(csv.reader(handle))
    assert [int(row[0]) for row in rows] == [10_000, 30_000]
    assert all(len(row) == len(header) for row in rows)
    assert rows[1][header.index("exec_ms")] == "0.2"
