"""The HIL server driven by a test client over real UDP: lockstep timing, resend on loss, rejection of bad
datagrams, silent-peer detection, real-time pacing."""

from __future__ import annotations

import time

import pytest

from booster import protocol as p
from booster.link import MavEndpoint, UdpTransport
from booster.mission import Mission
from booster.protocol import validate_controls
from plant.actuators import ActuatorCommand
from plant.server import HilServer, LinkTiming, ServerResult
from plant.simulation import Plant
from tests.conftest import make_mission
from tests.plant.hil_peer import SEPARATE_ONLY, EchoPeer, PeerScript

SEED = 7
FAST = LinkTiming(resend_s=0.02, silent_s=1.0, first_contact_s=5.0)


def _mission() -> Mission:
    return make_mission("terminal_descent", simulation__time_limit_s=1.0)


def _serve(
    script: PeerScript | None = None, *, realtime: bool = False, speed: float = 1.0
) -> tuple[HilServer, ServerResult, EchoPeer, float]:
    transport = UdpTransport(p.LOCALHOST, 0)
    server = HilServer(
        Plant(_mission(), SEED),
        MavEndpoint(transport, p.SYSID_PLANT, p.COMPID_PLANT),
        realtime=realtime,
        speed=speed,
        timing=FAST,
    )
    peer = EchoPeer(transport.local_port, script)
    peer.start()
    started = time.monotonic()
    try:
        result = server.run()
    finally:
        wall = time.monotonic() - started
        deadline = time.monotonic() + 1.0
        while result_sent_notice(server) and not peer.statustexts and time.monotonic() < deadline:
            time.sleep(0.01)  # let the peer read the closing STATUSTEXT before it stops listening
        peer.stop()
        peer.join(2.0)
        transport.close()
    return server, result, peer, wall


def result_sent_notice(server: HilServer) -> bool:
    return server.plant.finished is not None or server.plant.mission_time_s >= 1.0 - 1e-9


def _reference_final_state() -> tuple[float, ...]:
    """The same flight stepped in-process, no sockets: what every lockstep run must reproduce exactly."""
    plant = Plant(_mission(), SEED)
    cmd = ActuatorCommand.from_controls(validate_controls(SEPARATE_ONLY, ideal_wrench=False), plant.scaling, False)
    out = plant.observe()
    while not out.timed_out:
        plant.advance(cmd)
        out = plant.observe()
    return tuple(plant.state)


def test_lockstep_one_frame_per_answer_and_same_trajectory_as_in_process() -> None:
    server, result, peer, _ = _serve()
    assert result.outcome == "timeout"
    # 1 s at 100 Hz: frames 0..100, each sent once with time_usec advancing by exactly 10 ms.
    assert server.stats.hil_frames == 101
    assert peer.frames_seen == [k * 10_000 for k in range(101)]
    assert server.stats.rejected_actuator_messages == 0
    assert tuple(server.plant.state) == _reference_final_state()
    assert any(text.startswith(p.PLANT_END_PREFIX) for text in peer.statustexts)


def test_lost_answers_are_recovered_by_resending() -> None:
    server, result, _, _ = _serve(PeerScript(drop_first_answer={10, 55}))
    assert result.outcome == "timeout"
    assert server.stats.hil_resends >= 2
    assert server.stats.hil_frames == 101  # no frame skipped, none doubled
    assert tuple(server.plant.state) == _reference_final_state()


def test_bad_datagrams_are_counted_and_never_integrated() -> None:
    server, result, _, _ = _serve(PeerScript(garbage_before={5, 60}))
    assert result.outcome == "timeout"
    # Per bad frame: one non-MAVLink datagram, one truncated packet, one bad checksum (malformed) and
    # four well-formed answers with NaN, throttle 2, ENGINES 2 and inf (rejected).
    assert server.stats.malformed_datagrams == 6
    assert server.stats.rejected_actuator_messages == 8
    assert "controls[3]" in server.stats.last_rejection and "not finite" in server.stats.last_rejection
    assert tuple(server.plant.state) == _reference_final_state()


def test_silent_peer_is_reported_within_bounded_time() -> None:
    server, result, _, wall = _serve(PeerScript(silent_after=20))
    assert result.outcome == "error"
    assert "silent" in result.reason and "frame 21" in result.reason
    assert server.stats.hil_resends >= 10  # it kept trying at 20 ms intervals for the 1 s window
    assert wall < FAST.silent_s + 2.0  # silent_s plus start-up, never a hang


def test_no_contact_gives_up_after_first_contact_timeout() -> None:
    transport = UdpTransport(p.LOCALHOST, 0)
    timing = LinkTiming(resend_s=0.02, silent_s=0.5, first_contact_s=0.3)
    server = HilServer(Plant(_mission(), SEED), MavEndpoint(transport, 250, 1), timing=timing)
    started = time.monotonic()
    result = server.run()
    transport.close()
    assert result.outcome == "error" and "no FSW contact" in result.reason
    assert time.monotonic() - started == pytest.approx(0.3, abs=0.25)


def test_realtime_paces_to_the_wall_clock() -> None:
    # 1 s of flight at speed 5: about 0.2 s of wall time, not the lockstep's as-fast-as-possible.
    server, result, _, wall = _serve(realtime=True, speed=5.0)
    assert result.outcome == "timeout"
    assert server.stats.hil_frames == 101
    assert 0.19 <= wall < 0.6
