"""The mode sequencer: the modes of booster.protocol.FlightMode, each transition a named guard on the estimated
state or a command. Guards are plain functions so each one is tested on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from booster.frames import tilt_rad
from booster.protocol import FlightMode
from fsw.guidance import NavState
from fsw.params import ParamStore

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_FAILED = 4

FLIGHT_MODES = frozenset(
    {FlightMode.COAST, FlightMode.FLIP, FlightMode.ENTRY_BURN, FlightMode.AERO_DESCENT, FlightMode.LANDING_BURN}
)


class Decision(NamedTuple):
    result: int  # MAV_RESULT
    text: str


# --- guards ----------------------------------------------------------------------------------------------
def separation_clear(time_in_mode_s: float, params: ParamStore) -> bool:
    """COAST -> FLIP: far enough from the second stage to fire the cold gas."""
    return time_in_mode_s >= params["SEQ_COAST_S"]


def entry_burn_due(nav: NavState, pointing_error_rad: float, params: ParamStore) -> bool:
    """FLIP -> ENTRY_BURN: descending through the entry altitude, engines pointed against the velocity."""
    descending = float(nav.vel_ned_m_s[2]) > 0.0
    pointed = pointing_error_rad <= math.radians(params["SEQ_FLIP_TOL_DEG"])
    return descending and nav.alt_m <= params["SEQ_ENTRY_ALT_M"] and pointed


def aero_descent_direct(nav: NavState, pointing_error_rad: float, params: ParamStore) -> bool:
    """FLIP -> AERO_DESCENT: already slower than an entry burn would leave the stage, and pointed."""
    pointed = pointing_error_rad <= math.radians(params["SEQ_FLIP_TOL_DEG"])
    return float(nav.vel_ned_m_s[2]) > 0.0 and nav.speed_m_s <= params["SEQ_ENTRY_VMIN"] and pointed


def entry_burn_done(
    nav: NavState, impact_along_error_m: float, propellant_kg: float, reserve_kg: float, params: ParamStore
) -> bool:
    """ENTRY_BURN -> AERO_DESCENT: the predicted impact no longer overshoots the aim point, the speed is down to
    its floor, or only the landing reserve is left."""
    return (
        impact_along_error_m >= params["GDN_ENTRY_AIM_M"]
        or nav.speed_m_s <= params["SEQ_ENTRY_VMIN"]
        or propellant_kg <= reserve_kg
    )


def landing_burn_due(ignition_due: bool, nav: NavState, params: ParamStore) -> bool:
    """AERO_DESCENT -> LANDING_BURN: the guidance's ignition condition, while falling, and low enough that the
    air has done its braking (high up, the profile test alone would light the engine far too early)."""
    low = nav.feet_height_m() <= params["SEQ_LAND_MAX_ALT"]
    return ignition_due and low and float(nav.vel_ned_m_s[2]) > 0.0


def touched_down(nav: NavState, params: ParamStore, plant_says_touchdown: bool) -> bool:
    """LANDING_BURN -> LANDED: the feet at the deck and slow, or the contact reported by the vehicle's legs."""
    at_deck = nav.feet_height_m() <= params["SEQ_TD_ALT_M"] and float(nav.vel_ned_m_s[2]) <= params["SEQ_TD_VZ"]
    return at_deck or plant_says_touchdown


def stopped_above_deck(nav: NavState, params: ParamStore) -> bool:
    """LANDING_BURN -> LANDED with the engine cut: a stage that cannot hover and stops above the deck climbs
    away at its throttle floor until its propellant is gone, then falls from a kilometre or more, anywhere.
    Within SEQ_DROP_H_M of the deck, all but stopped, it is dropped instead: from 1 m it meets the deck at
    4.4 m/s, a hard landing on the legs (from 0.2 m, 2 m/s: inside the touchdown limit)."""
    stopped = float(nav.vel_ned_m_s[2]) <= params["SEQ_DROP_VZ"]
    return stopped and nav.feet_height_m() <= params["SEQ_DROP_H_M"]


def climbing_away(nav: NavState, params: ParamStore) -> bool:
    """LANDING_BURN -> ABORT with the engine cut: climbing at SEQ_CLIMB_VZ, the stage stopped higher than it can
    be dropped from. At its throttle floor it would climb on until its propellant is gone and fall from
    kilometres, wherever it had drifted (seen: 3.9 km up, 2.2 km from the ship); cut now, it falls from the
    height it stopped at, inside the area cleared for the landing."""
    return -float(nav.vel_ned_m_s[2]) >= params["SEQ_CLIMB_VZ"]


def tilt_abort_due(nav: NavState, params: ParamStore) -> bool:
    """LANDING_BURN -> ABORT: tilted past SEQ_ABORT_TILT the burn no longer brakes the fall, it pushes the
    stage sideways (towards the ship, perhaps): the engines are cut."""
    return tilt_rad(nav.q_wxyz) > math.radians(params["SEQ_ABORT_TILT"])


def legs_due(nav: NavState, params: ParamStore) -> bool:
    return nav.feet_height_m() <= params["SEQ_LEGS_ALT_M"]


# --- the state machine -------------------------------------------------------------------------------------
@dataclass(slots=True)
class ModeRecord:
    mode: FlightMode
    t_start_s: float
    reason: str


@dataclass(slots=True)
class Sequencer:
    mode: FlightMode = FlightMode.STANDBY
    armed: bool = False
    mode_since_s: float = 0.0
    history: list[ModeRecord] = field(default_factory=lambda: [ModeRecord(FlightMode.STANDBY, 0.0, "start")])
    pending: list[ModeRecord] = field(default_factory=list)  # transitions not yet announced

    def time_in_mode(self, t_s: float) -> float:
        return t_s - self.mode_since_s

    def enter(self, mode: FlightMode, t_s: float, reason: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.mode_since_s = t_s
        record = ModeRecord(mode, t_s, reason)
        self.history.append(record)
        self.pending.append(record)

    @property
    def in_flight(self) -> bool:
        return self.mode in FLIGHT_MODES

    # --- commands ---------------------------------------------------------------------------------------
    def arm(self, arm: bool, force: bool, nav_ready: bool) -> Decision:
        if arm:
            if self.armed:
                return Decision(MAV_RESULT_ACCEPTED, "already armed")
            if self.mode != FlightMode.STANDBY:
                return Decision(MAV_RESULT_DENIED, f"cannot arm in {self.mode.name}")
            if not nav_ready and not force:
                return Decision(
                    MAV_RESULT_TEMPORARILY_REJECTED, "navigation not ready (no GPS fix, or the handover not settled)"
                )
            self.armed = True
            return Decision(MAV_RESULT_ACCEPTED, "armed")
        if self.in_flight and not force:
            return Decision(MAV_RESULT_DENIED, f"cannot disarm in flight ({self.mode.name}); use flight termination")
        self.armed = False
        return Decision(MAV_RESULT_ACCEPTED, "disarmed")

    def mission_start(self, t_s: float) -> Decision:
        if self.mode != FlightMode.STANDBY:
            return Decision(MAV_RESULT_DENIED, f"mission already running ({self.mode.name})")
        if not self.armed:
            return Decision(MAV_RESULT_TEMPORARILY_REJECTED, "not armed")
        self.enter(FlightMode.COAST, t_s, "mission start: separation")
        return Decision(MAV_RESULT_ACCEPTED, "separation")

    def request_mode(self, mode: FlightMode, t_s: float) -> Decision:
        if mode == self.mode:
            return Decision(MAV_RESULT_ACCEPTED, f"already in {mode.name}")
        if mode == FlightMode.ABORT:
            if not self.in_flight:
                return Decision(MAV_RESULT_DENIED, f"nothing to abort in {self.mode.name}")
            self.enter(FlightMode.ABORT, t_s, "abort commanded")
            return Decision(MAV_RESULT_ACCEPTED, "abort")
        if mode == FlightMode.SAFED:
            return self.safe(t_s)
        return Decision(MAV_RESULT_DENIED, f"{mode.name} is entered by the sequencer, not by command")

    def safe(self, t_s: float) -> Decision:
        self.armed = False
        self.enter(FlightMode.SAFED, t_s, "safed by command")
        return Decision(MAV_RESULT_ACCEPTED, "safed")
