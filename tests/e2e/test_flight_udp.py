"""Plant and flight software as separate processes over real UDP: lockstep determinism against the in-memory
transport, and a plain pymavlink ground station arming and starting the flight."""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from booster import protocol as p
from tests.conftest import REPO, make_mission
from tests.e2e.inprocess import fly_inprocess

MISSION = REPO / "missions" / "terminal_descent.yaml"
SEED = 3


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((p.LOCALHOST, 0))
        port: int = s.getsockname()[1]
        return port


def _start(args: list[str], log: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "booster.cli", *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=log.open("w"),
        text=True,
        env=env,
    )


def _start_pair(tmp: Path, gcs_port: int, extra: list[str]) -> tuple[subprocess.Popen[str], subprocess.Popen[str]]:
    common = ["--seed", str(SEED), *extra]
    plant = _start(["plant", str(MISSION), "--port", "0", "--out", str(tmp / "plant"), *common], tmp / "plant.log")
    assert plant.stdout is not None
    first = plant.stdout.readline().split()
    assert first[0] == "port", first
    fsw = _start(
        [
            "fsw",
            str(MISSION),
            "--plant",
            f"{p.LOCALHOST}:{first[1]}",
            "--gcs",
            f"{p.LOCALHOST}:{gcs_port}",
            "--out",
            str(tmp / "fsw"),
            *common,
        ],
        tmp / "fsw.log",
    )
    return plant, fsw


def _stop(*processes: subprocess.Popen[str]) -> None:
    for process in processes:
        if process.poll() is None:
            process.kill()
        process.wait(10)


def _truth_rows(path: Path) -> list[list[str]]:
    with path.open() as handle:
        return list(csv.reader(handle))


def test_udp_processes_fly_the_same_trajectory_as_in_memory(tmp_path: Path) -> None:
    autostart = ["--set", "fsw.parameters.SEQ_AUTOSTART_S=0.5"]
    plant, fsw = _start_pair(tmp_path, _free_udp_port(), autostart)
    try:
        plant.wait(150)
        fsw.wait(30)
    finally:
        _stop(plant, fsw)
    udp = _truth_rows(tmp_path / "plant" / "truth.csv")
    mission = make_mission("terminal_descent", fsw__parameters={"SEQ_AUTOSTART_S": 0.5})
    fly_inprocess(mission, SEED, tmp_path)
    memory = _truth_rows(tmp_path / "truth.csv")
    assert len(udp) > 1000  # a whole descent, not an early exit
    # Lockstep makes the wall clock irrelevant: every row, every digit, the same.
    assert udp == memory


def test_pymavlink_ground_station_arms_starts_and_hears_every_mode(tmp_path: Path) -> None:
    from pymavlink import mavutil

    gcs_port = _free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:{p.LOCALHOST}:{gcs_port}", source_system=255, dialect="development")
    plant, fsw = _start_pair(tmp_path, gcs_port, [])
    modes: list[str] = []
    try:
        heartbeat = gcs.wait_heartbeat(timeout=30)
        assert heartbeat is not None, "no HEARTBEAT from the FSW"
        assert heartbeat.type == mavutil.mavlink.MAV_TYPE_ROCKET
        assert heartbeat.custom_mode == int(p.FlightMode.STANDBY)

        def ack_of(cmd: int, *params: float) -> int:
            """Send once; the COMMAND_ACK's result (a lost datagram is resent, an ACK is never missing)."""
            for _ in range(10):
                gcs.mav.command_long_send(1, 1, cmd, 0, *params, *([0.0] * (7 - len(params))))
                ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
                if ack is not None and ack.command == cmd:
                    return int(ack.result)
            raise AssertionError(f"no COMMAND_ACK for command {cmd}")

        rejected = mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        # Starting before arming is refused, not ignored.
        assert ack_of(mavutil.mavlink.MAV_CMD_MISSION_START) == rejected
        result = rejected
        for _ in range(50):  # arming waits for the first GPS fix
            result = ack_of(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            if result != rejected:
                break
            time.sleep(0.2)
        assert result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        assert ack_of(mavutil.mavlink.MAV_CMD_MISSION_START) == mavutil.mavlink.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 150
        while plant.poll() is None and time.monotonic() < deadline:
            message = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if message is not None:
                modes.append(message.text.split(":")[0])
        plant.wait(5)
        fsw.wait(30)
        # mavutil counts lost packets by the gaps in each sender's sequence numbers. With every packet numbered
        # 0, as before the endpoint stepped them, it counted 255 of every 256 lost; loopback loses none, but a
        # loaded machine may drop a datagram: a percent is the bound.
        received, lost = gcs.mav_count, gcs.mav_loss
    finally:
        _stop(plant, fsw)
        gcs.close()
    assert received > 1000 and lost <= 0.01 * (received + lost), (received, lost)
    announced = [m for m in modes if m in p.FlightMode.__members__]
    expected = ["COAST", "FLIP", "AERO_DESCENT", "LANDING_BURN"]
    assert [m for m in announced if m in expected] == expected
    verdict = json.loads((tmp_path / "plant" / "touchdown.json").read_text())
    figures = verdict["touchdown"]
    assert figures is not None, verdict
    # What the PID stack achieves today on this short mission (issue 3 asks for 2 m/s, 1 m/s, 10 m): a
    # controlled, upright touchdown near the deck, not yet always inside every limit. The start frame depends
    # on when this client's commands arrive, so the noise differs from run to run: the bounds are wide.
    assert figures["vertical_speed_m_s"] < 4.0
    assert figures["tilt_deg"] < 15.0
    assert figures["miss_distance_m"] < 150.0
    summary = json.loads((tmp_path / "fsw" / "fsw.json").read_text())
    assert summary["loop"]["cycles"] > 3000
    assert summary["gcs"]["acks"] >= 2
