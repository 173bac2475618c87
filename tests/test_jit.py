"""BOOSTER_JIT=0: no numba at all, every kernel its plain Python source, and the same flight."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from booster.jit import JIT_ENABLED, JIT_ENV, source_digest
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


CALLEE = "from booster.jit import kernel\n\n\n@kernel\ndef lift(x: float) -> float:\n    return {factor} * x\n"
CALLER = (
    "from booster.jit import kernel\nfrom kpkg.callee import lift\n\n\n"
    "@kernel\ndef total(x: float) -> float:\n    return lift(x) + 1.0\n"
)


def _total_in_a_fresh_process(root: Path) -> str:
    env = {**os.environ, JIT_ENV: "1", "PYTHONPATH": os.pathsep.join([str(root), str(REPO)])}
    child = "from kpkg.caller import total; print(total(3.0))"
    done = subprocess.run([sys.executable, "-c", child], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip()


def test_a_kernel_whose_callee_changed_is_compiled_afresh(tmp_path: Path) -> None:
    """numba checks a cached kernel against its own file only, and `total` inlines `lift` from another one:
    cached beside the source, the second process still computed 2 x 3 + 1."""
    package = tmp_path / "kpkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "callee.py").write_text(CALLEE.format(factor="2.0"))
    (package / "caller.py").write_text(CALLER)
    assert _total_in_a_fresh_process(tmp_path) == "7.0"
    assert list((tmp_path / ".numba_cache").glob("kpkg-*/**/*caller*.nbi")), "the first process cached it"
    (package / "callee.py").write_text(CALLEE.format(factor="3.0"))
    assert _total_in_a_fresh_process(tmp_path) == "10.0"
    assert _total_in_a_fresh_process(tmp_path) == "10.0"  # and from the new cache


def test_the_cache_key_covers_the_package_and_booster_only(tmp_path: Path) -> None:
    for name in ("plant", "fsw", "booster"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "a.py").write_text("X = 1\n")
    plant = tmp_path / "plant"
    first = source_digest(plant)
    (tmp_path / "fsw" / "a.py").write_text("X = 2\n")
    assert source_digest(plant) == first  # the FSW's edits leave the plant's kernels cached
    (tmp_path / "booster" / "a.py").write_text("X = 2\n")
    second = source_digest(plant)
    assert second != first
    (plant / "a.py").write_text("X = 2\n")
    assert source_digest(plant) not in (first, second)
