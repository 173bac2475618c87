"""`booster compare`: a shortened run writes its rows, table and plots; bad input exits 2 and says why."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from booster.cli import EXIT_OK, EXIT_USAGE, main
from tests.conftest import MISSIONS

THESIS = MISSIONS / "thesis_pitch.yaml"
# 8 s of flight with fast ramps: enough for a pitch error, a disturbance difference and MPC solves.
SHORT = ("--set", "simulation.time_limit_s=8", "--set", "fsw.parameters.TP_RATE_UP=5")
ROW_FIELDS = {
    "controller",
    "settings",
    "disturbance_n_m",
    "pitch_error_mean_deg",
    "pitch_error_max_deg",
    "max_diff_from_undisturbed_deg",
    "outcome",
    "touchdown_vertical_speed_m_s",
    "touchdown_horizontal_speed_m_s",
    "touchdown_tilt_deg",
    "miss_distance_m",
    "flight_time_s",
    "propellant_used_kg",
    "mpc_solve_p50_ms",
    "mpc_solve_p99_ms",
    "mpc_solve_max_ms",
    "mpc_fallbacks",
}


def test_a_short_compare_writes_every_row_the_table_and_the_plots(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", str(THESIS), "--disturbance", "1e5", *SHORT, "--out", str(out)]) == EXIT_OK
    rows = json.loads((out / "compare.json").read_text(encoding="utf-8"))
    keys = [(r["controller"], r["settings"], r["disturbance_n_m"]) for r in rows]
    assert keys == [(c, s, d) for c in ("pid", "mpc") for s in ("thesis", "ours") for d in (0.0, 1e5)]
    for r in rows:
        assert set(r) == ROW_FIELDS
        assert r["outcome"] == "timeout"  # 8 s: no touchdown, so its figures are null, never made up
        assert r["touchdown_vertical_speed_m_s"] is None
        assert r["propellant_used_kg"] is None  # ideal forces burn nothing
        assert math.isfinite(r["pitch_error_mean_deg"]) and r["pitch_error_max_deg"] >= r["pitch_error_mean_deg"]
        if r["disturbance_n_m"] == 0.0:
            assert r["max_diff_from_undisturbed_deg"] is None
        else:
            assert r["max_diff_from_undisturbed_deg"] > 0.0  # 1e5 N m moves every controller a little
        if r["controller"] == "mpc":
            assert 0.0 < r["mpc_solve_p50_ms"] <= r["mpc_solve_p99_ms"] <= r["mpc_solve_max_ms"]
        else:
            assert r["mpc_solve_p50_ms"] is None and r["mpc_fallbacks"] is None
    table = (out / "compare.md").read_text(encoding="utf-8")
    assert table.count("\n| pid |") == 4 and table.count("\n| mpc |") == 4
    for name in ("pitch_tracking", "disturbed_pid_thesis", "disturbed_pid_ours", "disturbed_mpc_thesis"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--controllers", "pid,lqr"], "lqr"),
        (["--controllers", ","], "unknown controller"),
        (["--disturbance", "nan"], "must be finite"),
        (["--disturbance", "inf"], "must be finite"),
    ],
)
def test_bad_input_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], named: str
) -> None:
    assert main(["compare", str(THESIS), *args, "--out", str(tmp_path)]) == EXIT_USAGE
    assert named in capsys.readouterr().err
    assert not (tmp_path / "compare.json").exists()


def test_a_missing_mission_exits_2_naming_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere.yaml"
    assert main(["compare", str(missing), "--out", str(tmp_path / "cmp")]) == EXIT_USAGE
    assert "nowhere.yaml" in capsys.readouterr().err


def test_a_disturbance_that_is_not_a_number_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", str(THESIS), "--disturbance", "big", "--out", str(tmp_path)])
    assert exit_info.value.code == EXIT_USAGE
    assert "big" in capsys.readouterr().err
