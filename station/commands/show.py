"""`scamp-station show FOLDER`: a session folder again, whole or cut off by a crash: its
summary, what is missing from it, and its pictures drawn anew from its files (session.png,
and path.png, the path from above)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scamp_cli import EXIT_BAD_INPUT, EXIT_PASSED

from ..session.records.folder import FolderError, SessionFolder


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("folder", type=Path, help="a session folder (results/NAME-STAMP)")
    ap.add_argument("--no-plots", action="store_true", help="the summary only")


def summary_text(folder: SessionFolder) -> str:
    if folder.summary_text is not None:
        return folder.summary_text.rstrip("\n")
    t = folder.telemetry.t
    lines = [f"session {folder.name}: no summary (it did not finish)"]
    if len(t):
        lines.append(
            f"{len(t)} POSEs recorded, vehicle time {t[0]:.2f} s to {t[-1]:.2f} s; "
            f"{folder.frames} frames in frames.jsonl"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    try:
        folder = SessionFolder.read(args.folder)
    except FolderError as err:
        print(f"scamp-station show: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(summary_text(folder))
    for note in folder.notes:
        print(f"note: {note}")
    if args.no_plots:
        return EXIT_PASSED
    if folder.telemetry.empty:
        print("no pictures: telemetry.csv has no POSE")
        return EXIT_PASSED
    try:
        written = folder.draw()
    except ImportError:
        print("no pictures: matplotlib is not installed (pip install '.[plot]')")
        return EXIT_PASSED
    except OSError as err:
        print(f"scamp-station show: cannot write the pictures in {folder.path}: {err.strerror}")
        return EXIT_BAD_INPUT
    print("pictures: " + ", ".join(str(p) for p in written))
    return EXIT_PASSED
