"""`booster compare`: the thesis's PID-against-MPC experiment (section 6) as one command.

Each controller flies with each of its settings (`thesis`, `ours`: fsw/thesis_pitch.py SETTINGS), undisturbed
and under each constant body-y disturbance moment, in lockstep in one process (experiments/inprocess.py: the
same MAVLink bytes as UDP, deterministic for a seed). The figures come from the plant's truth against the FSW's
setpoint, frame by frame:

- ideal_wrench missions: the pitch error is |setpoint - pitch|, the thesis's pitch of the true attitude against
  the profile's setpoint, over every frame from separation to touchdown;
- full-actuator missions: the pointing error, the angle between the true stage axis and the axis the guidance
  asked for, over the frames of the entry burn, the aerodynamic descent and the landing burn (the flip's
  setpoint is a step by design). The thesis's settings are defined for the ideal_wrench set-up only, so full
  missions fly `ours` (the parameter defaults) alone.

max_diff_from_undisturbed_deg: the largest |pitch - pitch of the undisturbed flight| frame by frame over the
frames both flew (the thesis's figures 36-37 and 41-42). Everything but the solve times (wall clock) is
reproducible bit for bit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from booster.frames import body_x_ned
from booster.mission import Mission, MissionError, parse_mission, read_mission_yaml
from booster.protocol import FlightMode
from experiments.inprocess import fly_inprocess
from fsw.executive import Executive
from fsw.thesis_pitch import SETTINGS
from plant import dynamics as dx
from plant.simulation import FrameOutput

CONTROLLERS = ("pid", "mpc")
DEFAULT_DISTURBANCES_N_M = (1.0e4, 1.0e5, 1.0e6)
POINTING_MODES = frozenset({FlightMode.ENTRY_BURN, FlightMode.AERO_DESCENT, FlightMode.LANDING_BURN})
RAMP_ZOOM_HALF_S = 8.0  # the zoom panels show this much either side of each corner of the profile


class CompareError(ValueError):
    """Bad input to `booster compare`: the message names what is wrong."""


@dataclass(frozen=True, slots=True)
class FlightSpec:
    controller: str
    settings: str
    disturbance_n_m: float


@dataclass(slots=True)
class Trace:
    """One flight's frames from separation on: truth pitch, setpoint, the error scored, and its ending."""

    spec: FlightSpec
    t_s: list[float] = field(default_factory=list)
    pitch_deg: list[float] = field(default_factory=list)
    setpoint_deg: list[float] = field(default_factory=list)
    error_deg: list[float] = field(default_factory=list)  # only the frames that are scored
    corners_s: tuple[float, ...] = ()
    touchdown: dict[str, Any] | None = None
    outcome: str = "timeout"
    propellant_used_kg: float | None = None
    solve_ms: list[float] = field(default_factory=list)
    mpc_fallbacks: int = 0


def wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


def parse_controllers(text: str) -> tuple[str, ...]:
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    unknown = [name for name in names if name not in CONTROLLERS]
    if unknown or not names:
        raise CompareError(f"--controllers {text!r}: unknown controller {unknown or text!r}; choose from {CONTROLLERS}")
    return tuple(dict.fromkeys(names))


def check_disturbances(values: Sequence[float]) -> tuple[float, ...]:
    for value in values:
        if not math.isfinite(value):
            raise CompareError(f"--disturbance {value}: the disturbance moment must be finite (N m)")
    return tuple(float(v) for v in values)


def settings_for(mission: Mission, controller: str) -> tuple[str, ...]:
    return ("thesis", "ours") if mission.vehicle.actuators == "ideal_wrench" else ("ours",)


def load_raw(path: Path) -> dict[str, Any]:
    data = read_mission_yaml(path)
    if not isinstance(data, dict):
        raise MissionError(f"{path}: the top level must be a mapping")
    return data


def flight_mission(raw: dict[str, Any], source: str, spec: FlightSpec, overrides: tuple[str, ...]) -> Mission:
    """The mission file with the flight's controller, settings and disturbance, then the user's --set."""
    data = json.loads(json.dumps(raw))  # a deep copy of plain YAML data
    fsw = data.setdefault("fsw", {})
    fsw["controller"] = spec.controller
    is_wrench = data.get("vehicle", {}).get("actuators") == "ideal_wrench"
    if is_wrench:
        fsw.setdefault("parameters", {}).update(SETTINGS[spec.controller][spec.settings])
    data.setdefault("environment", {})["disturbance_moment_b_n_m"] = [0.0, spec.disturbance_n_m, 0.0]
    return parse_mission(data, source, overrides)


def fly(mission: Mission, spec: FlightSpec, seed: int) -> Trace:
    trace = Trace(spec)
    wrench = mission.vehicle.actuators == "ideal_wrench"

    def record(out: FrameOutput, executive: Executive) -> None:
        fsw = executive.fsw
        if not fsw.separated or not out.truth.actuators.separated:
            return
        setpoint = fsw.pitch_setpoint_deg()
        if trace.setpoint_deg:  # unwrapped: a setpoint through 180 deg goes on to 181, not to -179
            setpoint = trace.setpoint_deg[-1] + wrap_deg(setpoint - trace.setpoint_deg[-1])
        # Kept within 180 deg of the setpoint: a stage a little past 180 deg is at 180.1, not at -179.9.
        pitch = setpoint + wrap_deg(math.degrees(out.truth.pitch_rad) - setpoint)
        trace.t_s.append(out.truth.t_s)
        trace.pitch_deg.append(pitch)
        trace.setpoint_deg.append(setpoint)
        if wrench:
            trace.error_deg.append(abs(pitch - setpoint))
            return
        guidance = fsw.out.guidance
        if guidance is None or fsw.sequencer.mode not in POINTING_MODES:
            return
        y = out.truth.state
        axis = np.array(body_x_ned((y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z])))
        wanted = np.array(guidance.x_des_ned)
        cos = float(axis @ wanted) / max(float(np.linalg.norm(wanted)), 1e-12)
        trace.error_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, cos)))))

    run = fly_inprocess(mission, seed, on_frame=record)
    fsw = run.executive.fsw
    profile = getattr(fsw, "profile", None)
    if profile is not None:
        trace.corners_s = profile.corners_s
    if run.touchdown is not None:
        trace.touchdown = run.touchdown.as_dict()
        trace.outcome = run.touchdown.outcome
    if not wrench:
        trace.propellant_used_kg = mission.initial_state.mass_kg - run.plant.state[dx.MASS]
    trace.solve_ms = [s * 1e3 for s in fsw.mpc_solve_times_s]
    trace.mpc_fallbacks = fsw.mpc.fallbacks if fsw.mpc is not None else 0
    return trace


def max_difference_deg(trace: Trace, reference: Trace) -> float:
    n = min(len(trace.pitch_deg), len(reference.pitch_deg))
    if n == 0:
        return math.nan
    a = np.asarray(trace.pitch_deg[:n]) - np.asarray(reference.pitch_deg[:n])
    return float(np.max(np.abs((a + 180.0) % 360.0 - 180.0)))


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def row(trace: Trace, reference: Trace | None) -> dict[str, Any]:
    errors = trace.error_deg
    td = trace.touchdown or {}
    spec = trace.spec
    return {
        "controller": spec.controller,
        "settings": spec.settings,
        "disturbance_n_m": spec.disturbance_n_m,
        "pitch_error_mean_deg": float(np.mean(errors)) if errors else None,
        "pitch_error_max_deg": float(np.max(errors)) if errors else None,
        "max_diff_from_undisturbed_deg": max_difference_deg(trace, reference) if reference is not None else None,
        "outcome": trace.outcome,
        "touchdown_vertical_speed_m_s": td.get("vertical_speed_m_s"),
        "touchdown_horizontal_speed_m_s": td.get("horizontal_speed_m_s"),
        "touchdown_tilt_deg": td.get("tilt_deg"),
        "miss_distance_m": td.get("miss_distance_m"),
        "flight_time_s": td.get("time_s", trace.t_s[-1] if trace.t_s else None),
        "propellant_used_kg": trace.propellant_used_kg,  # null: the ideal forces burn nothing
        "mpc_solve_p50_ms": _percentile(trace.solve_ms, 50) if spec.controller == "mpc" else None,
        "mpc_solve_p99_ms": _percentile(trace.solve_ms, 99) if spec.controller == "mpc" else None,
        "mpc_solve_max_ms": max(trace.solve_ms) if trace.solve_ms and spec.controller == "mpc" else None,
        "mpc_fallbacks": trace.mpc_fallbacks if spec.controller == "mpc" else None,
    }


def _cell(value: Any, digits: int) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan"
        return f"{value:.{digits}f}"
    return str(value)


MARKDOWN_COLUMNS = (
    ("controller", "controller", 0),
    ("settings", "settings", 0),
    ("disturbance_n_m", "disturbance N m", 0),
    ("pitch_error_mean_deg", "pitch err mean deg", 4),
    ("pitch_error_max_deg", "pitch err max deg", 3),
    ("max_diff_from_undisturbed_deg", "max diff undisturbed deg", 4),
    ("outcome", "outcome", 0),
    ("touchdown_vertical_speed_m_s", "td v m/s", 3),
    ("touchdown_horizontal_speed_m_s", "td h m/s", 3),
    ("touchdown_tilt_deg", "td tilt deg", 3),
    ("miss_distance_m", "miss m", 2),
    ("propellant_used_kg", "propellant kg", 0),
    ("mpc_solve_p50_ms", "solve p50 ms", 3),
    ("mpc_solve_p99_ms", "solve p99 ms", 3),
    ("mpc_solve_max_ms", "solve max ms", 3),
)


def markdown(mission_name: str, seed: int, rows: list[dict[str, Any]]) -> str:
    lines = [
        f"# booster compare: {mission_name}, seed {seed}",
        "",
        "| " + " | ".join(title for _, title, _ in MARKDOWN_COLUMNS) + " |",
        "|" + "---|" * len(MARKDOWN_COLUMNS),
    ]
    for r in rows:
        cells = []
        for key, _, digits in MARKDOWN_COLUMNS:
            value = r[key]
            cells.append(f"{value:.0e}" if key == "disturbance_n_m" and value else _cell(value, digits))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "Thesis (ERRATA.md, section 6): PID mean 0.106, max 0.716 deg; MPC mean 0.078, max 0.412 deg; "
        "max difference under 1e4 N m: PID 0.148, MPC 0.003 deg; touchdown 0.09 m/s."
    )
    return "\n".join(lines) + "\n"


def plot(traces: list[Trace], out_dir: Path) -> list[Path]:
    """The thesis's figures: pitch and setpoint against time with zooms on the profile's corners (31, 40, 44-45),
    and disturbed minus undisturbed pitch against time (36-37, 41-42)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[Path] = []
    undisturbed = [t for t in traces if t.spec.disturbance_n_m == 0.0]
    corners = next((t.corners_s for t in undisturbed if t.corners_s), ())
    panels = 1 + len(corners)
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4), squeeze=False)
    for trace in undisturbed:
        label = f"{trace.spec.controller} {trace.spec.settings}"
        for ax in axes[0]:
            ax.plot(trace.t_s, trace.pitch_deg, label=label, linewidth=1.0)
    if undisturbed:
        reference = undisturbed[0]
        for ax in axes[0]:
            ax.plot(reference.t_s, reference.setpoint_deg, "k--", label="setpoint", linewidth=0.8)
    axes[0][0].set_title("pitch against setpoint (undisturbed)")
    for ax, corner in zip(axes[0][1:], corners, strict=True):
        ax.set_xlim(corner - RAMP_ZOOM_HALF_S, corner + RAMP_ZOOM_HALF_S)
        window = [
            p
            for t in undisturbed
            for s, p in zip(t.t_s, t.pitch_deg, strict=True)
            if abs(s - corner) <= RAMP_ZOOM_HALF_S
        ]
        if window:
            ax.set_ylim(min(window) - 0.5, max(window) + 0.5)
        ax.set_title(f"zoom at t = {corner:.1f} s")
    for ax in axes[0]:
        ax.set_xlabel("time since separation (s)")
        ax.set_ylabel("pitch (deg)")
        ax.grid(True, linewidth=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    path = out_dir / "pitch_tracking.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    for base in undisturbed:
        disturbed = [
            t
            for t in traces
            if t.spec.disturbance_n_m != 0.0
            and (t.spec.controller, t.spec.settings) == (base.spec.controller, base.spec.settings)
        ]
        if not disturbed:
            continue
        # One panel per level, each on its own scale: 1e4 N m moves the pitch a hundredth of what 1e6 does.
        fig, panels_d = plt.subplots(1, len(disturbed), figsize=(4.5 * len(disturbed), 3.6), squeeze=False)
        for ax, trace in zip(panels_d[0], disturbed, strict=True):
            n = min(len(trace.pitch_deg), len(base.pitch_deg))
            diff = np.asarray(trace.pitch_deg[:n]) - np.asarray(base.pitch_deg[:n])
            ax.plot(trace.t_s[:n], (diff + 180.0) % 360.0 - 180.0, linewidth=1.0)
            ax.set_title(f"{trace.spec.disturbance_n_m:.0e} N m", fontsize=9)
            ax.set_xlabel("time since separation (s)")
            ax.set_ylabel("disturbed - undisturbed pitch (deg)")
            ax.grid(True, linewidth=0.3)
        fig.suptitle(f"{base.spec.controller} {base.spec.settings}: disturbed minus undisturbed pitch")
        fig.tight_layout()
        path = out_dir / f"disturbed_{base.spec.controller}_{base.spec.settings}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def compare(
    mission_path: Path,
    controllers: tuple[str, ...],
    disturbances_n_m: tuple[float, ...],
    seed: int,
    out_dir: Path,
    overrides: tuple[str, ...] = (),
    progress: Any = None,
) -> list[dict[str, Any]]:
    """Fly every combination, write compare.json, compare.md and the PNGs; return the rows."""
    raw = load_raw(mission_path)
    source = str(mission_path)
    base = parse_mission(raw, source, overrides)  # every mission error before the first flight
    out_dir.mkdir(parents=True, exist_ok=True)
    levels = (0.0, *(d for d in disturbances_n_m if d != 0.0))
    traces: list[Trace] = []
    rows: list[dict[str, Any]] = []
    for controller in controllers:
        for settings in settings_for(base, controller):
            reference: Trace | None = None
            for level in levels:
                spec = FlightSpec(controller, settings, level)
                trace = fly(flight_mission(raw, source, spec, overrides), spec, seed)
                traces.append(trace)
                if level == 0.0:
                    reference = trace
                rows.append(row(trace, reference if level != 0.0 else None))
                if progress is not None:
                    progress(rows[-1])
    (out_dir / "compare.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    (out_dir / "compare.md").write_text(markdown(base.name, seed, rows), encoding="utf-8")
    plot(traces, out_dir)
    return rows
