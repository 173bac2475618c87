"""Ahead-of-time kernels: a package's exported kernels compiled once into a Python extension module, so the
processes that fly them load machine code without numba or LLVM.

numba's just-in-time kernels cost each process about 110 MB (its import, then libllvmlite's pages and its
typing tables when the first kernel loads), more than half the FSW's resident memory. An extension module
built by numba.pycc holds the same compiled functions and needs neither at run time, and its fixed
signatures skip the dispatcher's type lookup on every call. The build runs in its own process, the first
time a source version is imported (15-30 s for the FSW, about 10 s for the plant), under a lock so that concurrent
launches build it once; later processes import the module. The module caches under
`.numba_cache/aot-<package>-<digest>`, the digest that of the JIT cache (booster.jit.source_digest), so an
edit to any source a kernel can reach builds afresh. If the build fails (no C compiler on the machine), the
package's kernels stay just-in-time, with a warning naming the reason, and the failure is remembered for that
source version.

Run as `python -m booster.aot PACKAGE_DIR OUT_DIR`, it is the build itself: the package's modules imported
with their kernels just-in-time, so each exported kernel registers its signature, and every registered one
exported under `<module>__<function>`.
"""

from __future__ import annotations

import fcntl
import functools
import importlib
import importlib.machinery
import importlib.metadata
import importlib.util
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

log = logging.getLogger("booster.aot")

AOT_ENV = "BOOSTER_AOT"  # "0": the packages below compile their kernels just in time, like the others
AOT_PACKAGES = frozenset({"fsw", "plant"})  # packages whose exported kernels load ahead of time
FAILED_MARKER = "build-failed.txt"
BUILD_TIMEOUT_S = 900.0
# (package directory, export name, signature, the Python function): what the build process exports.
_REGISTRY: list[tuple[Path, str, str, Callable[..., Any]]] = []


def enabled() -> bool:
    """Read at each decoration: the build process turns it off for itself before importing the package."""
    return os.environ.get(AOT_ENV, "1").strip() != "0"


def export_name(function: Callable[..., Any]) -> str:
    """Unique within a package: the module's last name and the function's."""
    return f"{function.__module__.rsplit('.', 1)[-1]}__{function.__name__}"


def module_name(package_dir: Path) -> str:
    return f"{package_dir.name}_kernels"


def register(package_dir: Path, function: Callable[..., Any], signature: str) -> None:
    _REGISTRY.append((package_dir, export_name(function), signature, function))


def build_dir(package_dir: Path) -> Path:
    from booster.jit import CACHE_DIR_NAME, source_digest

    # The extension's ABI is the interpreter's and its helpers numba's: both are in the key with the sources.
    numba_version = importlib.metadata.version("numba")
    python = f"py{sys.version_info.major}{sys.version_info.minor}"
    key = f"{source_digest(package_dir)}-numba{numba_version}-{python}"
    return package_dir.parent / CACHE_DIR_NAME / f"aot-{package_dir.name}-{key}"


def _extension(directory: Path, name: str) -> Path | None:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = directory / f"{name}{suffix}"
        if path.exists():
            return path
    return None


def _prune(directory: Path) -> None:
    """Other source versions' modules, once no flight of them can still be starting."""
    from booster.jit import STALE_CACHE_S

    now = time.time()
    prefix = directory.name.split("-")[:2]
    for old in directory.parent.glob(f"{prefix[0]}-{prefix[1]}-*"):
        if old == directory:
            continue
        try:
            stale = now - old.stat().st_mtime > STALE_CACHE_S
        except OSError:
            continue
        if stale:
            shutil.rmtree(old, ignore_errors=True)


def _build(package_dir: Path, directory: Path) -> str | None:
    """Build into `directory` (atomically: a half-built module is never seen); the failure's text, or None."""
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}-", dir=directory.parent))
    root = package_dir.parent
    env = {
        **os.environ,
        AOT_ENV: "0",
        "PYTHONPATH": os.pathsep.join(filter(None, (str(root), os.environ.get("PYTHONPATH")))),
    }
    log.warning("compiling the %s kernels ahead of time, once for this source version (10-30 s)", package_dir.name)
    started = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "booster.aot", str(package_dir), str(staging)],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            timeout=BUILD_TIMEOUT_S,
        )
        if done.returncode != 0 or _extension(staging, module_name(package_dir)) is None:
            return f"the build exited with status {done.returncode}: {(done.stderr or done.stdout)[-1500:]}"
        os.replace(staging, directory)
    except (OSError, subprocess.SubprocessError) as error:
        return f"the build could not run: {error}"
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log.warning("compiled the %s kernels in %.1f s", package_dir.name, time.monotonic() - started)
    _prune(directory)
    return None


@functools.cache
def load(package_dir: Path) -> ModuleType | None:
    """The package's compiled module, built first if this source version has none; None when the package's
    kernels should be (or, after a failed build, must be) just-in-time."""
    if not enabled() or package_dir.name not in AOT_PACKAGES:
        return None
    directory = build_dir(package_dir)
    name = module_name(package_dir)
    path = _extension(directory, name)
    if path is None and not (directory / FAILED_MARKER).exists():
        try:
            path = _locked_build(package_dir, directory, name)
        except OSError as error:  # a cache we cannot write (a read-only tree): just in time, as numba copes
            log.warning("the %s kernels run just in time: %s", package_dir.name, error)
            return None
    if path is None:
        reason = (
            (directory / FAILED_MARKER).read_text()[-600:] if (directory / FAILED_MARKER).exists() else "none built"
        )
        log.warning("the %s kernels run just in time: no ahead-of-time module (%s)", package_dir.name, reason)
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _locked_build(package_dir: Path, directory: Path, name: str) -> Path | None:
    directory.parent.mkdir(parents=True, exist_ok=True)
    with open(directory.parent / f"aot-{package_dir.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process may be building it: wait for its result
        path = _extension(directory, name)
        if path is None and not (directory / FAILED_MARKER).exists():
            failure = _build(package_dir, directory)
            if failure is not None:
                directory.mkdir(parents=True, exist_ok=True)
                (directory / FAILED_MARKER).write_text(failure)
            path = _extension(directory, name)
    return path


def _build_main(package_dir: Path, out_dir: Path) -> None:
    if enabled():
        raise SystemExit(f"{AOT_ENV}=0 must be set for the build (its kernels register while compiling just in time)")
    for path in sorted(package_dir.glob("*.py")):
        if path.stem != "__init__":
            importlib.import_module(f"{package_dir.name}.{path.stem}")
    # Run as __main__, this module is not the booster.aot the kernels registered with.
    registry: list[tuple[Path, str, str, Callable[..., Any]]] = importlib.import_module("booster.aot")._REGISTRY
    exports = [entry for entry in registry if entry[0] == package_dir]
    if not exports:
        raise SystemExit(f"no exported kernels in {package_dir}")
    from numba.pycc import CC

    cc = CC(module_name(package_dir))
    cc.output_dir = str(out_dir)
    cc.target_cpu = "host"  # built where it runs: the same code the JIT would generate
    cc.verbose = False
    for _, name, signature, function in exports:
        cc.export(name, signature)(function)
    cc.compile()
    print(f"exported {len(exports)} kernels: {', '.join(name for _, name, _, _ in exports)}")


if __name__ == "__main__":
    _build_main(Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve())
