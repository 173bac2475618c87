"""`report.json`: DESIGN.md's contract, assembled from what the run left behind.

Sources, each fact from one: the touchdown figures and the outcome from the plant's verdict
(touchdown.json, the truth); the flight maxima from truth.csv (full precision); the modes and the pitch
tracking from the telemetry the ground station received; loop and solver timing from the FSW's own summary
(fsw.json); the estimator's error from nav.csv against truth.csv. A missing source leaves its figures null
(a run that ended early still gets a complete report). Times are seconds since separation, as the plant's.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from booster.csv_rows import complete_rows
from groundstation.nav_check import nav_errors
from groundstation.telemetry import FlightState

OUTCOMES: Final = ("landed", "crashed", "tipped", "timeout", "aborted", "error")
TOUCHDOWN_FIELDS: Final = (
    "time_s",
    "vertical_speed_m_s",
    "horizontal_speed_m_s",
    "tilt_deg",
    "angular_rate_deg_s",
    "miss_distance_m",
    "propellant_remaining_kg",
)
LOOP_FIELDS: Final = ("rate_hz", "cycles", "deadline_misses", "exec_time_p50_ms", "exec_time_p99_ms", "jitter_p99_ms")
SOLVER_FIELDS: Final = ("mpc_solve_p50_ms", "mpc_solve_p99_ms", "alloc_solve_p50_ms", "alloc_solve_p99_ms")


@dataclass(slots=True)
class RunInputs:
    """Everything the report is made of; what the run did not produce stays None."""

    mission: str
    seed: int | None
    controller: str
    outcome: str | None  # None: the plant's verdict decides; else why the ground station stopped the run
    outcome_reason: str
    verdict: Mapping[str, Any] | None = None  # touchdown.json
    truth_csv: Path | None = None
    nav_csv: Path | None = None
    fsw_summary: Mapping[str, Any] | None = None  # fsw.json
    state: FlightState | None = None
    gcs_received: int = 0
    gcs_sent: int = 0
    tlog_messages: int = 0
    wall_time_s: float = 0.0
    gcs_cpu_s: float | None = None  # the ground station's own CPU time, every thread (rerun's encoders too)
    flight_wall_s: float | None = None  # wall time from MISSION_START to the end of the physics (vehicle safed)
    negative_answers: list[str] = field(default_factory=list)


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def truth_columns(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray] | None:
    """Columns of truth.csv as arrays, or None when the file is missing or has no rows."""
    try:
        with path.open(encoding="utf-8") as handle:
            rows = list(complete_rows(handle))
    except OSError:
        return None
    if not rows:
        return None
    return {name: np.array([float(row[name]) for row in rows]) for name in names}


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def touchdown_section(verdict: Mapping[str, Any] | None) -> dict[str, float | None]:
    figures = (verdict or {}).get("touchdown") or {}
    return {name: figures.get(name) for name in TOUCHDOWN_FIELDS}


def flight_section(inputs: RunInputs) -> dict[str, Any]:
    columns = None
    if inputs.truth_csv is not None:
        columns = truth_columns(inputs.truth_csv, ("t_s", "dynamic_pressure_pa", "mach", "axial_load_g"))
    duration = (inputs.verdict or {}).get("mission_time_s")
    section: dict[str, Any] = {
        "duration_s": duration,
        "max_dynamic_pressure_pa": None,
        "max_mach": None,
        "max_axial_load_g": None,
        "modes": modes_section(inputs.state, duration),
    }
    if columns is not None:
        section["duration_s"] = duration if duration is not None else float(columns["t_s"][-1])
        section["max_dynamic_pressure_pa"] = float(np.max(columns["dynamic_pressure_pa"]))
        section["max_mach"] = float(np.max(columns["mach"]))
        # The largest specific force along the stage axis, either sign (burns push, drag pulls), in g.
        section["max_axial_load_g"] = float(np.max(np.abs(columns["axial_load_g"])))
    return section


def modes_section(state: FlightState | None, duration_s: float | None) -> list[dict[str, Any]]:
    """Modes as the telemetry announced them, in seconds since separation (the pad time before it negative)."""
    if state is None or not state.modes:
        return []
    separation = state.separation_t_s
    origin = separation if separation is not None else state.modes[0].t_s
    end = state.t_s if duration_s is None or separation is None else max(state.t_s, separation + duration_s)
    return [
        {"mode": mode.name, "t_start_s": round(start - origin, 3), "t_end_s": round(stop - origin, 3)}
        for mode, start, stop in state.mode_intervals(end)
    ]


def tracking_section(inputs: RunInputs) -> dict[str, float | None]:
    errors = inputs.state.tracking.errors_deg if inputs.state is not None else []
    nav_max = None
    if inputs.nav_csv is not None and inputs.truth_csv is not None:
        try:
            nav_max = _finite(nav_errors(inputs.nav_csv, inputs.truth_csv).position_max_m)
        except (OSError, KeyError, ValueError):
            nav_max = None
    return {
        "pitch_error_mean_deg": float(np.mean(errors)) if errors else None,
        "pitch_error_max_deg": float(np.max(errors)) if errors else None,
        "estimator_position_error_max_m": nav_max,
    }


def loop_section(fsw: Mapping[str, Any] | None) -> dict[str, Any]:
    loop = (fsw or {}).get("loop") or {}
    return {name: loop.get(name) for name in LOOP_FIELDS}


def solver_section(fsw: Mapping[str, Any] | None) -> dict[str, Any]:
    loop = (fsw or {}).get("loop") or {}
    section = {name: loop.get(name) for name in SOLVER_FIELDS}
    # The MPC's figures when it flew; null under PID, never a made-up zero.
    mpc = (fsw or {}).get("attitude_mpc") or {}
    if mpc.get("controller") == "mpc" and mpc.get("solves"):
        section["mpc_solve_p50_ms"] = mpc.get("solve_p50_ms")
        section["mpc_solve_p99_ms"] = mpc.get("solve_p99_ms")
    return section


def link_section(inputs: RunInputs) -> dict[str, Any]:
    plant_link = (inputs.verdict or {}).get("link") or {}
    fsw_gcs = (inputs.fsw_summary or {}).get("gcs") or {}
    return {
        "hil_frames": plant_link.get("hil_frames"),
        "hil_resends": plant_link.get("hil_resends"),
        "gcs_messages": inputs.gcs_received,  # MAVLink messages the ground station received from the vehicle
        "tlog_messages": inputs.tlog_messages,  # received and sent: what flight.tlog holds
        "gcs_messages_sent": inputs.gcs_sent,
        "fsw_messages_sent": fsw_gcs.get("messages_sent"),  # the vehicle's count, against gcs_messages
    }


def build_report(inputs: RunInputs) -> dict[str, Any]:
    verdict = inputs.verdict or {}
    outcome = verdict.get("outcome", "error")
    reason = verdict.get("outcome_reason", inputs.outcome_reason)
    if inputs.outcome is not None and verdict.get("touchdown") is None:
        # No touchdown: the plant only saw its peer go, so the ground station's reason is the real one.
        outcome, reason = inputs.outcome, inputs.outcome_reason
    if outcome not in OUTCOMES:
        outcome, reason = "error", f"unknown outcome {outcome!r}: {reason}"
    mission_time = verdict.get("mission_time_s")
    rtf = None
    if mission_time is not None and inputs.flight_wall_s:
        rtf = float(mission_time) / inputs.flight_wall_s
    return {
        "mission": inputs.mission,
        "seed": inputs.seed,
        "controller": inputs.controller,
        "outcome": outcome,
        "outcome_reason": reason,
        "touchdown": touchdown_section(inputs.verdict),
        "flight": flight_section(inputs),
        "tracking": tracking_section(inputs),
        "loop": loop_section(inputs.fsw_summary),
        "solver": solver_section(inputs.fsw_summary),
        "link": link_section(inputs),
        "wall_time_s": inputs.wall_time_s,
        "gcs_cpu_s": inputs.gcs_cpu_s,
        "realtime_factor": rtf,
        "negative_answers": inputs.negative_answers,
    }


def json_safe(value: Any) -> Any:
    """NaN and infinities become null: JSON has no such numbers, and a reader must not choke on them."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def write_report(path: Path, report: Mapping[str, Any]) -> None:
    """Atomically: a reader never sees half a report, even if the run is killed while writing."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(json_safe(report), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
