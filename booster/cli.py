"""`booster`: one console script, a subcommand per process.

Exit codes: 0 success (landed, or an open-loop run that finished), 1 a run that ended any other way,
2 a usage or mission-file error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from booster.errors import MissionError

if TYPE_CHECKING:
    from booster.mission import Mission

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


def _mission(args: argparse.Namespace) -> Mission:
    # Here, not at the top: pydantic is a fifth of a second of every process's start, and `booster plant`
    # hands out its port before it (the FSW it lets start loads while the plant does).
    from booster.mission import load_mission

    overrides = tuple(args.set or ())
    controller = getattr(args, "controller", None)
    if controller:
        overrides = (*overrides, f"fsw.controller={controller}")
    return load_mission(args.mission, overrides)


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", type=Path, help="mission YAML file")
    parser.add_argument("--seed", type=int, default=1, help="random seed (dispersions, noise, turbulence)")
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a mission value, e.g. simulation.time_limit_s=60",
    )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from plant.open_loop import run_open_loop

    mission = _mission(args)
    result = run_open_loop(mission, args.seed, args.out, args.duration)
    print(
        f"{mission.name}: {result.outcome} after {result.duration_s:.2f} s ({result.reason}); "
        f"truth in {args.out / 'truth.csv'}"
    )
    return EXIT_OK


def _cmd_plant(args: argparse.Namespace) -> int:
    from booster.link import LOCKSTEP_SPIN_S, UdpTransport

    # The port first, for launchers using --port 0: the mission, the physics' imports and kernels load (seconds on a
    # first run, which compiles them) while the FSW started on this line loads its own. A mission that does not
    # load still ends this process with the usage error.
    spin_s = 0.0 if args.realtime else LOCKSTEP_SPIN_S
    if args.socket_fd is None:
        udp = UdpTransport(args.host, args.port, spin_s=spin_s)
    else:
        try:
            udp = UdpTransport.inherited(args.socket_fd, spin_s)
        except ValueError as error:
            print(f"booster plant: --socket-fd: {error}", file=sys.stderr)
            return EXIT_USAGE
    print(f"port {udp.local_port}", flush=True)
    mission = _mission(args)
    from plant.server import serve

    return serve(mission, seed=args.seed, out_dir=args.out, realtime=args.realtime, speed=args.speed, transport=udp)


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def _cmd_fsw(args: argparse.Namespace) -> int:
    from fsw.executive import serve
    from fsw.params import ParamError

    mission = _mission(args)
    try:
        return serve(
            mission,
            plant_address=args.plant,
            gcs_address=args.gcs,
            out_dir=args.out,
            realtime=args.realtime,
            speed=args.speed,
        )
    except ParamError as error:  # the mission's fsw.parameters, checked against the table before anything runs
        print(f"booster fsw: {args.mission}: fsw.parameters: {error}", file=sys.stderr)
        return EXIT_USAGE


def _cmd_fly(args: argparse.Namespace) -> int:
    from groundstation.launcher import fly

    return fly(args)


def _cmd_gcs(args: argparse.Namespace) -> int:
    from groundstation.launcher import gcs

    return gcs(args)


def _cmd_compare(args: argparse.Namespace) -> int:
    from experiments.compare import (
        DEFAULT_DISTURBANCES_N_M,
        CompareError,
        check_disturbances,
        compare,
        parse_controllers,
    )

    try:
        controllers = parse_controllers(args.controllers)
        disturbances = check_disturbances(DEFAULT_DISTURBANCES_N_M if args.disturbance is None else args.disturbance)
    except CompareError as error:
        print(f"booster compare: {error}", file=sys.stderr)
        return EXIT_USAGE

    def progress(row: dict[str, object]) -> None:
        print(
            f"{row['controller']} {row['settings']} {row['disturbance_n_m']:g} N m: pitch error mean "
            f"{row['pitch_error_mean_deg']} max {row['pitch_error_max_deg']} deg, {row['outcome']}",
            flush=True,
        )

    compare(args.mission, controllers, disturbances, args.seed, args.out, tuple(args.set or ()), progress)
    print(f"compare.json, compare.md and the plots in {args.out}")
    return EXIT_OK


# The process subcommands: their parser needs nothing of the ground station's (its import is a tenth of a
# second of every plant's and FSW's start-up, which a lockstep flight's wall time includes).
_PROCESS_COMMANDS = frozenset({"simulate", "plant", "fsw", "compare"})


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole parser; for one of _PROCESS_COMMANDS, fly and gcs without their arguments."""
    parser = argparse.ArgumentParser(prog="booster", description="Reusable-booster landing SITL over MAVLink")
    sub = parser.add_subparsers(dest="command", required=True)

    simulate = sub.add_parser("simulate", help="open-loop physics with the mission's actuator schedule")
    _add_common(simulate)
    simulate.add_argument("--out", type=Path, required=True, help="run directory for truth.csv")
    simulate.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    simulate.set_defaults(handler=_cmd_simulate)

    plant = sub.add_parser("plant", help="the physics as a MAVLink HIL server")
    _add_common(plant)
    from booster.protocol import LOCALHOST, PLANT_PORT

    plant.add_argument("--port", type=int, default=PLANT_PORT, help="UDP port to listen on (0: pick a free one)")
    plant.add_argument("--host", default=LOCALHOST, help="address to bind")
    plant.add_argument(
        "--socket-fd",
        type=int,
        default=None,
        metavar="FD",
        help="serve on this bound UDP socket, inherited from a launcher, instead of binding --host and --port",
    )
    plant.add_argument("--out", type=Path, default=Path("runs/plant"), help="where truth.csv goes")
    plant.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lockstep")
    plant.add_argument("--speed", type=float, default=1.0, help="real-time speed factor")
    plant.set_defaults(handler=_cmd_plant)

    from booster.protocol import GCS_PORT

    fsw = sub.add_parser("fsw", help="the flight software: fixed-rate loop between a plant and a ground station")
    _add_common(fsw)
    fsw.add_argument("--plant", type=_address, default=(LOCALHOST, PLANT_PORT), help="plant HOST:PORT")
    fsw.add_argument("--gcs", type=_address, default=(LOCALHOST, GCS_PORT), help="ground station HOST:PORT")
    fsw.add_argument("--out", type=Path, default=Path("runs/fsw"), help="where nav.csv and fsw.json go")
    fsw.add_argument("--controller", choices=("pid", "mpc"), default=None, help="sets fsw.controller")
    fsw.add_argument("--realtime", action="store_true", help="own fixed-rate loop on the wall clock")
    fsw.add_argument("--speed", type=float, default=1.0, help="real-time speed factor (as the plant's)")
    fsw.set_defaults(handler=_cmd_fsw)

    compare = sub.add_parser(
        "compare", help="the thesis's PID-against-MPC experiment: each controller and setting, with disturbances"
    )
    _add_common(compare)
    compare.add_argument("--controllers", default="pid,mpc", help="comma-separated: pid, mpc (default both)")
    compare.add_argument(
        "--disturbance",
        type=float,
        nargs="+",
        default=None,
        metavar="N_M",
        help="constant body-y disturbance moments to fly besides none (default 1e4 1e5 1e6)",
    )
    compare.add_argument("--out", type=Path, required=True, help="where compare.json, compare.md and PNGs go")
    compare.set_defaults(handler=_cmd_compare)

    fly = sub.add_parser("fly", help="plant, flight software and ground station: one whole flight")
    gcs = sub.add_parser("gcs", help="the ground station alone, for a flight software started by hand")
    if command not in _PROCESS_COMMANDS:
        from groundstation.launcher import add_arguments

        add_arguments(fly, gcs)
    fly.set_defaults(handler=_cmd_fly)
    gcs.set_defaults(handler=_cmd_gcs)
    return parser


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else argv
    parser = build_parser(words[0] if words else None)
    args = parser.parse_args(argv)
    if getattr(args, "speed", 1.0) <= 0:
        parser.error("--speed must be positive")
    try:
        return int(args.handler(args))
    except MissionError as error:
        print(f"booster: mission error:\n{error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("booster: interrupted", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
