"""Compiled kernels: small pure functions of floats in numba's nopython mode (the plant's force model and
integrator).

A physics step is a few hundred float operations spread over a handful of small functions, evaluated eight
times a frame (two RK4 steps); in CPython each call and each float object costs more than the arithmetic.
`kernel` compiles a function of floats and tuples to machine code on its first call and caches the result,
so later processes load it instead of compiling again. The source stays the one description of the physics:
the compiled function computes the same IEEE operations in the same order, and `.py_func` is the plain
Python function the tests compare it with, to the bit.

numba checks a cached kernel against its own file only, but a kernel inlines the kernels it calls and
freezes the module constants it reads, from other files too. Edited there, the cache would keep the old
physics without a word: after a change to the lift in body_aero.py, the integrator in dynamics.py still
flew the old one. So each package's kernels cache under `.numba_cache/<package>-<digest>` at the top of the
tree, the digest taken over every source of the package and of `booster`: an edit anywhere a kernel can
reach compiles afresh, an edit to another package does not (the plant's kernels take about 6 s).

The price is memory and start-up: numba's LLVM runtime adds about 110 MB to each process that uses it (52 MB
to import, 55 MB more when the first kernel loads), and half a second to the plant's start. So the kernels the
FSW and the plant call, exported with their signatures, load ahead of time from a compiled module instead
(booster.aot), and neither process maps LLVM at all; the kernels they call inline the rest. BOOSTER_JIT=0
leaves numba unimported and every kernel plain Python, at about a fifth of the lockstep speed less.
NUMBA_DISABLE_JIT=1 also runs plain Python (for a debugger) but still imports numba.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast, overload

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENV = "BOOSTER_JIT"  # "0": no compiling, no numba
JIT_ENABLED = os.environ.get(JIT_ENV, "1").strip() != "0"
CACHE_DIR_NAME = ".numba_cache"
SHARED_PACKAGE = "booster"  # every package's kernels may read it
# An ahead-of-time kernel (a builtin function: no attributes of its own) -> its Python source.
_PYTHON_FUNCTIONS: dict[int, Callable[..., Any]] = {}
STALE_CACHE_S = 3600.0  # another version's cache older than this is removed (no flight of it still runs)


def source_digest(package_dir: Path) -> str:
    """Digest of the sources a package's kernels can reach: its own modules and the shared package's."""
    digest = hashlib.sha256()
    for directory in sorted({package_dir, package_dir.parent / SHARED_PACKAGE}):
        for path in sorted(directory.glob("*.py")):
            digest.update(f"{directory.name}/{path.name}".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def cache_dir(package_dir: Path) -> Path:
    """Where the package's kernels cache for its present sources; other versions' old caches are pruned."""
    root = package_dir.parent / CACHE_DIR_NAME
    here = root / f"{package_dir.name}-{source_digest(package_dir)}"
    if not here.exists() and root.exists():
        now = time.time()
        for old in root.glob(f"{package_dir.name}-*"):
            try:
                stale = now - old.stat().st_mtime > STALE_CACHE_S
            except OSError:
                continue  # another process pruned it first
            if stale:
                shutil.rmtree(old, ignore_errors=True)
    return here


@overload
def kernel(function: F) -> F: ...
@overload
def kernel(*, signature: str) -> Callable[[F], F]: ...
def kernel(function: F | None = None, *, signature: str | None = None) -> Any:
    """Compile `function` (floats, ints, bools, tuples and float arrays in and out; no Python objects).

    `@kernel(signature="...")` (numba's signature text) also exports it: in a package of booster.aot's
    AOT_PACKAGES it then loads ahead of time, from the package's compiled module, and the package's
    un-exported kernels stay plain Python there (the exported ones hold them compiled in). The package is the
    caller's: `kernel(rotation_matrix)` in fsw/control.py is one of the FSW's."""
    caller = sys._getframe(1).f_globals.get("__file__")
    package_dir = Path(caller).resolve().parent if caller else None
    if function is None:
        return functools.partial(_kernel, package_dir=package_dir, signature=signature)
    return _kernel(function, package_dir, signature)


def _kernel(function: F, package_dir: Path | None, signature: str | None) -> F:
    if not JIT_ENABLED:
        return function
    from booster import aot

    if package_dir is None:
        package_dir = Path(inspect.getfile(function)).resolve().parent
    if package_dir.name in aot.AOT_PACKAGES:
        module = aot.load(package_dir)
        if module is not None:
            if signature is None:
                return function
            compiled = getattr(module, aot.export_name(function))
            _PYTHON_FUNCTIONS[id(compiled)] = function
            return cast(F, compiled)
        if signature is not None:
            aot.register(package_dir, function, signature)
    return _jit(function)


def _jit(function: F) -> F:
    from numba import config, njit  # here, so that BOOSTER_JIT=0 (or an ahead-of-time package) never imports it

    # numba reads the cache directory when the dispatcher is made, so setting it around njit places this
    # kernel's cache, and no other's.
    previous = config.CACHE_DIR
    config.CACHE_DIR = str(cache_dir(Path(inspect.getfile(function)).resolve().parent))
    try:
        return cast(F, njit(cache=True)(function))
    finally:
        config.CACHE_DIR = previous


def python_function(function: Callable[..., Any]) -> Callable[..., Any]:
    """The plain Python function behind a kernel (itself when the JIT is disabled)."""
    if id(function) in _PYTHON_FUNCTIONS:
        return _PYTHON_FUNCTIONS[id(function)]
    return cast(Callable[..., Any], getattr(function, "py_func", function))
