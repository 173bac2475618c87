"""`truth.csv` (one row per FSW frame, the last at the touchdown instant) and `touchdown.json`."""

from __future__ import annotations

import json
import math
from pathlib import Path

from booster.csv_rows import NumericCsv
from booster.frames import euler_rad_from_quat
from plant import dynamics as dx
from plant.simulation import TruthSample
from plant.touchdown import Touchdown

COLUMNS = (
    "t_s",
    "time_usec",  # the plant clock of the frame (HIL time_usec), for joining with the FSW's logs
    "pos_n_m",
    "pos_e_m",
    "pos_d_m",
    "alt_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "speed_m_s",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "mass_kg",
    "x_cm_m",
    "alpha_deg",
    "beta_deg",
    "airspeed_m_s",
    "mach",
    "air_density_kg_m3",
    "gravity_m_s2",
    "dynamic_pressure_pa",
    "axial_load_g",
    "thrust_n",
    "engines_lit",
    "throttle",
    "gimbal_pitch_deg",
    "gimbal_yaw_deg",
    "fin1_deg",
    "fin2_deg",
    "fin3_deg",
    "fin4_deg",
    "fins_deployed",
    "legs_deployed",
    "wind_n_m_s",
    "wind_e_m_s",
    "wind_d_m_s",
)


def truth_row(sample: TruthSample) -> tuple[float, ...]:
    y = sample.state
    loads = sample.loads
    a = sample.actuators
    q = (y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z])
    roll, _, yaw = euler_rad_from_quat(q)
    deg = math.degrees
    return (
        sample.t_s,
        sample.time_usec,
        y[dx.POS_N],
        y[dx.POS_E],
        y[dx.POS_D],
        -y[dx.POS_D],
        y[dx.VEL_N],
        y[dx.VEL_E],
        y[dx.VEL_D],
        math.sqrt(y[dx.VEL_N] ** 2 + y[dx.VEL_E] ** 2 + y[dx.VEL_D] ** 2),
        *q,
        y[dx.RATE_P],
        y[dx.RATE_Q],
        y[dx.RATE_R],
        deg(roll),
        deg(sample.pitch_rad),
        deg(yaw),
        y[dx.MASS],
        loads.x_cm_m,
        deg(loads.alpha_rad),
        deg(loads.beta_rad),
        loads.airspeed_m_s,
        loads.mach,
        loads.air.density_kg_m3,
        loads.gravity_m_s2,
        loads.dynamic_pressure_pa,
        loads.specific_force_b_m_s2[0] / dx.G0_M_S2,
        sample.thrust_n,
        a.engines_lit,
        a.throttle,
        deg(a.gimbal_pitch_rad),
        deg(a.gimbal_yaw_rad),
        *(deg(f) for f in a.fins_rad),
        a.fins_deployed,
        a.legs_deployed,
        *sample.wind_ned_m_s,
    )


_CSV = NumericCsv(COLUMNS, precision=10)


class TruthLog:
    """Collects the rows in memory (a 600 s flight at 100 Hz is 60k rows) and writes them once. `eager`: each row
    is formatted as it comes, for the HIL server, which appends while it waits for the FSW's answer, where the
    formatting costs nothing (at the end it took half a second of the run); otherwise at `write`, for runs that
    may never write (in process)."""

    def __init__(self, eager: bool = False) -> None:
        self._eager = eager
        self._rows: list[tuple[float, ...]] = []
        self._lines: list[str] = []

    def append(self, sample: TruthSample) -> None:
        if sample.actuators.separated:
            row = truth_row(sample)
            if self._eager:
                self._lines.append(_CSV.line(row))
            else:
                self._rows.append(row)

    def write(self, path: Path) -> None:
        _CSV.write(path, self._lines if self._eager else map(_CSV.line, self._rows))


def write_touchdown(
    path: Path, touchdown: Touchdown | None, outcome: str, reason: str, mission: str, seed: int
) -> None:
    """The plant's verdict. Without a touchdown (time limit, lost FSW) the figures are null."""
    body: dict[str, object] = {"mission": mission, "seed": seed, "outcome": outcome, "outcome_reason": reason}
    if touchdown is not None:
        figures = touchdown.as_dict()
        body["outcome"] = figures.pop("outcome")
        body["outcome_reason"] = figures.pop("outcome_reason")
        body["touchdown"] = figures
    else:
        body["touchdown"] = None
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(body, indent=2) + "\n", encoding="utf-8")
