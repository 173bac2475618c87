"""BOOSTER_JIT=0: no numba at all, every kernel its plain Python source, and the same flight."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from booster.jit import JIT_ENABLED, JIT_ENV
from experiments.inprocess import fly_inprocess
from tests.conftest import make_mission

REPO = Path(__file__).resolve().parents[1]
FRAMES = 400  # 4 s: separation, the flip's first cold gas and the estimator's first GPS updates

CHILD = f"""
import json, sys
from experiments.inprocess import fly_inprocess
from tests.conftest import make_mission
run = fly_inprocess(make_mission("terminal_descent"), 3, max_frames={FRAMES})
print(json.dumps({{"numba": "numba" in sys.modules, "state": list(run.plant.state),
                  "p": [float(x) for x in run.executive.fsw.ekf.p]}}))
"""


def test_without_the_jit_nothing_imports_numba_and_the_flight_is_the_same() -> None:
    assert JIT_ENABLED, "the suite runs compiled; this test compares the plain Python run with it"
    env = {**os.environ, JIT_ENV: "0"}
    done = subprocess.run([sys.executable, "-c", CHILD], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    plain = json.loads(done.stdout.strip().splitlines()[-1])
    assert plain["numba"] is False
    run = fly_inprocess(make_mission("terminal_descent"), 3, max_frames=FRAMES)
    # The plant's kernels are their source to the bit (tests/plant/test_kernels.py); the estimator's matrix
    # products go through different BLAS calls compiled and not, so the flight agrees to round-off, not bits.
    assert np.allclose(run.plant.state, plain["state"], rtol=1e-9, atol=1e-9)
    assert np.allclose(run.executive.fsw.ekf.p, plain["p"], rtol=1e-9, atol=1e-9)
