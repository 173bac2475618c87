"""The live status line (on a terminal only) and the short summary at the end of a run."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, TextIO

from groundstation.telemetry import FlightState

REFRESH_S = 0.2  # wall seconds between redraws


def status_text(state: FlightState, realtime_factor: float | None) -> str:
    latest = state.latest
    mode = state.mode.name if state.mode is not None else "no vehicle"
    alt = latest.get("altitude/estimated_m", math.nan)
    speed = latest.get("speed/total_m_s", math.nan)
    prop = state.named.get("prop_kg", math.nan)
    rtf = f"{realtime_factor:5.1f}x" if realtime_factor is not None else "   - "
    return (
        f"t {state.t_s:7.1f} s  {mode:<12} {'ARMED' if state.armed else 'safe '}  alt {alt:9.1f} m  "
        f"speed {speed:7.1f} m/s  propellant {prop:8.0f} kg  real-time {rtf}"
    )


class StatusLine:
    """Redrawn in place on a TTY, at most every REFRESH_S; silent when the output is not a terminal."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.enabled = stream.isatty()
        self._next_s = 0.0
        self._width = 0

    def update(self, now_s: float, text: str) -> None:
        if not self.enabled or now_s < self._next_s:
            return
        self._next_s = now_s + REFRESH_S
        self._width = max(self._width, len(text))
        self.stream.write("\r" + text.ljust(self._width))
        self.stream.flush()

    def clear(self) -> None:
        if self.enabled and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0


def _fmt(value: Any, spec: str, unit: str) -> str:
    return "-" if value is None else f"{value:{spec}} {unit}"


def summary_text(report: Mapping[str, Any], run_dir: str) -> str:
    td = report.get("touchdown") or {}
    flight = report.get("flight") or {}
    lines = [f"{report['mission']}: {report['outcome'].upper()} ({report['outcome_reason']})"]
    if td.get("time_s") is not None:
        lines.append(
            f"  touchdown at {td['time_s']:.1f} s: vertical {_fmt(td['vertical_speed_m_s'], '.2f', 'm/s')}, "
            f"horizontal {_fmt(td['horizontal_speed_m_s'], '.2f', 'm/s')}, tilt {_fmt(td['tilt_deg'], '.1f', 'deg')}, "
            f"miss {_fmt(td['miss_distance_m'], '.1f', 'm')}, "
            f"propellant {_fmt(td['propellant_remaining_kg'], '.0f', 'kg')}"
        )
    modes = " > ".join(m["mode"] for m in flight.get("modes", []))
    if modes:
        lines.append(f"  modes: {modes}")
    rtf = report.get("realtime_factor")
    lines.append(
        f"  max q {_fmt(flight.get('max_dynamic_pressure_pa'), '.0f', 'Pa')}, max Mach "
        f"{_fmt(flight.get('max_mach'), '.2f', '')}; wall {report['wall_time_s']:.1f} s"
        + (f", {rtf:.1f}x real time" if rtf is not None else "")
    )
    for answer in report.get("negative_answers", []):
        lines.append(f"  refused: {answer}")
    lines.append(f"  run directory: {run_dir}")
    return "\n".join(lines)
