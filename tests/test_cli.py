"""booster.cli: exit codes, the `simulate` outputs and the `plant` console script's first line."""

from __future__ import annotations

import copy
import csv
import itertools
import json
import math
import selectors
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from booster.cli import EXIT_OK, EXIT_USAGE, main
from tests.conftest import REPO, mission_dict

TERMINAL = REPO / "missions" / "terminal_descent.yaml"
REQUIRED_COLUMNS = (
    "t_s",
    "pos_n_m",
    "pos_e_m",
    "pos_d_m",
    "alt_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "mass_kg",
    "x_cm_m",
    "pitch_deg",
    "alpha_deg",
    "mach",
    "air_density_kg_m3",
    "gravity_m_s2",
    "dynamic_pressure_pa",
    "thrust_n",
)
FSW_RATE_HZ = 100.0  # terminal_descent's fsw.rate_hz: one truth row per frame
FIRST_LINE_TIMEOUT_S = 30.0  # generous: the child imports numpy, scipy and pymavlink (and may compile kernels) first


# --- mission errors -----------------------------------------------------------------------------------------
def test_simulate_with_a_bad_mission_returns_2_and_names_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = copy.deepcopy(mission_dict("terminal_descent"))
    data["vehicle"]["engines"]["isp_s"] = -282.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "run"

    code = main(["simulate", str(bad), "--out", str(out)])

    assert code == EXIT_USAGE == 2
    err = capsys.readouterr().err
    assert "mission error" in err
    assert "vehicle.engines.isp_s" in err
    assert str(bad) in err
    assert "-282.0" in err
    assert not (out / "truth.csv").exists()  # refused before any physics ran


def test_simulate_with_a_missing_mission_returns_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere.yaml"
    assert main(["simulate", str(missing), "--out", str(tmp_path)]) == EXIT_USAGE
    assert str(missing) in capsys.readouterr().err


def test_malformed_set_returns_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", str(TERMINAL), "--out", str(tmp_path), "--set", "simulation.time_limit_s"])
    assert code == EXIT_USAGE
    assert "simulation.time_limit_s" in capsys.readouterr().err


# --- simulate -----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("simulate")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(REPO)  # the relative mission path resolves whatever directory pytest runs from
        code = main(["simulate", "missions/terminal_descent.yaml", "--out", str(out), "--duration", "2"])
    return code, out


def _rows(out: Path) -> tuple[list[str], list[dict[str, float]]]:
    with (out / "truth.csv").open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        header = list(reader.fieldnames or [])
        rows = [{k: float(v) for k, v in row.items()} for row in reader]
    return header, rows


def test_simulate_returns_0(simulated: tuple[int, Path]) -> None:
    code, _ = simulated
    assert code == EXIT_OK == 0


def test_truth_header_has_the_required_columns(simulated: tuple[int, Path]) -> None:
    header, _ = _rows(simulated[1])
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    assert not missing, f"truth.csv lacks {missing}"
    assert len(set(header)) == len(header), "duplicate column names"


def test_truth_has_one_row_per_fsw_frame(simulated: tuple[int, Path]) -> None:
    _, rows = _rows(simulated[1])
    expected = round(2.0 * FSW_RATE_HZ)
    assert abs(len(rows) - expected) <= 1, len(rows)  # "within one": the last frame may land on the limit
    times = [r["t_s"] for r in rows]
    steps = [b - a for a, b in itertools.pairwise(times)]
    # Times are printed with 10 significant digits, so consecutive frames differ by 0.01 s to ~1e-9 s.
    assert all(math.isclose(s, 1.0 / FSW_RATE_HZ, abs_tol=1e-8) for s in steps)
    assert math.isclose(times[-1], 2.0, abs_tol=1e-8)


def test_truth_values_are_consistent(simulated: tuple[int, Path]) -> None:
    _, rows = _rows(simulated[1])
    for row in rows:
        # 10 significant digits in the file: relative tolerance 1e-8 leaves room for two roundings.
        assert math.isclose(row["alt_m"], -row["pos_d_m"], rel_tol=1e-8)
        norm = math.sqrt(row["q_w"] ** 2 + row["q_x"] ** 2 + row["q_y"] ** 2 + row["q_z"] ** 2)
        assert math.isclose(norm, 1.0, abs_tol=1e-8)
        # No schedule in terminal_descent: the engines stay off, so no thrust and no propellant burnt.
        assert row["thrust_n"] == 0.0
        # q = rho V^2 / 2 with the relative airspeed; both factors printed to 10 digits, so 1e-7 relative.
        expected_q = 0.5 * row["air_density_kg_m3"] * row["airspeed_m_s"] ** 2
        assert math.isclose(row["dynamic_pressure_pa"], expected_q, rel_tol=1e-7)
        # g at 4-5 km with the mission's 9.80665 m/s^2 surface value: 9.80665 (R / (R + h))^2 is about 9.79.
        assert 9.78 < row["gravity_m_s2"] < 9.80665
        # US76 density between 5.1 km (0.72) and 4.3 km (0.80 kg/m^3).
        assert 0.72 < row["air_density_kg_m3"] < 0.80
        assert 0.0 < row["mach"] < 1.2
        assert 0.0 < row["dynamic_pressure_pa"] < 0.5 * 0.80 * 340.0**2
    first, last = rows[0], rows[-1]
    assert first["mass_kg"] == last["mass_kg"]
    # Falling at about 290 m/s for 2 s: between 500 and 640 m of altitude lost.
    assert 500.0 < first["alt_m"] - last["alt_m"] < 640.0


def test_touchdown_json_says_timeout(simulated: tuple[int, Path]) -> None:
    body = json.loads((simulated[1] / "touchdown.json").read_text(encoding="utf-8"))
    assert body["outcome"] == "timeout"
    assert body["mission"] == "terminal_descent"
    assert body["touchdown"] is None


# --- the plant console script ------------------------------------------------------------------------------
def _first_line(proc: subprocess.Popen[str], timeout_s: float) -> str:
    assert proc.stdout is not None
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if selector.select(timeout=max(0.0, deadline - time.monotonic())):
                return proc.stdout.readline()
            if proc.poll() is not None:
                break
    pytest.fail(f"no first line on stdout within {timeout_s} s (exit code {proc.poll()})")


def test_plant_prints_its_port_first(tmp_path: Path) -> None:
    stderr_path = tmp_path / "plant.stderr"
    with stderr_path.open("w", encoding="utf-8") as stderr:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "booster.cli",
                "plant",
                "missions/terminal_descent.yaml",
                "--port",
                "0",
                "--out",
                str(tmp_path / "plant"),
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
        try:
            line = _first_line(proc, FIRST_LINE_TIMEOUT_S)
            words = line.split()
            assert len(words) == 2 and words[0] == "port", (line, stderr_path.read_text())
            assert int(words[1]) > 0
            assert int(words[1]) <= 65535
            assert proc.poll() is None, "the plant should be waiting for a FSW"
            proc.terminate()
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
            if proc.stdout is not None:
                proc.stdout.close()


def test_plant_serves_the_socket_a_launcher_handed_it(tmp_path: Path) -> None:
    """`--socket-fd`: the plant names the inherited socket's port, and a datagram sent to that port before the
    plant started is the first contact it answers (the FSW starts beside the plant, not after it)."""
    from booster import protocol as p
    from booster.link import MavEndpoint, UdpTransport, bound_udp_socket

    with bound_udp_socket(p.LOCALHOST) as handed:
        port = handed.getsockname()[1]
        fsw = MavEndpoint(UdpTransport(p.LOCALHOST, 0, remote=(p.LOCALHOST, port)), p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
        fsw.send(fsw.mav.heartbeat_encode(p.MAV_TYPE_ROCKET, p.MAV_AUTOPILOT_GENERIC, 0, 0, 0))
        args = ["plant", "missions/terminal_descent.yaml", "--socket-fd", str(handed.fileno())]
        proc = subprocess.Popen(
            [sys.executable, "-m", "booster.cli", *args, "--out", str(tmp_path / "plant")],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            pass_fds=(handed.fileno(),),
        )
    try:
        assert _first_line(proc, FIRST_LINE_TIMEOUT_S).split() == ["port", str(port)]
        deadline = time.monotonic() + FIRST_LINE_TIMEOUT_S
        kinds: list[str] = []
        while "HIL_SENSOR" not in kinds and time.monotonic() < deadline:
            kinds += [m.get_type() for m in fsw.recv(0.5)]
        assert "HIL_SENSOR" in kinds, kinds  # its first frame, to the address of the early heartbeat
    finally:
        proc.kill()
        proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
        fsw.close()


@pytest.mark.parametrize("fd", ["0", "999"])
def test_plant_refuses_a_socket_fd_that_is_no_bound_udp_socket(fd: str, tmp_path: Path) -> None:
    """stdin (a file, not a socket) and a closed descriptor: exit 2, naming the option, before any port line."""
    result = subprocess.run(
        [sys.executable, "-m", "booster.cli", "plant", str(TERMINAL), "--socket-fd", fd, "--out", str(tmp_path)],
        cwd=REPO,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=60,
    )
    assert result.returncode == EXIT_USAGE, result.stderr
    assert f"booster plant: --socket-fd: file descriptor {fd} is not" in result.stderr
    assert "port" not in result.stdout
