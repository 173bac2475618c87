"""`booster gcs` against a vehicle over loopback UDP that refuses: the refusal in words, exit code 1, and a
complete run directory. The vehicle is the FSW's real ground link with a fake application behind it."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from booster import protocol as p
from booster.cli import main
from booster.link import MavEndpoint, UdpTransport, mavlink
from fsw.ground_link import CommandResult, GroundLink
from fsw.params import ParamStore
from tests.conftest import REPO
from tests.fsw.test_ground_link import FakeCommands, snapshot

TERMINAL = REPO / "missions" / "terminal_descent.yaml"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((p.LOCALHOST, 0))
        port: int = s.getsockname()[1]
        return port


@contextmanager
def udp_vehicle(gcs_port: int, commands: FakeCommands) -> Iterator[GroundLink]:
    endpoint = MavEndpoint(UdpTransport(p.LOCALHOST, 0, remote=(p.LOCALHOST, gcs_port)), 1, 1)
    link = GroundLink(endpoint, ParamStore(), commands)
    stop = threading.Event()

    def run() -> None:
        start = time.monotonic()
        while not stop.is_set():
            link.service(time.monotonic() - start, snapshot())
            time.sleep(0.005)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield link
    finally:
        stop.set()
        thread.join(2.0)
        endpoint.close()


@pytest.mark.parametrize(
    ("refuse", "words"),
    [
        ("arm", "COMPONENT_ARM_DISARM DENIED: ARM_DISARM DENIED: cannot arm in ABORT"),
        ("mission", "mission rejected (DENIED): mission refused (DENIED): beyond divert capability"),
    ],
)
def test_a_refusing_vehicle_ends_the_run_with_the_refusal_in_words(
    tmp_path: Path, refuse: str, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    commands = FakeCommands()
    if refuse == "arm":
        commands.results["arm"] = CommandResult(mavlink.MAV_RESULT_DENIED, "cannot arm in ABORT")
    else:
        commands.target_result = (False, "beyond divert capability")
    port = _free_udp_port()
    out = tmp_path / "run"
    with udp_vehicle(port, commands):
        code = main(["gcs", str(TERMINAL), "--port", str(port), "--wait", "10", "--out", str(out), "--no-rerun"])
    assert code == 1
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "error" and words in report["outcome_reason"]
    assert report["negative_answers"] == [words]
    assert words in capsys.readouterr().err
    assert (out / "flight.tlog").stat().st_size > 0 and (out / "gcs.log").exists()
    assert not any(c[0] == "mission_start" for c in commands.calls)  # it never went further
