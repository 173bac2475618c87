"""fsw.json's memory figures: the peak, and the resident memory split into private and mapped files."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from fsw.executive import peak_rss_mb, resident_split_mb

LINUX = sys.platform.startswith("linux") and Path("/proc/self/status").exists()


def _status_mb(key: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f"{key} not in /proc/self/status")


@pytest.mark.skipif(not LINUX, reason="the split reads /proc/self/status (Linux)")
def test_the_split_adds_up_to_the_resident_memory() -> None:
    split = resident_split_mb()
    assert split is not None and set(split) == {"anonymous_mb", "file_mb", "shared_memory_mb"}
    total = sum(split.values())
    # The kernel's own sum (VmRSS = RssAnon + RssFile + RssShmem); read a moment later, so a page or two apart.
    assert total == pytest.approx(_status_mb("VmRSS:"), abs=1.0)
    assert peak_rss_mb() >= total - 1.0  # the peak is never below what is resident now


@pytest.mark.skipif(not LINUX, reason="the split reads /proc/self/status (Linux)")
def test_private_memory_follows_an_allocation() -> None:
    before = resident_split_mb()
    block = np.ones(64 * 1024 * 1024 // 8)  # 64 MiB, touched: anonymous pages, not a file's
    after = resident_split_mb()
    assert before is not None and after is not None
    assert after["anonymous_mb"] - before["anonymous_mb"] == pytest.approx(64.0, abs=4.0)
    assert abs(after["file_mb"] - before["file_mb"]) < 4.0
    del block
