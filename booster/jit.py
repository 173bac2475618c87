"""Compiled kernels: small pure functions of floats in numba's nopython mode (the plant's force model and
integrator).

A physics step is a few hundred float operations spread over a handful of small functions, evaluated eight
times a frame (two RK4 steps); in CPython each call and each float object costs more than the arithmetic.
`kernel` compiles a function of floats and tuples to machine code on its first call and caches the result
beside the source (`__pycache__`), so later processes load it instead of compiling again. The source stays
the one description of the physics: the compiled function computes the same IEEE operations in the same
order, and `.py_func` is the plain Python function the tests compare it with, to the bit. NUMBA_DISABLE_JIT=1
runs it all as plain Python (for a debugger).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

from numba import njit

F = TypeVar("F", bound=Callable[..., Any])


def kernel(function: F) -> F:
    """Compile `function` (floats, ints, bools and tuples of them in and out; no Python objects)."""
    return cast(F, njit(cache=True)(function))


def python_function(function: Callable[..., Any]) -> Callable[..., Any]:
    """The plain Python function behind a kernel (itself when the JIT is disabled)."""
    return cast(Callable[..., Any], getattr(function, "py_func", function))
