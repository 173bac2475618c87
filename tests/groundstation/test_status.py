"""The status line is drawn on a terminal only; the summary names the outcome and the run directory."""

from __future__ import annotations

import io

from booster.protocol import FlightMode
from groundstation.status import StatusLine, status_text, summary_text
from groundstation.telemetry import FlightState, ModeChange


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_quiet_when_not_a_terminal_and_throttled_on_one() -> None:
    pipe = io.StringIO()
    StatusLine(pipe).update(0.0, "x")
    assert pipe.getvalue() == ""
    tty = Tty()
    line = StatusLine(tty)
    line.update(0.0, "first")
    line.update(0.05, "too soon")  # within REFRESH_S: not redrawn
    line.update(1.0, "second")
    assert tty.getvalue() == "\rfirst\rsecond"
    line.clear()
    assert tty.getvalue().endswith("\r")


def test_status_and_summary_say_what_a_person_needs() -> None:
    state = FlightState(t_s=12.0, mode=FlightMode.LANDING_BURN, armed=True)
    state.modes.append(ModeChange(0.0, FlightMode.LANDING_BURN, None))
    state.latest.update({"altitude/estimated_m": 1234.5, "speed/total_m_s": 88.0})
    state.named["prop_kg"] = 5000.0
    text = status_text(state, 6.5)
    for part in ("LANDING_BURN", "ARMED", "alt    1234.5 m", "speed    88.0 m/s", "propellant     5000 kg", "6.5x"):
        assert part in text, part
    report = {
        "mission": "m",
        "outcome": "crashed",
        "outcome_reason": "too fast",
        "touchdown": {"time_s": 30.0, "vertical_speed_m_s": 5.0, "horizontal_speed_m_s": 0.5, "tilt_deg": 1.0,
                      "miss_distance_m": 3.0, "propellant_remaining_kg": 900.0},
        "flight": {"modes": [{"mode": "COAST"}, {"mode": "SAFED"}], "max_dynamic_pressure_pa": 1e4, "max_mach": 2.0},
        "wall_time_s": 10.0,
        "realtime_factor": 3.0,
        "negative_answers": ["ARM DENIED: no"],
    }  # fmt: skip
    summary = summary_text(report, "runs/x")
    for part in ("m: CRASHED (too fast)", "vertical 5.00 m/s", "COAST > SAFED", "refused: ARM DENIED", "runs/x"):
        assert part in summary, part
