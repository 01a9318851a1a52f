"""scamp-station: the control station's command line.

Subcommands: `plan` (a motion script and its exact end point), `figures` (the paper's
Figures 3-8), `accuracy` (terminal error against eps), `run` (a tank-test session), `demo`
(the bundled sessions on the emulated vehicle), `campaign` (many sessions on Dask),
`identify` (the vehicle's props and calibration, measured), `show` (a session folder
again), `watch` (what a vehicle says, commanding nothing), `pilot` (the vehicle flown by
hand, with two sticks), `conformance-demo` (the
emulated vehicle checked against the protocol spec).
"""

from __future__ import annotations

import argparse
import sys
from typing import Protocol

from conformance import CheckResult, run_suite
from scamp_cli import (
    EXIT_BAD_INPUT,
    OneLineParser,
    exit_status_of,
    output_file,
    positive_int,
    time_scale,
    writable_folder,
)
from scamp_cli.keys import KeyFileError, add_key_arguments, write_key

from ..campaign import cli as campaign_cli
from ..runtime.sim_process import SimProcess
from . import identify as identify_cli
from . import pilot as pilot_cli
from . import plan as plan_cli
from . import run as run_cli
from . import show as show_cli
from . import watch as watch_cli


def cmd_conformance_demo(args: argparse.Namespace) -> int:
    print(f"starting scamp-sim (time scale {args.time_scale}) ...", flush=True)
    with SimProcess("--time-scale", str(args.time_scale)) as sim:
        print(f"vehicle on {sim.port}; running the protocol conformance suite", flush=True)

        def report(result: CheckResult) -> None:
            print("  " + result.line(), flush=True)

        results = run_suite(sim.port, report=report)
    passed = sum(r.passed for r in results)
    print(f"{passed} passed, {len(results) - passed} failed")
    return 0 if results and passed == len(results) else 1


def cmd_sessions(args: argparse.Namespace) -> int:
    """The bundled sessions (or campaigns) with their descriptions, or one of them whole."""
    from ..session.spec.bundled_files import bundled, description

    kind = "campaigns" if args.campaigns else "sessions"
    files = bundled(kind)
    if args.action == "show":
        if args.name not in files:
            print(
                f"scamp-station sessions: no bundled {kind[:-1]} {args.name!r} (bundled ones: "
                f"{', '.join(files)})",
                file=sys.stderr,
            )
            return 2
        sys.stdout.write(files[args.name].read_text())
        return 0
    if args.name is not None:
        print(f"scamp-station sessions: {args.name!r}: did you mean 'show {args.name}'?",
              file=sys.stderr)  # fmt: skip
        return 2
    width = max(map(len, files), default=0)
    for name, path in files.items():
        print(f"{name:{width}}  {description(path)}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from ..planning.figures import paper_figures

    for path in paper_figures(args.folder):
        print(path)
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    from ..planning.figures import accuracy_table, plot_accuracy, slope

    rows = accuracy_table()
    print("eps       script (a), gamma_f = eps*g   script (b), gamma_f = eps^2*g")
    for (eps, ea), (_, eb) in zip(rows["a"], rows["b"], strict=True):
        print(f"{eps:<9g} {ea:<29.3e} {eb:.3e}")
    print(
        f"log-log slope: (a) {slope(rows['a']):.2f} (paper: 2), (b) {slope(rows['b']):.2f} "
        "(paper: 3)"
    )
    if args.plot:
        plot_accuracy(rows, args.plot)
        print(args.plot)
    return 0


class CommandModule(Protocol):
    """A subcommand's own module: its arguments, and what it does with them."""

    def add_arguments(self, ap: argparse.ArgumentParser, /) -> None: ...

    def run(self, args: argparse.Namespace, /) -> int: ...


def cmd_keygen(args: argparse.Namespace) -> int:
    """A key for `--key` (the station) and `scamp-sim --key` (the vehicle): the same file on
    both ends, copied out of band; its content is never printed."""
    try:
        write_key(args.file)
    except KeyFileError as err:
        print(f"scamp-station keygen: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"key written to {args.file} (mode 0600; give both ends the same file)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="scamp-station", description=__doc__.splitlines()[0], version=True)
    sub = ap.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    def command(name: str, help_text: str, module: CommandModule) -> None:
        parser = sub.add_parser(name, help=help_text)
        module.add_arguments(parser)
        parser.set_defaults(func=module.run)

    command("plan", "plan a motion script and report its exact end point", plan_cli)
    figs = sub.add_parser("figures", help="regenerate the paper's Figures 3-8 as PNG files")
    figs.add_argument(
        "folder",
        type=lambda text: writable_folder(text, "folder"),
        help="where to write figure3.png .. figure8.png (made if need be)",
    )
    figs.set_defaults(func=cmd_figures)
    acc = sub.add_parser("accuracy", help="terminal error of scripts (a) and (b) against eps")
    acc.add_argument("--plot", metavar="PNG", type=output_file, help="also write the log-log plot")
    acc.set_defaults(func=cmd_accuracy)
    sessions = sub.add_parser(
        "sessions",
        help="list the bundled sessions (or, with 'show NAME', print one to copy and edit)",
    )
    sessions.add_argument("action", nargs="?", choices=["show"], help="show NAME: print one")
    sessions.add_argument("name", nargs="?", help="the bundled session (or campaign) to show")
    sessions.add_argument("--campaigns", action="store_true", help="the bundled campaigns instead")
    sessions.set_defaults(func=cmd_sessions)
    run = sub.add_parser("run", help="run a tank-test session file")
    run_cli.add_run_arguments(run)
    run.set_defaults(func=run_cli.cmd_run)
    demo = sub.add_parser("demo", help="run the bundled sessions on the emulated vehicle")
    demo.add_argument(
        "--time-scale",
        type=time_scale,
        help="run the sessions in real time at this time scale, a rehearsal for hardware (at "
        "K the vehicle's 500 ms watchdog is 500/K ms of wall time, and the machine must keep "
        "up with that); by default they run lockstep, as fast as the CPU allows",
    )
    demo.add_argument("--out", default="results", help="folder for session folders")
    add_key_arguments(demo, "fly each session as a signed one, the embedded vehicles taking")
    demo.add_argument(
        "--jobs",
        type=positive_int,
        default=2,
        help="sessions run at once, each with its own emulated vehicle (default 2, for "
        "two cores; 1 runs them one after another)",
    )
    demo.set_defaults(func=run_cli.cmd_demo)
    command("campaign", "run a campaign of sessions on Dask: a table and a report", campaign_cli)
    command(
        "identify", "measure the vehicle's props and calibration; write its profile", identify_cli
    )
    command("show", "a session folder again: its summary, and its pictures drawn anew", show_cli)
    command("watch", "show what a vehicle says (STATUS, POSE, link), commanding nothing", watch_cli)
    command(
        "pilot", "fly the vehicle by hand: two sticks, brackets for a lost direction", pilot_cli
    )
    keygen = sub.add_parser(
        "keygen", help="write a new random key for signed sessions (mode 0600), never shown"
    )
    keygen.add_argument("file", help="the key file to make (it must not exist)")
    keygen.set_defaults(func=cmd_keygen)
    conf = sub.add_parser(
        "conformance-demo", help="start the emulated vehicle and run the protocol conformance suite"
    )
    conf.add_argument(
        "--time-scale", type=time_scale, default=4, help="vehicle clock speed-up (default 4)"
    )
    conf.set_defaults(func=cmd_conformance_demo)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return exit_status_of("scamp-station", lambda: int(args.func(args)))


if __name__ == "__main__":
    sys.exit(main())
