"""Numeric CSV tables (truth.csv, nav.csv) formatted with one C-level format per row instead of one Python call
per value: a 270 s flight's truth.csv is 27,000 rows of 44 values, about a second with csv.writer and
f-strings, paid at the run's end. The bytes are csv.writer's: its excel dialect's \\r\\n, floats as
format(v, f".{precision}g") (the same C conversion as "%g"), integers as str.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TextIO

_LINE_END = "\r\n"  # csv.writer's default (excel) dialect


def _kind(value: object) -> str | None:
    """The %-format kind of one value, or None where csv.writer's own handling is needed (text may need
    quoting, None is written empty)."""
    if isinstance(value, float):
        return "f"
    if isinstance(value, int):
        return "i"
    return None


class NumericCsv:
    def __init__(self, columns: Sequence[str], precision: int) -> None:
        self.columns = tuple(columns)
        self._float_format = f"%.{precision}g"
        self._precision = precision
        self._formats: dict[tuple[str | None, ...], str | None] = {}

    def line(self, row: Sequence[object]) -> str:
        """One row as its CSV line, terminator included."""
        kinds = tuple(_kind(value) for value in row)
        if kinds not in self._formats:
            usable = None not in kinds
            line = ",".join(self._float_format if k == "f" else "%s" for k in kinds) + _LINE_END if usable else None
            self._formats[kinds] = line
        line = self._formats[kinds]
        if line is not None:
            return line % tuple(row)
        buffer = io.StringIO()
        csv.writer(buffer).writerow(format(v, f".{self._precision}g") if isinstance(v, float) else v for v in row)
        return buffer.getvalue()

    def write(self, path: Path, lines: Iterable[str]) -> None:
        """The header, then `lines` as `line` made them."""
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="", encoding="utf-8") as handle:
            csv.writer(handle).writerow(self.columns)
            handle.writelines(lines)


def complete_rows(handle: TextIO) -> Iterator[dict[str, str]]:
    """The rows of a table with a value under each of its header's columns, as `csv.DictReader` reads them. A
    row cut short (a process stopped while it wrote it) or with fields past the header is left out: what reads
    a run's tables reports on the whole rows instead of failing on the damaged one."""
    for row in csv.DictReader(handle):
        if None not in row and None not in row.values():
            yield row
