"""Ahead-of-time kernels (booster.aot): the FSW and the plant fly without numba or LLVM in their processes, the
compiled kernels are their Python source to the bit, and a module that cannot be built leaves the kernels just
in time."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from booster.aot import AOT_ENV, FAILED_MARKER, build_dir
from booster.jit import JIT_ENV, python_function
from fsw import allocation, attitude_mpc, control, estimator, mpc_condensing

REPO = Path(__file__).resolve().parents[1]

FSW_ALONE = """
import json, sys
import fsw.estimator as est
from booster.mission import load_mission
from fsw.params import ParamStore
from fsw.thesis_pitch import build_flight_software
import fsw.executive
mission = load_mission("missions/f9_downrange.yaml")
build_flight_software(mission, ParamStore(dict(mission.fsw.parameters)))
print(json.dumps({"numba": "numba" in sys.modules, "llvmlite": "llvmlite" in sys.modules,
                  "kernel": type(est._propagate).__name__}))
"""


def _what_a_fresh_process_loaded(script: str) -> dict[str, object]:
    """The JSON line `script` prints last, run in a process of its own with the default kernels."""
    env = {k: v for k, v in os.environ.items() if k not in (AOT_ENV, JIT_ENV)}
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    seen: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return seen


def test_the_flight_software_loads_its_kernels_without_numba_or_llvm() -> None:
    """numba and libllvmlite were 110 MB of the FSW's 184 MB resident (benchmarks/bench_fsw.py: 94 MB now)."""
    seen = _what_a_fresh_process_loaded(FSW_ALONE)
    assert seen == {"numba": False, "llvmlite": False, "kernel": "builtin_function_or_method"}


PLANT_ALONE = """
import json, sys
from booster.mission import load_mission
from plant import dynamics
from plant.simulation import Plant
plant = Plant(load_mission("missions/f9_downrange.yaml"), 1)
plant.step_frame(None)
print(json.dumps({"numba": "numba" in sys.modules, "llvmlite": "llvmlite" in sys.modules,
                  "kernel": type(dynamics.rk4).__name__}))
"""


def test_the_plant_steps_without_numba_or_llvm() -> None:
    """Its kernels ahead of time too: numba's import and its first kernel's load were half a second of the
    plant's start (scipy.linalg comes with numba's BLAS check), and about 110 MB of its memory."""
    seen = _what_a_fresh_process_loaded(PLANT_ALONE)
    assert seen == {"numba": False, "llvmlite": False, "kernel": "builtin_function_or_method"}


def _bits(values: Sequence[object]) -> list[str]:
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values])
    return [x.hex() for x in flat.tolist()]


def test_the_compiled_estimator_is_its_source_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    n = estimator.N_ERR
    for _ in range(20):
        a = rng.normal(size=(n, n))
        P = a @ a.T * 1e-3 + np.eye(n) * 1e-4
        args = (
            rng.normal(size=3) * 1e3,
            rng.normal(size=3) * 1e2,
            tuple(float(x) for x in rng.normal(size=4) / 2.0),
            rng.normal(size=3) * 1e-2,
            rng.normal(size=3) * 1e-4,
            P,
            tuple(float(x) for x in rng.normal(size=3) * 10.0),
            tuple(float(x) for x in rng.normal(size=3) * 0.1),
            rng.normal(size=3) * 10.0,
            np.abs(rng.normal(size=n)) * 1e-6,
            9.8,
            0.01,
        )
        outs = [[np.empty(3), np.empty(3), np.empty((n, n)), np.empty(3), np.empty(3)] for _ in range(2)]
        q_compiled = estimator._propagate(*args, *outs[0])
        q_source = python_function(estimator._propagate)(*args, *outs[1])
        assert _bits([q_compiled, *outs[0]]) == _bits([q_source, *outs[1]])

        H = rng.normal(size=(3, n))
        nu = rng.normal(size=3) * 0.1
        R = np.diag(np.abs(rng.normal(size=3)) + 0.1)
        results = [(np.zeros(n), np.zeros((n, n))) for _ in range(2)]
        test_compiled = estimator._correction(P, nu, H, R, 1e3, *results[0])
        test_source = python_function(estimator._correction)(P, nu, H, R, 1e3, *results[1])
        # The matrix products go through BLAS in both; inv through LAPACK compiled, numpy's own call not.
        assert math.isclose(test_compiled, test_source, rel_tol=1e-12)
        assert test_source <= 1.0  # inside the (wide) gate: the correction and the covariance were written
        assert np.allclose(results[0][0], results[1][0], rtol=1e-10, atol=1e-15)
        assert np.allclose(results[0][1], results[1][1], rtol=1e-10, atol=1e-18)


def test_the_compiled_allocation_and_attitude_kernels_are_their_source_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    n = allocation.N_U
    rows, cols = np.triu_indices(n)
    for _ in range(20):
        B = rng.normal(size=(3, n)) * 1e6
        moment, u_prev, reg = rng.normal(size=3) * 1e6, rng.uniform(-1, 1, n), np.abs(rng.normal(size=n))
        terms = [(np.empty(len(rows)), np.empty(n)) for _ in range(2)]
        allocation._qp_terms(B, moment, u_prev, reg, 0.3, rows.astype(np.int64), cols.astype(np.int64), *terms[0])
        python_function(allocation._qp_terms)(B, moment, u_prev, reg, 0.3, rows, cols, *terms[1])
        assert _bits(terms[0]) == _bits(terms[1])
        q = tuple(float(x) for x in rng.normal(size=4))
        x = tuple(float(v) for v in rng.normal(size=3))
        assert control._pointing_error(q, *x) == python_function(control._pointing_error)(q, *x)


def test_the_compiled_mpc_condensing_is_its_source_to_the_bit() -> None:
    """The attitude MPC's discretisation, condensing and plan: loops of the same IEEE operations in both (the
    discretisation's ts ** n aside, which differs in the last bit of terms far below the sums' last bit)."""
    rng = np.random.default_rng(13)
    N, n_v = 6, 9
    held = np.minimum(np.arange(N), 2).astype(np.int64)
    for _ in range(10):
        K = rng.normal(size=(3, 3)) * 0.3
        phis = [tuple(np.empty((3, 3)) for _ in range(3)) for _ in range(2)]
        attitude_mpc._discretise(K, 0.02, *phis[0])
        python_function(attitude_mpc._discretise)(K, 0.02, *phis[1])
        assert _bits(phis[0]) == _bits(phis[1])
        E, F1, F2 = phis[0]
        w_stage, a = np.abs(rng.normal(size=6)), rng.normal(size=(6, 6))
        w_term, b = a @ a.T, rng.normal(size=(n_v, n_v))
        P_vv = b @ b.T
        hessians = [(np.empty((N * 6, n_v)), np.empty(mpc_condensing.hessian_size(n_v))) for _ in range(2)]
        mpc_condensing.condensed_hessian(F1, E, F2, held, w_stage, w_term, P_vv, *hessians[0])
        python_function(mpc_condensing.condensed_hessian)(F1, E, F2, held, w_stage, w_term, P_vv, *hessians[1])
        assert _bits(hessians[0]) == _bits(hessians[1])
        G = hessians[0][0]
        r, q_sparse = rng.normal(size=N * 6 + 20), rng.normal(size=N * 6 + n_v)
        gradients = [(np.empty(N * 6), np.empty(n_v)) for _ in range(2)]
        mpc_condensing.condensed_gradient(F1, E, r, q_sparse, G, w_stage, w_term, *gradients[0])
        python_function(mpc_condensing.condensed_gradient)(F1, E, r, q_sparse, G, w_stage, w_term, *gradients[1])
        assert _bits(gradients[0]) == _bits(gradients[1])
        x, first, inertia = rng.normal(size=n_v), np.array((-1.0, -0.5, -2.0, 1.0, 0.5, 2.0)), np.full(3, 3e7)
        plans = [(np.empty(3), np.empty(N * 6)) for _ in range(2)]
        ends = [
            function(x, 0, first, inertia, gradients[0][0], G, True, *plan)
            for function, plan in zip(
                (attitude_mpc._plan_of, python_function(attitude_mpc._plan_of)), plans, strict=True
            )
        ]
        assert _bits([ends[0], *plans[0]]) == _bits([ends[1], *plans[1]])


BAD_KERNEL = (
    'from booster.jit import kernel\n\n\n@kernel(signature="f8(no_such_type)")\ndef twice(x):\n    return 2.0 * x\n'
)


def test_a_module_that_cannot_be_built_leaves_the_kernels_just_in_time(tmp_path: Path) -> None:
    """A package named like the FSW's, whose one signature numba cannot read: the build fails once, says why,
    is remembered, and the kernel still runs, compiled just in time."""
    package = tmp_path / "fsw"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "k.py").write_text(BAD_KERNEL)
    (tmp_path / "booster").symlink_to(REPO / "booster")
    env = {k: v for k, v in os.environ.items() if k not in (AOT_ENV, JIT_ENV)}
    env["PYTHONPATH"] = str(tmp_path)
    child = "import sys; from fsw.k import twice; print(twice(3.0), type(twice).__name__, 'numba' in sys.modules)"
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", child], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert done.stdout.split() == ["6.0", "CPUDispatcher", "True"]
        assert "run just in time" in done.stderr
    marker = build_dir(package) / FAILED_MARKER
    assert "no_such_type" in marker.read_text()
    assert "compiling the fsw kernels" not in done.stderr  # the second process did not try again


GOOD_KERNEL = 'from booster.jit import kernel\n\n\n@kernel(signature="f8(f8)")\ndef twice(x):\n    return 2.0 * x\n'


def test_a_cache_that_cannot_be_written_leaves_the_kernels_just_in_time(tmp_path: Path) -> None:
    """A file where the cache directory should be (as a read-only tree would do): no build, no crash."""
    package = tmp_path / "fsw"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "k.py").write_text(GOOD_KERNEL)
    (tmp_path / ".numba_cache").write_text("not a directory")
    (tmp_path / "booster").symlink_to(REPO / "booster")
    env = {k: v for k, v in os.environ.items() if k not in (AOT_ENV, JIT_ENV)}
    env["PYTHONPATH"] = str(tmp_path)
    child = "from fsw.k import twice; print(twice(3.0), type(twice).__name__)"
    done = subprocess.run(
        [sys.executable, "-c", child], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["6.0", "CPUDispatcher"]
    assert "run just in time" in done.stderr and "File exists" in done.stderr
