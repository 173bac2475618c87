"""booster.csv_rows writes the bytes csv.writer writes, one %-format per row instead of a call per value."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from booster.csv_rows import NumericCsv, complete_rows
from booster.protocol import validate_controls
from groundstation.nav_check import SIGMA_COLUMNS, nav_errors
from plant.actuators import ActuatorCommand
from plant.simulation import Plant
from plant.truth_log import TruthLog
from tests.conftest import make_mission
from tests.plant.hil_peer import SEPARATE_ONLY

CELL = st.one_of(
    st.floats(width=64),  # NaN, infinities, signed zeros, subnormals included
    st.floats(width=64).map(np.float64),  # the plant's state values are numpy scalars
    st.integers(min_value=-(2**63), max_value=2**64),
    st.booleans(),
    st.none(),  # csv.writer writes it empty
    st.text(alphabet=st.sampled_from('ab,"\n 1.'), max_size=5),  # may need quoting
)


def _csv_writer_bytes(columns: list[str], rows: list[list[object]], precision: int) -> str:
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(columns)
    for row in rows:
        writer.writerow(format(v, f".{precision}g") if isinstance(v, float) else v for v in row)
    return buffer.getvalue()


@given(st.lists(st.lists(CELL, min_size=0, max_size=6), max_size=8), st.sampled_from([9, 10]))
def test_lines_are_csv_writers_to_the_byte(rows: list[list[object]], precision: int) -> None:
    table = NumericCsv(["a", "b"], precision)
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerow(table.columns)
    for row in rows:
        buffer.write(table.line(row))
    assert buffer.getvalue() == _csv_writer_bytes(["a", "b"], rows, precision)


def test_a_file_holds_the_header_and_the_lines(tmp_path: Path) -> None:
    table = NumericCsv(["t_s", "n"], 10)
    rows = [(0.1, 1), (1.0 / 3.0, 2), (float("nan"), -3)]
    path = tmp_path / "deep" / "t.csv"
    table.write(path, (table.line(r) for r in rows))
    assert path.read_bytes() == b"t_s,n\r\n0.1,1\r\n0.3333333333,2\r\nnan,-3\r\n"


def test_the_truth_log_writes_the_same_file_formatted_as_it_goes_or_at_the_end(tmp_path: Path) -> None:
    """The HIL server's log formats each row as it comes (in its lockstep wait), the in-process one at `write`:
    the same truth.csv either way, and only the separated frames in it."""
    plant = Plant(make_mission("terminal_descent"), 3)
    separate = ActuatorCommand.from_controls(validate_controls(SEPARATE_ONLY, ideal_wrench=False), plant.scaling, False)
    eager, lazy = TruthLog(eager=True), TruthLog()
    out = plant.observe()
    for _ in range(30):
        for log in (eager, lazy):
            log.append(out.truth)
        out = plant.step_frame(separate)
    eager.write(tmp_path / "eager.csv")
    lazy.write(tmp_path / "lazy.csv")
    text = (tmp_path / "eager.csv").read_bytes()
    assert text == (tmp_path / "lazy.csv").read_bytes()
    assert text.count(b"\r\n") == 1 + 29  # the header and the frames after the first (attached) one


def test_complete_rows_leaves_out_a_row_cut_short_and_one_with_fields_past_the_header() -> None:
    table = "a,b,c\r\n1,2,3\r\n4,5\r\n6,7,8,9\r\n10,11,12\r\n"
    rows = list(complete_rows(io.StringIO(table, newline="")))
    assert rows == [{"a": "1", "b": "2", "c": "3"}, {"a": "10", "b": "11", "c": "12"}]
    assert len(list(csv.DictReader(io.StringIO(table, newline="")))) == 4  # what it would have read


def test_the_estimator_is_scored_on_the_whole_rows_of_a_nav_log_whose_last_row_was_cut_short(tmp_path: Path) -> None:
    """A FSW stopped while it wrote its last row (what a Ctrl-C once did): its missing fields were None, and
    float(None) raised out of the report, which was then never written."""
    est = ("time_usec", "est_n_m", "est_e_m", "est_d_m", "est_vn_m_s", "est_ve_m_s", "est_vd_m_s")
    quat = ("est_qw", "est_qx", "est_qy", "est_qz")
    nav_columns = (*est, *quat, *SIGMA_COLUMNS)
    truth_columns = ("time_usec", "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")
    truth_columns += ("q_w", "q_x", "q_y", "q_z")
    with (tmp_path / "nav.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(nav_columns)
        writer.writerow((10_000, 3.0, 4.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, *(1.0,) * 6))
        writer.writerow((20_000, 3.0, 4.0))  # cut short
    with (tmp_path / "truth.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(truth_columns)
        for time_usec in (10_000, 20_000):
            writer.writerow((time_usec, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    errors = nav_errors(tmp_path / "nav.csv", tmp_path / "truth.csv")
    assert errors.samples == 1
    assert errors.position_max_m == 5.0  # the 3-4-5 triangle, exactly
    assert errors.nees_mean == 25.0  # (3^2 + 4^2) / 1^2
