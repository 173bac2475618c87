"""Compiled kernels: small pure functions of floats in numba's nopython mode (the plant's force model and
integrator).

A physics step is a few hundred float operations spread over a handful of small functions, evaluated eight
times a frame (two RK4 steps); in CPython each call and each float object costs more than the arithmetic.
`kernel` compiles a function of floats and tuples to machine code on its first call and caches the result
beside the source (`__pycache__`), so later processes load it instead of compiling again. The source stays
the one description of the physics: the compiled function computes the same IEEE operations in the same
order, and `.py_func` is the plain Python function the tests compare it with, to the bit.

The price is memory: numba's LLVM runtime adds about 110 MB to each process that uses it (52 MB to import,
55 MB more when the first kernel loads). BOOSTER_JIT=0 leaves numba unimported and every kernel plain Python:
the plant then peaks near 65 MB instead of 180, at about a fifth of the lockstep speed less. NUMBA_DISABLE_JIT=1
also runs plain Python (for a debugger) but still imports numba.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENV = "BOOSTER_JIT"  # "0": no compiling, no numba
JIT_ENABLED = os.environ.get(JIT_ENV, "1").strip() != "0"


def kernel(function: F) -> F:
    """Compile `function` (floats, ints, bools, tuples and float arrays in and out; no Python objects)."""
    if not JIT_ENABLED:
        return function
    from numba import njit  # here, so that BOOSTER_JIT=0 never imports it

    return cast(F, njit(cache=True)(function))


def python_function(function: Callable[..., Any]) -> Callable[..., Any]:
    """The plain Python function behind a kernel (itself when the JIT is disabled)."""
    return cast(Callable[..., Any], getattr(function, "py_func", function))
