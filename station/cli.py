"""scamp-station: the control station's command line.

Subcommands so far: `demo` (starts the emulated vehicle and checks it against the
protocol spec). Planning (`plan`) and tank-test sessions (`run`) come with the planner
and runtime issues.
"""

from __future__ import annotations

import argparse
import sys

from protocol import LinkError
from protocol.conformance import CheckResult, run_suite

from .sim_process import SimProcess


def cmd_demo(args: argparse.Namespace) -> int:
    print(f"starting scamp-sim (time scale {args.time_scale}) ...", flush=True)
    with SimProcess("--time-scale", str(args.time_scale)) as sim:
        print(f"vehicle on {sim.port}; running the protocol conformance suite", flush=True)

        def report(result: CheckResult) -> None:
            print("  " + result.line(), flush=True)

        results = run_suite(sim.port, report=report)
    passed = sum(r.passed for r in results)
    print(f"{passed} passed, {len(results) - passed} failed")
    return 0 if results and passed == len(results) else 1


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scamp-station", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="start the emulated vehicle and exercise the link")
    demo.add_argument(
        "--time-scale", type=int, default=4, help="vehicle clock speed-up for the demo (default 4)"
    )
    demo.set_defaults(func=cmd_demo)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except LinkError as err:
        print(f"scamp-station: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("scamp-station: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
