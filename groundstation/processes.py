"""Plant and flight software as child processes: started with their logs in the run directory, watched, and
stopped on every ending (SIGINT first, so each writes its outputs; then SIGTERM, then SIGKILL)."""

from __future__ import annotations

import contextlib
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

CLI = (sys.executable, "-m", "booster.cli")
# The plant imports numpy, scipy and pymavlink, and on a first run compiles its kernels (~10 s), before it binds.
PORT_LINE_TIMEOUT_S = 60.0
STOP_GRACE_S = 15.0  # time to write truth.csv / nav.csv after SIGINT (a 600 s flight is 60k rows)


class ChildError(Exception):
    pass


@dataclass
class Child:
    name: str
    process: subprocess.Popen[str]
    log_path: Path
    log: IO[str]
    copier: threading.Thread | None = field(default=None)

    @property
    def pid(self) -> int:
        return self.process.pid

    def exit_code(self) -> int | None:
        return self.process.poll()

    def log_tail(self, lines: int = 3) -> str:
        self.log.flush()
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(line.strip() for line in text[-lines:])


def start(
    name: str, args: list[str], run_dir: Path, *, capture_stdout: bool = False, pass_fds: tuple[int, ...] = ()
) -> Child:
    """`booster <args>` in its own session (a Ctrl-C at the terminal reaches the launcher, which stops the
    children in order); stderr, and stdout unless captured, into `<run_dir>/<name>.log`. `pass_fds`: file
    descriptors the child inherits (a socket bound for it)."""
    log_path = run_dir / f"{name}.log"
    log = log_path.open("w", encoding="utf-8")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    process = subprocess.Popen(
        [*CLI, *args],
        stdout=subprocess.PIPE if capture_stdout else log,
        stderr=log,
        stdin=subprocess.DEVNULL,
        text=True,
        env=env,
        start_new_session=True,
        pass_fds=pass_fds,
    )
    return Child(name, process, log_path, log)


def read_port(child: Child, timeout_s: float = PORT_LINE_TIMEOUT_S) -> int:
    """The `port N` first line of `booster plant --port 0`; the rest of its stdout goes on into its log."""
    stream = child.process.stdout
    assert stream is not None
    with selectors.DefaultSelector() as selector:
        selector.register(stream, selectors.EVENT_READ)
        if not selector.select(timeout_s):
            raise ChildError(f"{child.name} printed no port within {timeout_s:g} s")
    line = stream.readline().split()
    if len(line) != 2 or line[0] != "port" or not line[1].isdigit():
        child.process.wait(10)
        raise ChildError(f"{child.name} did not start (exit code {child.exit_code()}): {child.log_tail()}")

    def copy_rest() -> None:
        for rest in stream:
            child.log.write(rest)

    child.copier = threading.Thread(target=copy_rest, name=f"{child.name}-stdout", daemon=True)
    child.copier.start()
    return int(line[1])


def stop(children: list[Child], grace_s: float = STOP_GRACE_S) -> None:
    """Every child that still runs: SIGINT, then SIGTERM, then SIGKILL, each after a grace period."""
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        alive = [c for c in children if c.exit_code() is None]
        if not alive:
            break
        for child in alive:
            with contextlib.suppress(ProcessLookupError):
                child.process.send_signal(sig)
        deadline = time.monotonic() + wait_s
        for child in alive:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.process.wait(max(0.0, deadline - time.monotonic()))
    for child in children:
        if child.copier is not None:
            child.copier.join(1.0)
        child.log.flush()
        child.log.close()
