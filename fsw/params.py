"""Every FSW gain, limit and threshold, declared once with its range, unit and meaning.

Names are MAVLink param_ids (at most 16 characters). The mission file's `fsw.parameters` and PARAM_SET
both go through `ParamStore.set`, which refuses unknown names, non-finite values and values out of range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final


@dataclass(frozen=True, slots=True)
class ParamDef:
    name: str
    default: float
    low: float
    high: float
    unit: str
    doc: str


_DEFS: Final = (
    # --- sequencer ------------------------------------------------------------------------------------
    ParamDef(
        "SEQ_AUTOSTART_S", 0.0, 0.0, 3600.0, "s", "arm and start by itself at this plant time (0: wait for the GCS)"
    ),
    ParamDef("SEQ_COAST_S", 3.0, 0.0, 60.0, "s", "coast after separation before the flip starts"),
    ParamDef("SEQ_FLIP_TOL_DEG", 15.0, 1.0, 60.0, "deg", "pointing error below which the flip is done"),
    ParamDef("SEQ_ENTRY_ALT_M", 62_000.0, 20_000.0, 120_000.0, "m", "entry burn starts below this, descending"),
    ParamDef("SEQ_ENTRY_VMIN", 800.0, 200.0, 2500.0, "m/s", "entry burn ends at this speed at the latest"),
    ParamDef("SEQ_LAND_MAX_ALT", 6000.0, 500.0, 30000.0, "m", "the landing burn never lights above this"),
    ParamDef("SEQ_LEGS_ALT_M", 700.0, 50.0, 5000.0, "m", "legs deploy below this height of the feet"),
    ParamDef("SEQ_TD_ALT_M", 0.0, -1.0, 5.0, "m", "feet height counted as on the deck (the legs report contact too)"),
    ParamDef("SEQ_TD_VZ", 3.0, 0.1, 10.0, "m/s", "descent speed below which a deck contact is a landing"),
    ParamDef("SEQ_DROP_H_M", 1.0, 0.0, 5.0, "m", "feet height under which a stage stopped above the deck is dropped"),
    ParamDef("SEQ_DROP_VZ", 0.2, -1.0, 1.0, "m/s", "descent speed counted as stopped above the deck"),
    ParamDef("SEQ_ABORT_TILT", 60.0, 10.0, 180.0, "deg", "tilt in the landing burn that aborts"),
    ParamDef("SEQ_CLIMB_VZ", 1.0, 0.1, 20.0, "m/s", "climbing speed in the landing burn that aborts (engine cut)"),
    # --- guidance ---------------------------------------------------------------------------------------
    ParamDef("GDN_ENTRY_ENG", 3.0, 1.0, 3.0, "", "engines lit in the entry burn (1 or 3)"),
    ParamDef("GDN_ENTRY_AIM_M", 0.0, -50_000.0, 50_000.0, "m", "entry burn aims this far past the target"),
    ParamDef("GDN_AERO_K", 1.0, 0.0, 5.0, "", "aero steering: gain on the push that closes the miss"),
    ParamDef("GDN_AERO_KI", 0.04, 0.0, 0.2, "rad/m", "aero steering: tilt rate per m/s2 of acceleration error"),
    ParamDef("GDN_AERO_MAXACC", 6.0, 0.0, 30.0, "m/s2", "largest lateral acceleration the aero steering asks"),
    ParamDef(
        "GDN_AERO_TGO_MIN", 10.0, 1.0, 60.0, "s", "aero steering: its gains stop growing at this time to ignition"
    ),
    ParamDef("GDN_AERO_MAXAOA", 15.0, 0.0, 25.0, "deg", "largest tilt from retrograde the aero steering asks"),
    # Above what the throttle floor gives a near-empty stage at terminal speed (drag ~ weight there): the
    # profile stays reachable from below, so a stage that cannot hover never stops short of the deck.
    ParamDef("GDN_LAND_ACC", 15.0, 1.0, 30.0, "m/s2", "reference deceleration (thrust and drag) of the landing burn"),
    ParamDef("GDN_TD_VEL", 0.5, 0.2, 2.0, "m/s", "descent speed aimed for at touchdown"),
    ParamDef("GDN_VZ_KP", 1.2, 0.0, 10.0, "1/s", "landing burn: vertical speed error to acceleration"),
    ParamDef("GDN_POS_KP", 0.8, 0.0, 2.0, "1/s2", "landing burn: horizontal position error to acceleration"),
    ParamDef("GDN_VEL_KP", 2.5, 0.0, 5.0, "1/s", "landing burn: horizontal velocity error to acceleration"),
    # 10 m: a strong crosswind keeps more lean for longer (a 15 deg lean is 3.8 m/s^2 near the deck, 4.5 deg
    # 0.9), and coming upright over those metres (2 s in seed 19's 8.8 m/s deck wind) asks the axis for about
    # 5 deg/s, under GDN_AXIS_RATE.
    ParamDef("GDN_TILT_H_M", 10.0, 1.0, 1000.0, "m", "height over which the lean limit shrinks to GDN_FINAL_TILT"),
    ParamDef("GDN_UPRIGHT_H_M", 3.0, 0.0, 50.0, "m", "height above the deck by which the lean is down to its limit"),
    ParamDef("GDN_MAX_TILT", 15.0, 0.0, 30.0, "deg", "largest tilt the landing burn asks for"),
    ParamDef("GDN_LAT_KI", 0.02, 0.0, 0.2, "rad/m", "landing burn: lean rate per m/s2 of lateral acceleration error"),
    ParamDef("GDN_AXIS_RATE", 6.0, 0.5, 45.0, "deg/s", "fastest turn of the landing burn's commanded axis"),
    ParamDef(
        "GDN_FINAL_TILT",
        4.5,
        0.0,
        10.0,
        "deg",
        "tilt limit below GDN_UPRIGHT_H_M (it grows to GDN_MAX_TILT over GDN_TILT_H_M above it)",
    ),
    ParamDef("GDN_PLAN_N", 25.0, 5.0, 80.0, "", "landing plan: steps from now to touchdown (shrinking horizon)"),
    ParamDef("GDN_PLAN_WJERK", 20.0, 0.0, 1.0e4, "", "landing plan: weight on lean changes, per (m/s2)^2 of effort"),
    ParamDef("GDN_PLAN_WPOS", 0.02, 0.0, 100.0, "1/s4", "landing plan: weight on the distance off the target"),
    ParamDef("GDN_PLAN_WTPOS", 450.0, 0.0, 1.0e6, "1/s4", "landing plan: weight on the miss at touchdown"),
    ParamDef("GDN_PLAN_WTVEL", 3000.0, 0.0, 1.0e6, "1/s2", "landing plan: weight on sideways speed at touchdown"),
    ParamDef(
        "GDN_PLAN_WTLEAN",
        300.0,
        0.0,
        1.0e6,
        "s4/m2",
        "landing plan: weight on the end's lean off the one holding the push",
    ),
    ParamDef("GDN_PLAN_SETTLE", 4.0, 0.0, 10.0, "s", "landing plan: last seconds weighted as the touchdown itself"),
    ParamDef("GDN_DECK_MARGIN", 0.5, 0.0, 5.0, "m", "landing burn: the speed profile's deck lies this far below"),
    ParamDef("GDN_GATE_H_M", 40.0, 0.0, 500.0, "m", "landing plan ends at this height; below it the terminal hold"),
    ParamDef("GDN_TERM_CREEP", 0.083, 0.0, 2.0, "1/s", "terminal hold: creep speed back per metre off the target"),
    ParamDef("GDN_TERM_VMAX", 0.4, 0.0, 2.0, "m/s", "terminal hold: fastest creep back towards the target"),
    ParamDef(
        "GDN_TERM_SHARE",
        0.2,  # the plan hands over short of the upwind speed it is asked for: ask for more
        0.1,
        10.0,
        "",
        "terminal hold: share of its lean's reach the gate leaves it for the push (more: no speed at the gate)",
    ),
    ParamDef("GDN_PLAN_LAG_S", 0.8, 0.05, 5.0, "s", "landing plan: lag of the stage's lean behind the command"),
    ParamDef("GDN_PLAN_CMIN", 0.25, 0.0, 1.0, "", "landing plan: lean effectiveness above which the model is trusted"),
    ParamDef("GDN_PLAN_WUNTR", 10.0, 0.0, 1.0e5, "", "landing plan: extra effort weight where it is not trusted"),
    ParamDef("GDN_GLIDE_DEG", 60.0, 5.0, 89.0, "deg", "landing plan: glide-slope cone's elevation over the target"),
    ParamDef("GDN_GLIDE_FLOOR", 3.0, 0.0, 100.0, "m", "landing plan: the glide cone's radius at the deck"),
    ParamDef("GDN_PDG", 0.0, 0.0, 1.0, "", "landing burn: 0 speed profile and lateral plan, 1 the 3-D convex problem"),
    ParamDef("GDN_PDG_CEIL", 0.8, 0.5, 1.0, "", "3-D burn: share of full thrust its ignition plans to brake with"),
    ParamDef("GDN_PDG_WEND", 1000.0, 1.0, 1.0e6, "", "3-D burn: weight per m and m/s (and squared) missed at the gate"),
    ParamDef("GDN_DIST_TAU", 1.0, 0.05, 10.0, "s", "landing burn: filter of the sideways push the model misses"),
    ParamDef("GDN_WIND_TAU", 2.0, 0.05, 30.0, "s", "filter of the wind measured across the stage's axis"),
    ParamDef("GDN_POS_FADE_H_M", 80.0, 1.0, 1000.0, "m", "height over which the position gain fades out"),
    ParamDef("GDN_FINAL_ACC", 1.5, 0.5, 10.0, "m/s2", "deceleration at the deck (raised to the throttle floor)"),
    ParamDef("GDN_BLEND_H_M", 150.0, 10.0, 2000.0, "m", "height over which the deceleration eases to the final one"),
    # --- attitude control (PID) ----------------------------------------------------------------------
    ParamDef("EKF_READY_POS_M", 1.0, 0.1, 100.0, "m", "arming waits until the handover's position sigma is below"),
    ParamDef("EKF_HO_ATT_DEG", 0.1, 0.01, 10.0, "deg", "1-sigma per axis of the attitude the upper stage hands over"),
    ParamDef("ATT_KP", 1.2, 0.0, 20.0, "1/s", "pointing error to body-rate command"),
    ParamDef("ATT_RATE_MAX", 8.0, 0.1, 60.0, "deg/s", "largest body-rate command"),
    ParamDef("ATT_KR", 3.0, 0.0, 50.0, "1/s", "rate error to angular acceleration"),
    ParamDef("ATT_KI", 1.0, 0.0, 10.0, "1/s2", "integral of the rate error"),
    ParamDef("ATT_I_MAX", 0.3, 0.0, 2.0, "rad/s2", "anti-windup bound of the integral term"),
    ParamDef("ATT_ROLL_KD", 1.0, 0.0, 20.0, "1/s", "roll-rate damping"),
    # The authority estimate sums each actuator's best case; cold-gas pods share one thrust between two axes.
    ParamDef("ATT_STOP_MARGIN", 0.35, 0.05, 1.0, "", "share of the authority the rate shaping counts on to stop"),
    ParamDef("ATT_DOB_TAU_S", 0.3, 0.02, 5.0, "s", "disturbance observer: filter time constant"),
    # --- attitude control (MPC, fsw/attitude_mpc.py) -----------------------------------------------------
    ParamDef("ATT_CTRL", 0.0, 0.0, 1.0, "", "attitude controller: 0 PID, 1 MPC (fsw.controller sets it at start)"),
    ParamDef("MPC_TS_S", 0.02, 0.01, 0.2, "s", "MPC sample time (a whole number of FSW frames)"),
    ParamDef("MPC_N", 20.0, 2.0, 60.0, "", "MPC prediction horizon, steps"),
    ParamDef("MPC_NC", 4.0, 1.0, 20.0, "", "MPC control horizon, free inputs (at most MPC_N)"),
    ParamDef("MPC_W_ATT", 100.0, 0.0, 1.0e6, "1/rad2", "MPC weight on the pointing error"),
    ParamDef("MPC_W_RATE", 5.0, 0.0, 1.0e6, "s2/rad2", "MPC weight on the rate error"),
    ParamDef("MPC_W_ACC", 1.0, 1.0e-6, 1.0e6, "s4/rad2", "MPC weight on the angular acceleration asked"),
    ParamDef("MPC_W_JERK", 1.0e-3, 0.0, 1.0e6, "s6/rad2", "MPC weight on its change"),
    ParamDef("MPC_MIN_AUTH", 0.05, 0.0, 10.0, "rad/s2", "below this pitch or yaw authority the PID flies, not the MPC"),
    ParamDef("MPC_AUTH_SHARE", 1.0, 0.05, 1.0, "", "share of the summed actuator authority the MPC plans on"),
    ParamDef("MPC_MAX_ITER", 200.0, 10.0, 10_000.0, "", "MPC OSQP iteration bound (beyond it: PID, flagged)"),
    ParamDef("MPC_AHEAD", 1.0, 0.0, 1.0, "", "1: MPC samples solved in the frame before, from a one-frame prediction"),
    # --- allocation --------------------------------------------------------------------------------------
    ParamDef("ALLOC_PINV", 0.0, 0.0, 1.0, "", "1: pseudo-inverse baseline instead of the QP"),
    ParamDef("ALLOC_W_RATE", 1e-3, 0.0, 10.0, "", "QP weight on the change from the last command"),
    ParamDef("ALLOC_W_EFFORT", 1e-4, 0.0, 10.0, "", "QP weight on actuator effort"),
    ParamDef("ALLOC_W_GIMBAL", 3e-3, 0.0, 10.0, "", "QP weight on gimbal effort (its push costs the lean)"),
    # --- thesis section 6 set-up (ideal_wrench missions, fsw/thesis_pitch.py) ---------------------------
    # The profile's ramp rates are our reading: the thesis's figure 31 did not survive the text extraction.
    ParamDef("TP_RATE_UP", 1.0, 0.05, 20.0, "deg/s", "pitch profile: ramp rate from theta0 up to TP_PEAK_DEG"),
    ParamDef("TP_PEAK_DEG", 178.0, 90.0, 179.9, "deg", "pitch profile: the hold just under 180 deg"),
    ParamDef("TP_HOLD_S", 5.0, 0.0, 120.0, "s", "pitch profile: time held at TP_PEAK_DEG"),
    ParamDef("TP_RATE_DOWN", 1.0, 0.05, 20.0, "deg/s", "pitch profile: ramp rate down to TP_FINAL_DEG"),
    ParamDef("TP_FINAL_DEG", 90.0, 45.0, 135.0, "deg", "pitch profile: held to touchdown (90: vertical)"),
    # Defaults are our gains; fsw/thesis_pitch.py SETTINGS holds the thesis's (eq. 43).
    ParamDef("TP_KP", 2.8e8, 0.0, 1.0e10, "N m/rad", "pitch PID: proportional gain, moment per rad"),
    ParamDef("TP_KI", 2.1e8, 0.0, 1.0e10, "N m/rad/s", "pitch PID: integral gain"),
    ParamDef("TP_KD", 1.9e8, 0.0, 1.0e10, "N m s/rad", "pitch PID: derivative gain"),
    ParamDef("TP_DOB", 1.0, 0.0, 1.0, "", "1: cancel the disturbance observer's moment (PID) or model it (MPC)"),
    ParamDef("TP_PREVIEW", 1.0, 0.0, 1.0, "", "1: the MPC sees the profile's setpoints over its horizon"),
    ParamDef("TP_MPC_TERM", 1.0, 0.0, 1.0, "", "1: MPC terminal cost (LQR); 0: stage cost only, as Matlab's"),
    ParamDef("TP_ACC_H", 10.0, 0.5, 50.0, "m/s2", "velocity profile: horizontal braking towards the target"),
    ParamDef("TP_ACC_V", 2.0, 0.5, 20.0, "m/s2", "velocity profile: vertical braking to the deck"),
    ParamDef("TP_ACC_MAX", 30.0, 1.0, 80.0, "m/s2", "largest acceleration the velocity loop commands, per axis"),
    ParamDef("TP_VEL_K", 0.5, 0.01, 10.0, "1/s", "velocity loop: speed error to acceleration"),
    # Aimed low: at 0.1 m/s the stage touched at 0.167 (the curve's 0.2 /s slope on a height estimate ~0.3 m high
    # at contact, we infer); at 0.03 it touches at 0.047, under the thesis's 0.09.
    ParamDef("TP_TD_VEL", 0.03, 0.01, 2.0, "m/s", "velocity profile: descent speed at touchdown"),
    # The thesis's kp (3.1e6 N m/rad) beats the air's destabilising stiffness (tail first the centre of pressure
    # is 2.6 m ahead of the centre of mass: q S CN_alpha d = q x 758 N m/rad) only below ~4 kPa.
    ParamDef("TP_QBAR_MAX", 2000.0, 100.0, 1.0e5, "Pa", "velocity profile: descent slowed to keep q below this"),
)

PARAMS: Final[Mapping[str, ParamDef]] = {d.name: d for d in _DEFS}
assert all(len(name) <= 16 for name in PARAMS), "MAVLink param_id holds 16 characters"


class ParamError(ValueError):
    pass


class ParamStore:
    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._values = {name: d.default for name, d in PARAMS.items()}
        self.version = 0  # counts the changes: who caches what the values imply compares it, not every value
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def names(self) -> list[str]:
        return list(PARAMS)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def set(self, name: str, value: float) -> float:
        """Set and return the new value; raise `ParamError` naming the parameter and the allowed range."""
        definition = PARAMS.get(name)
        if definition is None:
            raise ParamError(f"unknown parameter {name!r}")
        if not math.isfinite(value):
            raise ParamError(f"{name} = {value} is not finite")
        if not definition.low <= value <= definition.high:
            raise ParamError(f"{name} = {value} outside [{definition.low}, {definition.high}] {definition.unit}")
        if self._values[name] != float(value):
            self._values[name] = float(value)
            self.version += 1
        return self._values[name]

    def index(self, name: str) -> int:
        return list(PARAMS).index(name)
