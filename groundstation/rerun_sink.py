"""Telemetry into rerun: the 3-D scene, the time series, the mode and STATUSTEXT log, and the blueprint.

Everything is logged on one timeline, `vehicle_time` (the plant clock the FSW stamps its telemetry with, the
same clock as truth.csv's `time_usec`), so the truth logged from the plant's file at the end lines up with
the estimate streamed live. Scalars are buffered and sent as columns (`send_columns`) a few times a second:
one call per series per batch instead of one per sample keeps the ground station's cost per message small.
Frames: the world is NED (rerun's FRD view coordinates), the booster's body frame is x nose, z down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from booster.csv_rows import complete_rows
from booster.link import MavMessage, mavlink
from booster.mission import Mission
from groundstation.telemetry import Event, FlightState, ModeChange, Text, series_of, vehicle_time_s

TIMELINE = "vehicle_time"
FLUSH_ROWS = 400  # samples buffered per series before they are sent
TRAJECTORY_EVERY_S = 1.0  # vehicle seconds between re-logs of the growing estimated trajectory
VIEWER_PORT = 9876  # rerun's default viewer port, for --viewer

# Time-series panels: (title, entity origin under series/)
PANELS = (
    ("altitude (m)", "altitude"),
    ("speeds (m/s)", "speed"),
    ("pitch and setpoint (deg)", "pitch"),
    ("Mach", "mach"),
    ("dynamic pressure (Pa)", "qbar"),
    ("throttle and thrust", "throttle"),
    ("gimbal (normalised)", "gimbal"),
    ("grid fins (normalised)", "fins"),
    ("cold gas (normalised)", "cold_gas"),
    ("propellant (kg)", "propellant"),
    ("estimator innovations", "estimator"),
    ("loop timing", "loop"),
    ("attitude and body rates (deg, deg/s)", "attitude"),
    ("predicted miss (m)", "guidance"),
    ("unallocated pitch moment (N m)", "allocation"),
    ("wind estimate (m/s)", "wind"),
    ("landing burn: push and lean (m/s^2)", "sideways"),
)

_SEVERITY_LEVEL = {
    mavlink.MAV_SEVERITY_EMERGENCY: rr.TextLogLevel.CRITICAL,
    mavlink.MAV_SEVERITY_ALERT: rr.TextLogLevel.CRITICAL,
    mavlink.MAV_SEVERITY_CRITICAL: rr.TextLogLevel.CRITICAL,
    mavlink.MAV_SEVERITY_ERROR: rr.TextLogLevel.ERROR,
    mavlink.MAV_SEVERITY_WARNING: rr.TextLogLevel.WARN,
    mavlink.MAV_SEVERITY_NOTICE: rr.TextLogLevel.INFO,
    mavlink.MAV_SEVERITY_INFO: rr.TextLogLevel.INFO,
    mavlink.MAV_SEVERITY_DEBUG: rr.TextLogLevel.DEBUG,
}


def blueprint() -> rrb.Blueprint:
    """3-D trajectory and the booster's attitude on the left with the event log; the time series on the right."""
    series = [rrb.TimeSeriesView(origin=f"series/{origin}", name=title) for title, origin in PANELS]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="trajectory (NED): estimate, truth, target"),
                rrb.Spatial3DView(origin="world/booster", name="booster attitude (estimate)"),
                rrb.TextLogView(origin="log", name="modes and STATUSTEXT"),
                row_shares=[3, 2, 2],
            ),
            rrb.Grid(*series, grid_columns=3),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


@dataclass(frozen=True, slots=True)
class BoosterShape:
    length_m: float
    radius_m: float
    x_cm_m: float  # centre of mass from the base
    leg_radius_m: float
    fin_x_m: float  # grid fins from the base
    fin_arm_m: float


def booster_shape(mission: Mission) -> BoosterShape:
    v = mission.vehicle
    return BoosterShape(
        length_m=v.length_m,
        radius_m=v.diameter_m / 2.0,
        x_cm_m=v.x_cm_full_m,
        leg_radius_m=v.legs.footprint_radius_m,
        fin_x_m=v.grid_fins.x_m,
        fin_arm_m=v.grid_fins.radial_arm_m,
    )


def _log_body(rec: rr.RecordingStream, shape: BoosterShape) -> None:
    """A recognisable first stage in its body frame (x to the nose): white tank, black interstage, four grid
    fins near the top, four legs at the base."""
    base = -shape.x_cm_m
    tank = shape.length_m * 0.9
    along_x = rr.RotationAxisAngle(axis=(0.0, 1.0, 0.0), degrees=90.0)  # the cylinder's z axis onto body x
    rec.log(
        "world/booster/body",
        rr.Cylinders3D(
            lengths=[tank, shape.length_m - tank],
            radii=[shape.radius_m, shape.radius_m],
            centers=[(base + tank / 2.0, 0.0, 0.0), (base + tank + (shape.length_m - tank) / 2.0, 0.0, 0.0)],
            rotation_axis_angles=[along_x, along_x],
            colors=[(235, 235, 235), (30, 30, 30)],
            fill_mode=rr.components.FillMode.Solid,
        ),
        static=True,
    )
    fin_x = base + shape.fin_x_m
    fins = [(fin_x, shape.fin_arm_m * c, shape.fin_arm_m * s) for c, s in ((0, 1), (0, -1), (1, 0), (-1, 0))]
    rec.log(
        "world/booster/grid_fins",
        rr.Boxes3D(centers=fins, half_sizes=[(0.75, 0.8, 0.8)] * 4, colors=[(90, 90, 90)], fill_mode="solid"),
        static=True,
    )
    r, foot = shape.radius_m, shape.leg_radius_m
    sides = ((0, 1), (0, -1), (1, 0), (-1, 0))
    legs = [[(base + 8.0, r * c, r * s), (base - 1.0, foot * c, foot * s)] for c, s in sides]
    rec.log("world/booster/legs", rr.LineStrips3D(legs, radii=0.25, colors=[(60, 60, 60)]), static=True)
    rec.log("world/booster/axes", rr.TransformAxes3D(axis_length=shape.length_m * 0.6), static=True)


def _log_target(rec: rr.RecordingStream, mission: Mission) -> None:
    angles = np.linspace(0.0, 2.0 * math.pi, 73)
    circles = [
        np.column_stack((r * np.cos(angles), r * np.sin(angles), np.zeros_like(angles)))
        for r in (mission.target.accuracy_radius_m, mission.target.deck_radius_m)
    ]
    rec.log(
        "world/target",
        rr.LineStrips3D(circles, colors=[(0, 200, 0), (0, 120, 255)], labels=["accuracy", mission.target.name]),
        static=True,
    )


class RerunSink:
    """A listener of `GroundStation`: buffers telemetry and sends it to the recording's sinks."""

    def __init__(self, rec: rr.RecordingStream, mission: Mission) -> None:
        self.rec = rec
        self._series: dict[str, tuple[list[float], list[float]]] = {}
        self._pose_t: list[float] = []
        self._pose_pos: list[tuple[float, float, float]] = []
        self._pose_q: list[tuple[float, float, float, float]] = []  # xyzw, rerun's order
        self._position: tuple[float, float, float] | None = None
        self._trajectory: list[tuple[float, float, float]] = []
        self._trajectory_logged_t = -math.inf
        self._last_t = 0.0
        self._dry_mass_kg = mission.vehicle.dry_mass_kg
        rec.log("world", rr.ViewCoordinates.FRD, static=True)  # NED: x north (forward), y east, z down
        _log_body(rec, booster_shape(mission))
        _log_target(rec, mission)

    # --- listener ---------------------------------------------------------------------------------------
    def on_message(self, message: MavMessage, state: FlightState) -> None:
        t = vehicle_time_s(message)
        t = state.t_s if t is None else t
        self._last_t = max(self._last_t, t)
        for path, value in series_of(message):
            times, values = self._series.setdefault(path, ([], []))
            times.append(t)
            values.append(value)
            if len(times) >= FLUSH_ROWS:
                self._send_series(path)
        kind = message.get_type()
        if kind == "LOCAL_POSITION_NED":
            self._position = (float(message.x), float(message.y), float(message.z))
            self._trajectory.append(self._position)
            if t - self._trajectory_logged_t >= TRAJECTORY_EVERY_S:
                self._log_trajectory(t)
        elif kind == "ATTITUDE_QUATERNION" and self._position is not None:
            self._pose_t.append(t)
            self._pose_pos.append(self._position)
            self._pose_q.append((float(message.q2), float(message.q3), float(message.q4), float(message.q1)))
            if len(self._pose_t) >= FLUSH_ROWS:
                self._send_pose()

    def on_event(self, event: Event) -> None:
        self.rec.set_time(TIMELINE, duration=event.t_s)
        if isinstance(event, ModeChange):
            came_from = event.previous.name if event.previous is not None else "(none)"
            self.rec.log("log/modes", rr.TextLog(f"mode {event.mode.name} (from {came_from})", level="MODE"))
        elif isinstance(event, Text):
            level = _SEVERITY_LEVEL.get(event.severity, rr.TextLogLevel.INFO)
            self.rec.log("log/statustext", rr.TextLog(event.text, level=level))

    # --- sending ------------------------------------------------------------------------------------------
    def _send_series(self, path: str) -> None:
        times, values = self._series[path]
        if not times:
            return
        self.rec.send_columns(
            f"series/{path}",
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times))],
            columns=rr.Scalars.columns(scalars=np.asarray(values)),
        )
        times.clear()
        values.clear()

    def _send_pose(self) -> None:
        if not self._pose_t:
            return
        self.rec.send_columns(
            "world/booster",
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(self._pose_t))],
            columns=rr.Transform3D.columns(translation=np.asarray(self._pose_pos), quaternion=np.asarray(self._pose_q)),
        )
        self._pose_t.clear()
        self._pose_pos.clear()
        self._pose_q.clear()

    def _log_trajectory(self, t: float) -> None:
        self._trajectory_logged_t = t
        if len(self._trajectory) < 2:
            return
        self.rec.set_time(TIMELINE, duration=t)
        self.rec.log(
            "world/trajectory/estimated", rr.LineStrips3D([self._trajectory], colors=[(255, 140, 0)], radii=5.0)
        )

    def flush(self) -> None:
        for path in self._series:
            self._send_series(path)
        self._send_pose()

    # --- truth, from the plant's file -------------------------------------------------------------------
    def log_truth(self, truth_csv: Path) -> int:
        """The plant's truth.csv: the true trajectory and the true altitude, speeds, pitch, Mach and dynamic
        pressure beside the estimates. Returns the rows logged."""
        with truth_csv.open(encoding="utf-8") as handle:
            rows = list(complete_rows(handle))
        if not rows:
            return 0
        t = np.array([int(r["time_usec"]) for r in rows], dtype=np.float64) * 1e-6

        def column(name: str) -> np.ndarray:
            return np.array([float(r[name]) for r in rows])

        index = [rr.TimeColumn(TIMELINE, duration=t)]
        vn, ve, vd = column("vel_n_m_s"), column("vel_e_m_s"), column("vel_d_m_s")
        series = {
            "altitude/true_m": column("alt_m"),
            "speed/true_descent_m_s": vd,
            "speed/true_horizontal_m_s": np.hypot(vn, ve),
            "pitch/true_deg": column("pitch_deg"),
            "mach/true": column("mach"),
            "qbar/true_pa": column("dynamic_pressure_pa"),
            "propellant/true_kg": column("mass_kg") - self._dry_mass_kg,  # truth.csv keeps the whole mass
        }
        for path, values in series.items():
            self.rec.send_columns(f"series/{path}", indexes=index, columns=rr.Scalars.columns(scalars=values))
        positions = np.column_stack((column("pos_n_m"), column("pos_e_m"), column("pos_d_m")))
        step = max(1, len(positions) // 5000)  # a line of a few thousand points draws the same and costs less
        true_line = rr.LineStrips3D([positions[::step]], colors=[(0, 160, 255)], radii=5.0)
        self.rec.log("world/trajectory/true", true_line, static=True)
        return len(rows)

    def close(self) -> None:
        """Send what is buffered, with the whole estimated trajectory at the last time heard."""
        self.flush()
        self._log_trajectory(self._last_t)
        self.rec.flush()


def open_recording(rrd_path: Path | None, *, viewer: bool, connect_url: str | None, name: str) -> rr.RecordingStream:
    """A recording saved to `rrd_path` (when given), and also streamed to a spawned viewer or to `connect_url`."""
    rec = rr.RecordingStream("booster-sitl", recording_id=None)
    rec.send_recording_name(name)
    sinks: list[rr.FileSink | rr.GrpcSink] = []
    if rrd_path is not None:
        sinks.append(rr.FileSink(str(rrd_path)))
    if viewer:
        rr.spawn(port=VIEWER_PORT, connect=False, hide_welcome_screen=True)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"))
    elif connect_url is not None:
        sinks.append(rr.GrpcSink(connect_url))
    rec.set_sinks(*sinks, default_blueprint=blueprint())
    return rec
