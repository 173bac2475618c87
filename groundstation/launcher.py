"""`booster fly` and `booster gcs`: the run directory, the processes, the ground station, the report.

`fly` binds the ground station's UDP port first (a free one) and the plant's, starts the plant on that socket
(`--socket-fd`) and the FSW beside it (pointed at both), flies, and on every ending (landed, crashed, a process
that died, a refusal, Ctrl-C or SIGTERM) stops the processes, waits for their files and writes report.json.
Exit codes:
0 landed, 1 any other ending, 2 a usage or mission-file error (also when a process refuses the mission at
start-up, before any vehicle was heard: nothing has flown).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from booster import protocol as p
from booster.link import UdpTransport, bound_udp_socket
from booster.mission import Mission, MissionError, load_mission
from groundstation import processes
from groundstation.client import GcsError, GroundStation
from groundstation.flight import VEHICLE_TIMEOUT_S, Ending, VehicleDone, follow, prepare
from groundstation.processes import Child, ChildError
from groundstation.report import RunInputs, build_report, read_json, write_report
from groundstation.status import StatusLine, summary_text
from groundstation.tlog import TlogWriter

if TYPE_CHECKING:
    from groundstation.rerun_sink import RerunSink

EXIT_LANDED = 0
EXIT_FAILED = 1
EXIT_USAGE = 2

log = logging.getLogger("booster.gcs")


def default_run_dir(mission_path: Path) -> Path:
    """runs/<mission>-<local time>, never an existing directory (two flights at once get two)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{mission_path.stem}-{stamp}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


# Files a run directory may hold from an earlier run into the same --out: removed first, so nothing stale is
# mistaken for this run's result.
RUN_FILES = ("report.json", "truth.csv", "touchdown.json", "nav.csv", "fsw.json", "flight.tlog", "telemetry.rrd")


def _prepare_run_dir(run_dir: Path) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)


def _log_to(run_dir: Path) -> logging.Handler:
    handler = logging.FileHandler(run_dir / "gcs.log", mode="w", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s gcs %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    return handler


@contextmanager
def _interrupts_as_keyboard_interrupt() -> Iterator[None]:
    """SIGTERM ends a run like Ctrl-C does: with the processes stopped and the report written. SIGINT is set
    here too: a process started from a shell script in the background (`&`) inherits SIGINT ignored, and
    Python then installs no Ctrl-C handler at all (the test suite, run that way, flew on to touchdown)."""

    def raise_interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous_term = signal.signal(signal.SIGTERM, raise_interrupt)
    previous_int = signal.signal(signal.SIGINT, raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        signal.signal(signal.SIGINT, previous_int)


@contextmanager
def _no_interrupts() -> Iterator[None]:
    """While stopping the processes and writing the report, a second Ctrl-C must not leave half a run."""
    previous_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
    previous_term = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous_int)
        signal.signal(signal.SIGTERM, previous_term)


@dataclass
class Run:
    """One run's state, whatever way it ends."""

    mission_path: Path
    run_dir: Path
    seed: int | None
    mission: Mission | None = None
    outcome: str = "error"
    reason: str = "did not start"
    exit_code: int = EXIT_FAILED
    children: list[Child] = field(default_factory=list)
    gs: GroundStation | None = None
    sink: RerunSink | None = None
    tlog: TlogWriter | None = None
    started: float = field(default_factory=time.monotonic)
    flight_started: float | None = None
    flight_ended: float | None = None  # when the vehicle safed itself at the end of the physics, or stopped
    sim_dir: Path | None = None  # where truth.csv, touchdown.json, nav.csv and fsw.json are

    def end(self, outcome: str, reason: str, exit_code: int = EXIT_FAILED) -> None:
        self.outcome, self.reason, self.exit_code = outcome, reason, exit_code

    def realtime_factor(self) -> float | None:
        if self.flight_started is None or self.gs is None or self.gs.state.separation_t_s is None:
            return None
        wall = time.monotonic() - self.flight_started
        flown = self.gs.state.t_s - self.gs.state.separation_t_s
        return flown / wall if wall > 0.5 else None


# --- the processes ----------------------------------------------------------------------------------------
def _common_args(args: argparse.Namespace) -> list[str]:
    out = ["--seed", str(args.seed)]
    for assignment in _overrides(args):
        out += ["--set", assignment]
    if args.realtime:
        out += ["--realtime", "--speed", str(args.speed)]
    return out


def _overrides(args: argparse.Namespace) -> tuple[str, ...]:
    sets = tuple(args.set or ())
    controller = getattr(args, "controller", None)
    return (*sets, f"fsw.controller={controller}") if controller else sets


def _start_processes(run: Run, args: argparse.Namespace, gcs_port: int) -> None:
    common = _common_args(args)
    mission = str(args.mission)
    # The plant's socket is bound here and handed down: the FSW starts beside the plant, not after its port
    # line (0.1 s of a lockstep flight's 14), and its first datagrams wait in the socket for the plant.
    with bound_udp_socket(p.LOCALHOST) as plant_socket:
        port: int = plant_socket.getsockname()[1]
        fd = plant_socket.fileno()
        plant = processes.start(
            "plant",
            ["plant", mission, "--socket-fd", str(fd), "--out", str(run.run_dir), *common],
            run.run_dir,
            capture_stdout=True,
            pass_fds=(fd,),
        )
    run.children.append(plant)
    log.info("plant pid %d on UDP %d", plant.pid, port)
    fsw = processes.start(
        "fsw",
        [
            "fsw",
            mission,
            "--plant",
            f"{p.LOCALHOST}:{port}",
            "--gcs",
            f"{p.LOCALHOST}:{gcs_port}",
            "--out",
            str(run.run_dir),
            *common,
        ],
        run.run_dir,
    )
    run.children.append(fsw)
    log.info("fsw pid %d, ground station on UDP %d", fsw.pid, gcs_port)
    served = processes.read_port(plant)  # that the plant started: it names its port before it loads the mission
    if served != port:
        raise ChildError(f"the plant serves UDP {served}, not the socket handed to it (UDP {port})")


def _watch(run: Run) -> str | None:
    """A process that ended before the run did: what happened, in words."""
    by_name = {c.name: c for c in run.children}
    fsw, plant = by_name.get("fsw"), by_name.get("plant")
    if fsw is not None and fsw.exit_code() is not None and (plant is None or plant.exit_code() is None):
        return f"the flight software process died (exit code {fsw.exit_code()}): {fsw.log_tail(2)}"
    if plant is not None and plant.exit_code() is not None and not (run.run_dir / "touchdown.json").exists():
        return f"the plant process died (exit code {plant.exit_code()}): {plant.log_tail(2)}"
    return None


def _processes_done(run: Run) -> bool:
    """The plant ended the run (touchdown or time limit) and the FSW has finished too."""
    return all(c.exit_code() is not None for c in run.children) and bool(run.children)


# --- the flight -------------------------------------------------------------------------------------------
def _open_outputs(run: Run, args: argparse.Namespace, transport: UdpTransport) -> GroundStation:
    assert run.mission is not None
    run.tlog = TlogWriter(run.run_dir / "flight.tlog")
    listeners: tuple[RerunSink, ...] = ()
    if not args.no_rerun:
        # rerun is imported here, not at the top: `booster plant` and `booster fsw` share this CLI module.
        from groundstation.rerun_sink import RerunSink, open_recording

        rec = open_recording(
            run.run_dir / "telemetry.rrd",
            viewer=args.viewer,
            connect_url=args.connect,
            name=f"{run.mission.name} seed {run.seed}",
        )
        run.sink = RerunSink(rec, run.mission)
        listeners = (run.sink,)
    run.gs = GroundStation(transport, run.tlog, listeners=listeners)
    return run.gs


def _fly_session(run: Run, gs: GroundStation, *, finished: Any, watch: Any, vehicle_timeout_s: float) -> None:
    assert run.mission is not None
    try:
        prepare(gs, run.mission, vehicle_timeout_s=vehicle_timeout_s, watch=watch)
    except GcsError as error:
        refused_at_start = gs.vehicle is None and watch() is not None
        run.end("error", str(error), EXIT_USAGE if refused_at_start else EXIT_FAILED)
        if refused_at_start:
            run.reason = f"the mission was refused at start-up: {error}"
        return
    run.flight_started = time.monotonic()
    status = StatusLine(sys.stderr)
    ending: Ending = follow(gs, finished=finished, watch=watch, status=status, realtime_factor=run.realtime_factor)
    status.clear()
    run.flight_ended = ending.safed_at if ending.safed_at is not None else time.monotonic()
    if ending.problem is None:
        run.end("done", "the run ended")
    else:
        run.end("error", ending.problem)


def _finish(run: Run, *, controller: str) -> dict[str, Any]:
    """Stop everything, gather the files, write the report: on every ending."""
    with _no_interrupts():
        processes.stop(run.children)
        gs = run.gs
        if run.sink is not None:
            truth = (run.sim_dir or run.run_dir) / "truth.csv"
            try:
                if truth.exists():
                    run.sink.log_truth(truth)
            except (OSError, KeyError, ValueError) as error:
                log.warning("truth not logged to rerun: %s", error)
            run.sink.close()
            run.sink.rec.disconnect()
        if run.tlog is not None:
            run.tlog.close()
        sim = run.sim_dir
        verdict = read_json(sim / "touchdown.json") if sim is not None else None
        fsw_summary = read_json(sim / "fsw.json") if sim is not None else None
        # A run that ended as runs end leaves the verdict to the plant; any other ending says why it stopped.
        outcome: str | None = None if run.outcome == "done" else run.outcome
        reason = run.reason
        if outcome is None and verdict is None:
            outcome, reason = (
                _outcome_from_telemetry(gs)
                if sim is None and gs is not None
                else ("error", "the plant gave no verdict (no touchdown.json)")
            )
        inputs = RunInputs(
            mission=run.mission.name if run.mission is not None else run.mission_path.stem,
            seed=run.seed if run.seed is not None else (verdict or {}).get("seed"),
            controller=controller,
            outcome=outcome,
            outcome_reason=reason,
            verdict=verdict,
            truth_csv=_existing(sim, "truth.csv"),
            nav_csv=_existing(sim, "nav.csv"),
            fsw_summary=fsw_summary,
            state=gs.state if gs is not None else None,
            gcs_received=gs.received if gs is not None else 0,
            gcs_sent=gs.sent if gs is not None else 0,
            tlog_messages=run.tlog.messages if run.tlog is not None else 0,
            wall_time_s=time.monotonic() - run.started,
            gcs_cpu_s=time.process_time(),
            flight_wall_s=(run.flight_ended or time.monotonic()) - run.flight_started if run.flight_started else None,
            negative_answers=list(gs.negative_answers) if gs is not None else [],
        )
        report = build_report(inputs)
        write_report(run.run_dir / "report.json", report)
        log.info("%s: %s (%s)", report["mission"], report["outcome"], report["outcome_reason"])
        return report


def _existing(directory: Path | None, name: str) -> Path | None:
    if directory is None:
        return None
    path = directory / name
    return path if path.exists() else None


def _outcome_from_telemetry(gs: GroundStation) -> tuple[str, str]:
    """Without the plant's verdict (a ground station on its own, no --sim-dir): what the vehicle said."""
    modes = [change.mode for change in gs.state.modes]
    if p.FlightMode.ABORT in modes:
        return "aborted", "the vehicle aborted (telemetry only: no plant verdict given, see --sim-dir)"
    if p.FlightMode.LANDED in modes:
        return "landed", "the vehicle reported LANDED (telemetry only: no plant verdict given, see --sim-dir)"
    return "error", "the vehicle safed without landing (telemetry only: no plant verdict given, see --sim-dir)"


def _exit_code(run: Run, report: dict[str, Any]) -> int:
    if run.exit_code == EXIT_USAGE:
        return EXIT_USAGE
    return EXIT_LANDED if report["outcome"] == "landed" else EXIT_FAILED


def _mission_error(run: Run, error: MissionError, controller: str) -> int:
    print(f"booster: mission error:\n{error}", file=sys.stderr)
    run.end("error", f"mission error: {error}", EXIT_USAGE)
    _finish(run, controller=controller)
    print(f"run directory: {run.run_dir}")
    return EXIT_USAGE


def _load(run: Run, args: argparse.Namespace) -> Mission:
    mission = load_mission(args.mission, _overrides(args))
    run.mission = mission
    return mission


def fly(args: argparse.Namespace) -> int:
    run_dir: Path = args.out if args.out is not None else default_run_dir(args.mission)
    _prepare_run_dir(run_dir)
    handler = _log_to(run_dir)
    run = Run(args.mission, run_dir, args.seed, sim_dir=run_dir)
    controller = args.controller or "pid"
    try:
        with _interrupts_as_keyboard_interrupt():
            try:
                mission = _load(run, args)
            except MissionError as error:
                return _mission_error(run, error, controller)
            controller = mission.fsw.controller
            transport = UdpTransport(p.LOCALHOST, 0)  # bound before the FSW starts: it sends here
            gs = _open_outputs(run, args, transport)
            print(f"booster fly {mission.name}: run directory {run_dir}", flush=True)
            try:
                _start_processes(run, args, transport.local_port)
            except ChildError as error:
                run.end("error", f"the mission was refused at start-up: {error}", EXIT_USAGE)
            else:
                _fly_session(
                    run,
                    gs,
                    finished=lambda: _processes_done(run),
                    watch=lambda: _watch(run),
                    vehicle_timeout_s=args.wait,
                )
    except KeyboardInterrupt:
        run.end("aborted", "interrupted by the user (Ctrl-C or SIGTERM)")
    return _conclude(run, handler, controller, run_dir, "booster fly")


def gcs(args: argparse.Namespace) -> int:
    """The ground station alone, listening on --port for a FSW started by hand."""
    run_dir: Path = args.out if args.out is not None else default_run_dir(args.mission)
    _prepare_run_dir(run_dir)
    handler = _log_to(run_dir)
    run = Run(args.mission, run_dir, None, sim_dir=args.sim_dir)
    controller = "pid"
    try:
        with _interrupts_as_keyboard_interrupt():
            try:
                mission = _load(run, args)
            except MissionError as error:
                return _mission_error(run, error, controller)
            controller = mission.fsw.controller
            try:
                transport = UdpTransport(args.host, args.port)
            except OSError as error:
                print(f"booster gcs: cannot listen on {args.host}:{args.port}: {error.strerror}", file=sys.stderr)
                run.end("error", f"cannot listen on {args.host}:{args.port}: {error.strerror}", EXIT_USAGE)
            else:
                gs = _open_outputs(run, args, transport)
                print(f"booster gcs {mission.name}: listening on UDP {transport.local_port}; run directory {run_dir}")
                _fly_session(run, gs, finished=VehicleDone(gs), watch=lambda: None, vehicle_timeout_s=args.wait)
    except KeyboardInterrupt:
        run.end("aborted", "interrupted by the user (Ctrl-C or SIGTERM)")
    return _conclude(run, handler, controller, run_dir, "booster gcs")


def _conclude(run: Run, handler: logging.Handler, controller: str, run_dir: Path, command: str) -> int:
    """However the run ended: the report, the log closed, the summary, and the exit code."""
    try:
        report = _finish(run, controller=controller)
    finally:
        log.removeHandler(handler)
        handler.close()
    print(summary_text(report, str(run_dir)), flush=True)
    if report["outcome"] == "error":
        print(f"{command}: {report['outcome_reason']}", file=sys.stderr)
    return _exit_code(run, report)


def add_arguments(fly_parser: argparse.ArgumentParser, gcs_parser: argparse.ArgumentParser) -> None:
    for parser in (fly_parser, gcs_parser):
        parser.add_argument("mission", type=Path, help="mission YAML file")
        parser.add_argument(
            "--set", action="append", metavar="KEY=VALUE", help="override a mission value, e.g. target.name=deck"
        )
        parser.add_argument("--out", type=Path, default=None, help="run directory (default runs/<mission>-<time>)")
        parser.add_argument("--viewer", action="store_true", help="spawn the rerun viewer and stream to it live")
        parser.add_argument("--connect", metavar="URL", default=None, help="stream to a running rerun viewer at URL")
        parser.add_argument("--no-rerun", action="store_true", help="no rerun sink (telemetry.rrd is not written)")
        parser.add_argument(
            "--wait", type=float, default=VEHICLE_TIMEOUT_S, metavar="S", help="seconds to wait for the vehicle"
        )
    fly_parser.add_argument("--seed", type=int, default=1, help="random seed (dispersions, noise, turbulence)")
    fly_parser.add_argument("--controller", choices=("pid", "mpc"), default=None, help="sets fsw.controller")
    fly_parser.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lockstep")
    fly_parser.add_argument("--speed", type=float, default=1.0, help="real-time speed factor (with --realtime)")
    gcs_parser.add_argument("--port", type=int, default=p.GCS_PORT, help="UDP port to listen on")
    gcs_parser.add_argument("--host", default=p.LOCALHOST, help="address to bind")
    gcs_parser.add_argument(
        "--sim-dir",
        type=Path,
        default=None,
        help="the plant's and FSW's --out directory: the plant's verdict and truth, and FSW timing, for the report",
    )
