"""`scamp-station campaign FILE [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]`."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from scamp_cli import positive_int, stop_status, stop_words, text_file, writable_folder
from scamp_cli.keys import add_key_arguments

from ..session.spec.bundled_files import resolve
from ..session.spec.config import SessionError
from .metrics import Row

SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")  # Dask's comms


def _scheduler(text: str) -> str:
    """A Dask scheduler's address: SCHEME://HOST:PORT (tcp:// and the like)."""
    scheme, sep, rest = text.partition("://")
    if not sep or scheme not in SCHEMES or not rest:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a scheduler address (tcp://HOST:PORT, tls://HOST:PORT, or "
            f"another of Dask's {', '.join(SCHEMES)})"
        )
    return text


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign", help="a campaign file (TOML), or the name of a bundled one")
    add_key_arguments(p, "fly every run as a signed session, the embedded vehicles taking")
    for option, what in (
        ("--tls-ca", "the CA that signed the cluster's certificates"),
        ("--tls-cert", "this client's certificate"),
        ("--tls-key", "this client's private key"),
    ):
        p.add_argument(
            option,
            type=text_file,
            metavar="FILE",
            help=f"with --scheduler tls://...: {what} (PEM; Dask's TLS, all three needed)",
        )
    p.add_argument(
        "--workers",
        type=positive_int,
        help="worker processes of the LocalCluster started on this machine (default: the "
        "cores); not with --scheduler",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        type=_scheduler,
        help="submit to the Dask cluster of this scheduler (tcp://host:8786), whose "
        "workers have this project installed",
    )
    p.add_argument("--out", help="the campaign's folder (default: campaigns/NAME)")
    p.add_argument(
        "--resume", action="store_true", help="run only what the folder does not hold yet"
    )
    p.add_argument(
        "--limit",
        type=positive_int,
        metavar="N",
        help="fly only the first N runs (of a campaign of draws, a random sample of it); "
        "--resume without --limit flies the rest",
    )
    p.add_argument(
        "--dashboard",
        action="store_true",
        help="serve Dask's dashboard (on a free port of loopback for the local cluster) and "
        "print its address",
    )
    p.add_argument(
        "--keep-all",
        action="store_true",
        help="keep every run's session folder (by default those of the failed and the worst runs)",
    )


def _say_dashboard(address: str) -> None:
    print(f"Dask dashboard: {address}", flush=True)


def _signed(args: argparse.Namespace) -> tuple[tuple[str, Any], ...]:
    """--key as each run's [link] key (an absolute path: the runs' session files are
    elsewhere) and key_id."""
    if args.key is None:
        return ()
    return (("link.key", os.path.abspath(args.key)), ("link.key_id", args.key_id))


def run(args: argparse.Namespace) -> int:
    from .report import WORST, run_index, run_passed, worst_runs, write_report
    from .runner import assemble, prune_folders, run_campaign
    from .spec import CampaignError, load_campaign

    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as err:
        print(
            f"scamp-station campaign: needs {err.name}: pip install 'scamp-station[campaign]' "
            "(or -e '.[campaign]' in a checkout)",
            file=sys.stderr,
        )
        return 2
    tls = [args.tls_ca, args.tls_cert, args.tls_key]
    is_tls = args.scheduler is not None and args.scheduler.startswith("tls://")
    if any(tls) and not is_tls:
        print("scamp-station campaign: --tls-ca, --tls-cert and --tls-key are for "
              "--scheduler tls://HOST:PORT", file=sys.stderr)  # fmt: skip
        return 2
    if is_tls and not all(tls):
        print("scamp-station campaign: --scheduler tls://... needs --tls-ca, --tls-cert and "
              "--tls-key (the cluster's CA, this client's certificate and key)",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.workers is not None and args.scheduler is not None:
        print("scamp-station campaign: --workers is for the local cluster", file=sys.stderr)
        return 2
    try:
        campaign = load_campaign(resolve(args.campaign, "campaigns"))
    except (CampaignError, SessionError) as err:
        print(f"scamp-station campaign: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("campaigns") / campaign.name
    try:
        writable_folder(str(out))
    except argparse.ArgumentTypeError as err:
        print(f"scamp-station campaign: {err}", file=sys.stderr)
        return 2
    if args.limit is not None:
        campaign = campaign.first(args.limit)
    total = len(campaign.runs)
    print(f"campaign {campaign.name}: {total} runs of {campaign.base_name}, into {out}")
    progress, on_row = _progress(total)
    try:
        with progress:
            outcome = run_campaign(
                campaign,
                out,
                args.workers,
                args.scheduler,
                args.resume,
                on_row,
                dashboard=_say_dashboard if args.dashboard else None,
                signed=_signed(args),
                tls=(args.tls_ca, args.tls_cert, args.tls_key) if is_tls else None,
            )
    except FileExistsError as err:
        print(f"scamp-station campaign: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        table = assemble(out)
        done = 0 if table is None else table.num_rows
        print(f"scamp-station campaign: {stop_words()}; {done} finished runs kept in {out} "
              "(--resume goes on)", file=sys.stderr)  # fmt: skip
        return stop_status()
    except (OSError, RuntimeError) as err:  # distributed's own: the cluster failed
        print(f"scamp-station campaign: the cluster failed: {err}", file=sys.stderr)
        return 3
    table = assemble(out)
    report = write_report(campaign, out, table)
    rows = table.to_pylist()
    if not args.keep_all:
        keep = {run_index(r) for r in worst_runs(rows, WORST)} | {
            run_index(r) for r in rows if not run_passed(r)
        }
        prune_folders(out, keep)
    passed = sum(r["passed"] for r in rows)
    print(
        f"{passed} passed, {len(rows) - passed} failed ({outcome.ran} run now, "
        f"{outcome.skipped} before, {outcome.wall_s:.0f} s); table {out / 'results.parquet'}, "
        f"report {report}"
    )
    return 0 if passed == len(rows) else 1


def _progress(total: int) -> tuple[Any, Any]:
    """A rich progress bar (done, failed, rate, ETA) on a terminal; plain lines elsewhere."""
    try:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )
    except ImportError:  # pragma: no cover - rich is in the campaign extra
        import contextlib

        return contextlib.nullcontext(), None
    progress = Progress(
        TextColumn("runs"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed, {task.fields[rate]}"),
        TimeRemainingColumn(),
        disable=not sys.stdout.isatty(),
    )
    task = progress.add_task("runs", total=total, failed=0, rate="")
    counts = {"done": 0, "failed": 0}
    import time

    started = time.perf_counter()

    def on_row(run: Any, row: Row) -> None:
        counts["done"] += 1
        counts["failed"] += not row["passed"]
        rate = counts["done"] / max(1e-9, time.perf_counter() - started)
        progress.update(task, advance=1, failed=counts["failed"], rate=f"{rate:.2f} runs/s")
        if progress.disable and counts["done"] % 10 == 0:
            print(f"{counts['done']} of {total} runs, {counts['failed']} failed", flush=True)

    return progress, on_row
