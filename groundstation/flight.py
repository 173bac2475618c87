"""The ground station's part of a flight: find the vehicle, read its parameters, set the mission's, upload the
landing target, arm, start, and follow the flight to its end. Used by `booster fly` and `booster gcs`."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from booster.mission import Mission
from booster.protocol import FlightMode
from groundstation.client import GroundStation, ParamRejectedError
from groundstation.status import StatusLine, status_text

log = logging.getLogger("booster.gcs")

VEHICLE_TIMEOUT_S: Final = 30.0  # the FSW imports numpy, scipy, osqp and pymavlink before it speaks
NAV_WAIT_S: Final = 30.0  # arming is refused until the vehicle's navigation has settled on its GPS fixes
END_LINGER_S: Final = 1.5  # after the vehicle safes itself, listen this long for its last telemetry
CHECK_EVERY_S: Final = 0.1  # wall seconds between checks of the processes and the link

Watch = Callable[[], str | None]  # a problem outside the link (a process that died), or None


def _nothing() -> str | None:
    return None


def prepare(gs: GroundStation, mission: Mission, *, vehicle_timeout_s: float, watch: Watch = _nothing) -> None:
    """Everything before the flight; raises `groundstation.client.GcsError` with the reason in words."""
    system, component = gs.wait_vehicle(vehicle_timeout_s, watch)
    log.info("vehicle %d/%d found", system, component)
    params = gs.download_params()
    log.info("%d parameters downloaded", len(params))
    for name, value in mission.fsw.parameters.items():
        if name not in params:
            raise ParamRejectedError(f"mission parameter {name} is not a parameter of the vehicle")
        echoed = gs.set_param(name, value)
        log.info("parameter %s set to %g (echo %g)", name, value, echoed)
    ref = mission.sensors.reference  # the landing target is the NED origin, at this geodetic point
    gs.upload_landing_target(ref.lat_deg, ref.lon_deg, ref.alt_m)
    log.info("mission uploaded: NAV_LAND %.7f %.7f %.1f m", ref.lat_deg, ref.lon_deg, ref.alt_m)
    gs.arm(NAV_WAIT_S)
    log.info("armed")
    gs.mission_start()
    log.info("mission started")


@dataclass(frozen=True, slots=True)
class Ending:
    problem: str | None  # None: the flight ended as flights end; else what went wrong
    safed_at: float | None  # clock() when the vehicle, having flown, safed itself (the end of the physics)


def follow(
    gs: GroundStation,
    *,
    finished: Callable[[], bool],
    watch: Watch = _nothing,
    status: StatusLine | None = None,
    realtime_factor: Callable[[], float | None] = lambda: None,
) -> Ending:
    """Receive until `finished()`, a problem from `watch()`, or the vehicle falls silent."""
    next_check = gs.clock()
    safed_at: float | None = None
    while True:
        gs.pump(0.05)
        now = gs.clock()
        if safed_at is None and gs.state.has_flown and gs.state.mode is FlightMode.SAFED:
            safed_at = now
        if now < next_check:
            continue
        next_check = now + CHECK_EVERY_S
        if status is not None:
            status.update(now, status_text(gs.state, realtime_factor()))
        if finished():
            drain(gs)
            return Ending(None, safed_at)
        problem = watch()
        if problem is not None:
            drain(gs)
            return Ending(problem, safed_at)
        if gs.vehicle_lost():
            return Ending(f"vehicle link lost: no HEARTBEAT for {gs.timing.vehicle_lost_s:g} s", safed_at)


def drain(gs: GroundStation, quiet_s: float = 0.2) -> None:
    """Take in whatever the vehicle still has on the way, until the link has been quiet for `quiet_s`."""
    last = gs.clock()
    while gs.clock() - last < quiet_s:
        if gs.pump(0.02):
            last = gs.clock()


class VehicleDone:
    """For a ground station on its own: the flight is over once the vehicle, having flown, has safed itself (it
    does when the plant ends the run) and END_LINGER_S have passed (its last telemetry heard)."""

    def __init__(self, gs: GroundStation) -> None:
        self.gs = gs
        self._since: float | None = None

    def __call__(self) -> bool:
        state = self.gs.state
        if not (state.has_flown and state.mode is FlightMode.SAFED):
            self._since = None
            return False
        if self._since is None:
            self._since = self.gs.clock()
        return self.gs.clock() - self._since >= END_LINGER_S
