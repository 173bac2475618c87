"""The garbage collector before a fixed-rate loop (the plant's and the flight software's).

CPython's full collection walks every tracked object: after the imports, the compiled kernels and a mission's
set-up that is about 150,000 of them, and a full collection in flight took 55-110 ms (measured in process on
f9_downrange, `gc.callbacks`), ten frames of a 100 Hz loop at once. Collecting once and then freezing what
start-up built (`gc.freeze`, the permanent generation) leaves the collector only what the loop itself
allocates, nearly all of it short-lived.
"""

from __future__ import annotations

import gc


def freeze_startup_heap() -> int:
    """Collect, then move every surviving object out of the collector's reach; returns how many."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
