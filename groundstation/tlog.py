"""`.tlog` files: every MAVLink packet, each preceded by its 64-bit big-endian UNIX time in microseconds.

The format QGroundControl and MAVProxy write, and pymavlink's `mavutil.mavlink_connection(path)` and
`mavlogdump.py` read: one packet per timestamp, so a datagram carrying several packets is logged packet by
packet, never as one blob.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

_STAMP = struct.Struct(">Q")
_BUFFER_BYTES = 1 << 16


def unix_time_us() -> int:
    return time.time_ns() // 1000


def tlog_record(packet: bytes, time_us: int) -> bytes:
    """One record: the timestamp, then the packet exactly as it went over the wire."""
    return _STAMP.pack(time_us) + packet


class TlogWriter:
    """Appends records to a file; `messages` counts what it holds."""

    def __init__(self, path: Path, clock_us: Callable[[], int] = unix_time_us) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._clock_us = clock_us
        self._file = path.open("wb", buffering=_BUFFER_BYTES)
        self.messages = 0

    def write(self, packet: bytes) -> None:
        self._file.write(tlog_record(packet, self._clock_us()))
        self.messages += 1

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()
