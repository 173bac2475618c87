"""The FSW's logged estimate (nav.csv) against the plant's truth (truth.csv), joined on the frame's time_usec.

Post-flight scoring only: the ground station may read the plant's truth file, the FSW never does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from booster.csv_rows import complete_rows

SIGMA_COLUMNS = ("sig_n_m", "sig_e_m", "sig_d_m", "sig_vn_m_s", "sig_ve_m_s", "sig_vd_m_s")


@dataclass(frozen=True, slots=True)
class NavErrors:
    samples: int
    position_max_m: float
    velocity_max_m_s: float
    attitude_max_deg: float
    nees_mean: float  # position + velocity, diagonal covariance: 6 for a consistent filter


def nav_errors(nav_csv: Path, truth_csv: Path) -> NavErrors:
    with nav_csv.open() as handle:
        nav = {int(r["time_usec"]): r for r in complete_rows(handle)}
    with truth_csv.open() as handle:
        truth = {int(r["time_usec"]): r for r in complete_rows(handle)}
    pos, vel, att, nees = [], [], [], []
    for key, row in nav.items():
        t = truth.get(key)
        if t is None:
            continue
        dp = np.array([float(row[f"est_{a}_m"]) - float(t[f"pos_{a}_m"]) for a in "ned"])
        dv = np.array([float(row[f"est_v{a}_m_s"]) - float(t[f"vel_{a}_m_s"]) for a in "ned"])
        q_est = np.array([float(row[f"est_q{c}"]) for c in "wxyz"])
        q_true = np.array([float(t[f"q_{c}"]) for c in "wxyz"])
        sigma = np.array([float(row[c]) for c in SIGMA_COLUMNS])
        pos.append(float(np.linalg.norm(dp)))
        vel.append(float(np.linalg.norm(dv)))
        att.append(2.0 * math.degrees(math.acos(min(1.0, abs(float(q_est @ q_true))))))
        nees.append(float(np.sum((np.concatenate((dp, dv)) / sigma) ** 2)))
    if not pos:
        return NavErrors(0, math.nan, math.nan, math.nan, math.nan)
    return NavErrors(len(pos), max(pos), max(vel), max(att), float(np.mean(nees)))
