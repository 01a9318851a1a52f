"""scamp-conformance PORT: check a vehicle against the protocol (docs/protocol.md); exit 0
only if every check passes."""

from __future__ import annotations

import sys

from scamp_cli import OneLineParser, exit_status_of, positive_int

from ..vehicle import DEFAULT_BAUD
from .checks import CheckResult, run_suite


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
    args = ap.parse_args(argv)

    def report(result: CheckResult) -> None:
        print(result.line(), flush=True)

    def body() -> int:
        results = run_suite(args.port, args.baud, report)
        passed = sum(r.passed for r in results)
        failed = len(results) - passed
        print(f"{passed} passed, {failed} failed")
        return 0 if failed == 0 and passed > 0 else 1

    return exit_status_of("scamp-conformance", body)


if __name__ == "__main__":
    sys.exit(main())
