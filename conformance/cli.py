"""scamp-conformance PORT: check a vehicle against the protocol (docs/protocol.md); exit 0
only if every check passes."""

from __future__ import annotations

import sys

from protocol.vehicle import DEFAULT_BAUD
from scamp_cli import OneLineParser, exit_status_of, positive_int
from scamp_cli.keys import add_key_arguments, read_key

from .checks import CheckResult, run_suite
from .signed_checks import run_signed_suite


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(
        version=True,
        prog="scamp-conformance",
        description="Check a vehicle on a serial port against the SCAMP protocol's vehicle "
        "behaviour (docs/protocol.md in the project).",
    )
    ap.add_argument(
        "port",
        help="serial port or pyserial URL (/dev/ttyUSB0, /dev/pts/3, "
        "socket://host:port, spy:///dev/pts/3)",
    )
    ap.add_argument(
        "--baud",
        type=positive_int,
        default=DEFAULT_BAUD,
        help=f"line rate (default {DEFAULT_BAUD})",
    )
    add_key_arguments(ap, "check the vehicle's")
    args = ap.parse_args(argv)

    def report(result: CheckResult) -> None:
        print(result.line(), flush=True)

    def body() -> int:
        if args.key is not None:  # the signed sessions' checks (docs/protocol.md)
            results = run_signed_suite(
                args.port, read_key(args.key), args.key_id, args.baud, report
            )
        else:
            results = run_suite(args.port, args.baud, report)
        passed = sum(r.passed for r in results)
        failed = len(results) - passed
        print(f"{passed} passed, {failed} failed")
        return 0 if failed == 0 and passed > 0 else 1

    return exit_status_of("scamp-conformance", body)


if __name__ == "__main__":
    sys.exit(main())
