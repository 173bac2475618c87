"""`booster fly` end to end: three processes over loopback UDP, and what the run directory holds afterwards.

The FSW does not land inside every limit yet (issue 3), so these tests assert that the report agrees with the
plant's truth and with DESIGN.md's contract, not that the stage landed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import yaml
from pymavlink import mavutil
from rerun.chunk import RrdReader

from booster import protocol as p
from booster.frames import tilt_rad
from tests.conftest import REPO, make_mission, mission_dict

TERMINAL = REPO / "missions" / "terminal_descent.yaml"
F9 = REPO / "missions" / "f9_downrange.yaml"
FLY_TIMEOUT_S = 300.0

# DESIGN.md's report.json contract, section by section.
REPORT_FIELDS = {
    None: {"mission", "seed", "controller", "outcome", "outcome_reason", "wall_time_s", "realtime_factor"},
    "touchdown": {
        "time_s",
        "vertical_speed_m_s",
        "horizontal_speed_m_s",
        "tilt_deg",
        "angular_rate_deg_s",
        "miss_distance_m",
        "propellant_remaining_kg",
    },
    "flight": {"duration_s", "max_dynamic_pressure_pa", "max_mach", "max_axial_load_g", "modes"},
    "tracking": {"pitch_error_mean_deg", "pitch_error_max_deg", "estimator_position_error_max_m"},
    "loop": {"rate_hz", "cycles", "deadline_misses", "exec_time_p50_ms", "exec_time_p99_ms", "jitter_p99_ms"},
    "solver": {"mpc_solve_p50_ms", "mpc_solve_p99_ms", "alloc_solve_p50_ms", "alloc_solve_p99_ms"},
    "link": {"hil_frames", "hil_resends", "gcs_messages", "tlog_messages"},
}
# DESIGN.md's ground link, and the protocols the ground station speaks.
TLOG_TYPES = {
    "HEARTBEAT",
    "SYS_STATUS",
    "ATTITUDE",
    "ATTITUDE_QUATERNION",
    "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT",
    "VFR_HUD",
    "EXTENDED_SYS_STATE",
    "ESTIMATOR_STATUS",
    "ACTUATOR_OUTPUT_STATUS",
    "NAMED_VALUE_FLOAT",
    "STATUSTEXT",
    "CURRENT_MODE",
    "COMMAND_LONG",
    "COMMAND_ACK",
    "PARAM_REQUEST_LIST",
    "PARAM_VALUE",
    "PARAM_SET",
    "MISSION_COUNT",
    "MISSION_REQUEST_INT",
    "MISSION_ITEM_INT",
    "MISSION_ACK",
}
OUTCOMES = {"landed", "crashed", "tipped", "timeout", "aborted", "error"}
RUN_FILES = ("report.json", "flight.tlog", "telemetry.rrd", "gcs.log", "plant.log", "fsw.log")


def booster(*args: str) -> list[str]:
    return [sys.executable, "-m", "booster.cli", *args]


def fly(out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        booster("fly", *args, "--out", str(out)), capture_output=True, text=True, timeout=FLY_TIMEOUT_S, cwd=REPO
    )


def report_of(out: Path) -> dict[str, Any]:
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return report


def assert_contract(report: dict[str, Any]) -> None:
    for section, names in REPORT_FIELDS.items():
        body = report if section is None else report[section]
        assert names <= set(body), f"{section}: missing {names - set(body)}"
    assert report["outcome"] in OUTCOMES


def truth_rows(out: Path) -> list[dict[str, str]]:
    with (out / "truth.csv").open() as handle:
        return list(csv.DictReader(handle))


def assert_touchdown_agrees_with_truth(out: Path, mission_name: str) -> dict[str, Any]:
    """The report's touchdown figures against the last row of truth.csv (the instant of touchdown). truth.csv
    keeps 10 significant digits: 1e-6 relative is far above its rounding and far below any physical change."""
    report = report_of(out)
    td = report["touchdown"]
    last = {k: float(v) for k, v in truth_rows(out)[-1].items()}
    mission = make_mission(mission_name)
    q = (last["q_w"], last["q_x"], last["q_y"], last["q_z"])
    expected = {
        "time_s": last["t_s"],
        "vertical_speed_m_s": last["vel_d_m_s"],
        "horizontal_speed_m_s": math.hypot(last["vel_n_m_s"], last["vel_e_m_s"]),
        "miss_distance_m": math.hypot(last["pos_n_m"], last["pos_e_m"]),
        "propellant_remaining_kg": last["mass_kg"] - mission.vehicle.dry_mass_kg,
        "angular_rate_deg_s": math.degrees(math.sqrt(sum(last[f"{a}_rad_s"] ** 2 for a in "pqr"))),
    }
    for name, value in expected.items():
        assert td[name] == pytest.approx(value, rel=1e-6, abs=1e-6), name
    # acos near 0 deg amplifies the rounding of the quaternion's digits: 1e-3 deg is still far below a limit.
    assert td["tilt_deg"] == pytest.approx(math.degrees(tilt_rad(q)), abs=1e-3)
    limits = mission.touchdown_limits
    within = (
        td["vertical_speed_m_s"] <= limits.max_vertical_speed_m_s
        and td["horizontal_speed_m_s"] <= limits.max_horizontal_speed_m_s
        and td["tilt_deg"] <= limits.max_tilt_deg
        and td["angular_rate_deg_s"] <= limits.max_angular_rate_deg_s
        and td["miss_distance_m"] <= mission.target.deck_radius_m
    )
    if report["outcome"] == "landed":
        assert within, td
    if not within:
        assert report["outcome"] in ("crashed", "tipped")
    # The flight maxima come from the same truth.
    q_max = max(float(r["dynamic_pressure_pa"]) for r in truth_rows(out))
    assert report["flight"]["max_dynamic_pressure_pa"] == pytest.approx(q_max, rel=1e-9)
    return report


def tlog_messages(path: Path) -> list[Any]:
    log = mavutil.mavlink_connection(str(path), dialect="development")
    messages = []
    while True:
        message = log.recv_match()
        if message is None:
            return messages
        messages.append(message)


def rrd_series(path: Path, entity: str) -> dict[float, float]:
    """{vehicle time s: value} of one scalar series, read back with rerun's own reader."""
    out: dict[float, float] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        times_ns = batch.column("vehicle_time").cast(pa.int64()).to_pylist()
        values = batch.column("Scalars:scalars").to_pylist()
        for t_ns, v in zip(times_ns, values, strict=True):
            out[round(t_ns * 1e-9, 6)] = v[0]
    return out


def rrd_entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(path).stream().to_chunks()}


# --- whole flights ----------------------------------------------------------------------------------------
def test_fly_terminal_descent(tmp_path: Path) -> None:
    out = tmp_path / "run"
    # A mission parameter (at its default value) exercises PARAM_SET and its echo without changing the flight.
    result = fly(out, str(TERMINAL), "--seed", "2", "--set", "fsw.parameters.ATT_KP=1.2")
    report = report_of(out)
    assert result.returncode == (0 if report["outcome"] == "landed" else 1), result.stderr
    assert str(out) in result.stdout  # where the run directory is
    for name in (*RUN_FILES, "truth.csv", "touchdown.json", "nav.csv", "fsw.json"):
        assert (out / name).exists(), name
    assert_contract(report)
    assert report["seed"] == 2 and report["controller"] == "pid"
    verdict = json.loads((out / "touchdown.json").read_text())
    assert report["outcome"] == verdict["outcome"]
    assert_touchdown_agrees_with_truth(out, "terminal_descent")
    modes = [m["mode"] for m in report["flight"]["modes"]]
    assert modes[:2] == ["STANDBY", "COAST"] and modes[-1] == "SAFED" and "LANDING_BURN" in modes
    # Mode times from telemetry against the FSW's own record: telemetry is stamped at 10 Hz, so 0.1 s plus a
    # cycle; both measured from separation.
    fsw = json.loads((out / "fsw.json").read_text())
    separation = fsw["separation_t_s"]
    for ours, theirs in zip(report["flight"]["modes"][1:], fsw["modes"][1:], strict=True):
        assert ours["mode"] == theirs["mode"]
        assert ours["t_start_s"] == pytest.approx(theirs["t_start_s"] - separation, abs=0.11)
    assert report["tracking"]["estimator_position_error_max_m"] is not None
    assert report["negative_answers"] == []

    # The tlog: pymavlink reads it, it holds every message type of the contract, and nothing was dropped.
    messages = tlog_messages(out / "flight.tlog")
    kinds = Counter(m.get_type() for m in messages)
    assert set(kinds) >= TLOG_TYPES, TLOG_TYPES - set(kinds)
    assert len(messages) == report["link"]["tlog_messages"]
    assert report["link"]["gcs_messages"] == report["link"]["fsw_messages_sent"] == fsw["gcs"]["messages_sent"]
    assert sum(kinds.values()) == report["link"]["gcs_messages"] + report["link"]["gcs_messages_sent"]
    stamps = [m._timestamp for m in messages]
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] < report["wall_time_s"]
    # pymavlink's own command-line reader too, as the README tells users to run it.
    dump = subprocess.run(
        [sys.executable, str(Path(sys.executable).parent / "mavlogdump.py"), "--dialect", "development", "--types",
         "STATUSTEXT,COMMAND_ACK", str(out / "flight.tlog")], capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    assert "LANDING_BURN: " in dump.stdout and dump.stdout.count("COMMAND_ACK {command : ") == kinds["COMMAND_ACK"]
    names = {m.name for m in messages if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert names == set(p.NAMED_VALUES)  # the FSW streams exactly the names the protocol declares

    # The recording: rerun's reader gives back the altitude series the tlog carried, sample for sample.
    rrd = out / "telemetry.rrd"
    altitude = rrd_series(rrd, "/series/altitude/estimated_m")
    from_tlog = {round(m.time_boot_ms * 1e-3, 6): -m.z for m in messages if m.get_type() == "LOCAL_POSITION_NED"}
    assert altitude.keys() == from_tlog.keys()
    np.testing.assert_allclose([altitude[t] for t in from_tlog], list(from_tlog.values()), rtol=1e-6)
    true_alt = rrd_series(rrd, "/series/altitude/true_m")
    assert len(true_alt) == len(truth_rows(out))
    entities = rrd_entities(rrd)
    wanted = {"/world/booster", "/world/booster/body", "/world/trajectory/estimated", "/world/trajectory/true",
              "/world/target", "/log/modes", "/log/statustext", "/series/pitch/setpoint_deg", "/series/mach/estimated",
              "/series/loop/exec_ms", "/series/estimator/innovation_gps", "/series/cold_gas/1_z"}  # fmt: skip
    assert wanted <= entities, wanted - entities
    assert len(RrdReader(rrd).blueprints()) == 1
    # The landing burn's sideways budget is in the recording: the wind estimate blows where the mission's
    # westerlies do (towards the east, 4-8 m/s below 2 km, gusts low-passed), and the burn leans, within the
    # 15 deg limit of a thrust-to-weight under 4 (39 m/s^2 on the dry stage).
    wind_e = rrd_series(rrd, "/series/wind/estimate_east_m_s")
    wind_n = rrd_series(rrd, "/series/wind/estimate_north_m_s")
    last = max(wind_e)  # the newest sample
    assert 1.0 < wind_e[last] < 20.0 and abs(wind_n[last]) < 0.75 * wind_e[last]
    lean = [math.hypot(n, e) for n, e in zip(
        rrd_series(rrd, "/series/sideways/lean_north_m_s2").values(),
        rrd_series(rrd, "/series/sideways/lean_east_m_s2").values(), strict=True)]  # fmt: skip
    assert 0.05 < max(lean) < math.tan(math.radians(15.0)) * 39.0


def test_fly_f9_downrange(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = fly(out, str(F9))
    report = report_of(out)
    assert result.returncode == (0 if report["outcome"] == "landed" else 1), result.stderr
    assert_contract(report)
    assert report["outcome"] in ("landed", "crashed", "tipped"), report["outcome_reason"]
    assert_touchdown_agrees_with_truth(out, "f9_downrange")
    modes = [m["mode"] for m in report["flight"]["modes"]]
    assert modes[:4] == ["STANDBY", "COAST", "FLIP", "ENTRY_BURN"], modes
    assert report["flight"]["max_mach"] > 3.0  # an entry from hypersonic speed, not a short hop
    assert report["link"]["gcs_messages"] == report["link"]["fsw_messages_sent"]


def test_two_flights_at_once_the_controller_flag_and_real_time(tmp_path: Path) -> None:
    """Free ports for everything: two short flights side by side, each in its own run directory, one lockstep,
    one in real time at 4x."""
    short = ("--set", "simulation.time_limit_s=3", "--no-rerun")
    runs = [
        subprocess.Popen(booster("fly", str(TERMINAL), *short, *extra, "--out", str(tmp_path / name)), cwd=REPO,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for name, extra in (("a", ()), ("b", ("--controller", "pid", "--realtime", "--speed", "4")))
    ]  # fmt: skip
    codes = [run.wait(FLY_TIMEOUT_S) for run in runs]
    assert codes == [1, 1]
    for name, controller in (("a", "pid"), ("b", "pid")):
        report = report_of(tmp_path / name)
        assert report["outcome"] == "timeout", report["outcome_reason"]
        assert report["controller"] == controller
        assert report["flight"]["duration_s"] == pytest.approx(3.0, abs=0.011)  # to the frame
        assert not (tmp_path / name / "telemetry.rrd").exists()  # --no-rerun
    # Paced by the plant's wall clock: the speed factor, within the pacing's start and end (a frame or two).
    assert report_of(tmp_path / "b")["realtime_factor"] == pytest.approx(4.0, rel=0.1)


# --- bad input ----------------------------------------------------------------------------------------------
def test_a_bad_mission_file_exits_2_and_names_the_key(tmp_path: Path) -> None:
    data = mission_dict("terminal_descent")
    data["vehicle"]["engines"]["isp_s"] = -1.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    result = fly(out, str(bad))
    assert result.returncode == 2
    assert "vehicle.engines.isp_s" in result.stderr
    report = report_of(out)
    assert report["outcome"] == "error" and "vehicle.engines.isp_s" in report["outcome_reason"]
    assert (out / "gcs.log").exists()


def test_a_mission_the_flight_software_refuses_at_start_up_exits_2(tmp_path: Path) -> None:
    """A parameter the FSW's table refuses (the schema does not know the table): the FSW exits before it
    runs, naming the key and the range, and the run still writes everything."""
    out = tmp_path / "run"
    result = fly(
        out,
        str(REPO / "missions" / "terminal_descent.yaml"),
        "--set",
        "fsw.parameters.GDN_MAX_TILT=99",
        "--wait",
        "60",
        "--no-rerun",
    )
    assert result.returncode == 2, result.stderr
    report = report_of(out)
    assert report["outcome"] == "error"
    reason = report["outcome_reason"]
    assert "refused at start-up" in reason and "fsw.parameters: GDN_MAX_TILT = 99.0 outside [0.0, 30.0]" in reason
    assert "Traceback" not in reason and "raise " not in reason
    assert "GDN_MAX_TILT" in result.stderr
    for name in ("report.json", "flight.tlog", "gcs.log", "plant.log", "fsw.log"):
        assert (out / name).exists(), name


def test_controller_mpc_flies_the_attitude_mpc(tmp_path: Path) -> None:
    """`--controller mpc` switches the stack: the FSW reports the MPC flew (solves every 20 ms after the
    flip, fallbacks rare), the report carries its solve times, and the stage comes down under control."""
    out = tmp_path / "run"
    result = fly(out, str(TERMINAL), "--controller", "mpc", "--seed", "1", "--wait", "60", "--no-rerun")
    report = report_of(out)
    assert result.returncode == (0 if report["outcome"] == "landed" else 1), result.stderr
    assert report["controller"] == "mpc"
    mpc = json.loads((out / "fsw.json").read_text())["attitude_mpc"]
    assert mpc["controller"] == "mpc"
    assert mpc["solves"] > 1000  # about 35 s of descent at 50 Hz
    assert mpc["fallbacks"] <= 0.01 * mpc["solves"]
    assert report["solver"]["mpc_solve_p99_ms"] == mpc["solve_p99_ms"] > 0.0
    assert report["touchdown"]["vertical_speed_m_s"] < 3.0


def test_no_vehicle_is_a_clear_error_with_a_complete_run_directory(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = subprocess.run(
        booster("gcs", str(TERMINAL), "--port", "0", "--wait", "1", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert result.returncode == 1
    assert "no vehicle" in result.stderr and "within 1 s" in result.stderr
    report = report_of(out)
    assert_contract(report)
    assert report["outcome"] == "error" and report["link"]["gcs_messages"] == 0
    assert (out / "flight.tlog").exists() and (out / "telemetry.rrd").exists()


def _started_fly(out: Path) -> tuple[subprocess.Popen[str], dict[str, int]]:
    """`booster fly` on the long mission, once the ground station has started it; the children's pids."""
    process = subprocess.Popen(
        booster("fly", str(F9), "--out", str(out)), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        log = (out / "gcs.log").read_text() if (out / "gcs.log").exists() else ""
        if "mission started" in log:
            pids = {name: int(pid) for name, pid in re.findall(r"(plant|fsw) pid (\d+)", log)}
            time.sleep(1.0)  # into the flight
            return process, pids
        time.sleep(0.1)
    process.kill()
    raise AssertionError("the flight never started")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_dying_flight_software_ends_the_run_with_the_reason(tmp_path: Path) -> None:
    out = tmp_path / "run"
    process, pids = _started_fly(out)
    os.kill(pids["fsw"], signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1
    report = report_of(out)
    assert report["outcome"] == "error"
    assert "flight software process died (exit code -9)" in report["outcome_reason"]
    assert "flight software process died" in stderr
    assert not _alive(pids["plant"])  # stopped, not left behind
    for name in (*RUN_FILES, "truth.csv", "touchdown.json"):  # the plant, stopped by SIGINT, wrote its truth
        assert (out / name).exists(), name
    assert_contract(report)


def test_ctrl_c_stops_every_process_and_writes_the_report(tmp_path: Path) -> None:
    out = tmp_path / "run"
    process, pids = _started_fly(out)
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=120)
    assert process.returncode == 1
    report = report_of(out)
    assert report["outcome"] == "aborted" and "interrupted" in report["outcome_reason"]
    assert not any(_alive(pid) for pid in pids.values())
    for name in (*RUN_FILES, "truth.csv", "nav.csv", "fsw.json"):
        assert (out / name).exists(), name
    assert report["loop"]["cycles"] > 0  # the FSW wrote its summary on the way out
