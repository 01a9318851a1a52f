"""`scamp-station show FOLDER`: a session folder again, whole or cut off by a crash: its
summary, what is missing from it, and its pictures drawn anew from its files (session.png,
and path.png, the path from above). `--frames`: every frame of its frames.bin as a JSON line
instead, as the link sent and received it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from scamp_cli import EXIT_BAD_INPUT, EXIT_PASSED

from ..runtime import frame_log
from ..session.records.folder import (
    OLDER_FRAME_LOG,
    FolderError,
    SessionFolder,
    frames_file_of,
)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("folder", type=Path, help="a session folder (results/NAME-STAMP)")
    ap.add_argument("--no-plots", action="store_true", help="the summary only")
    ap.add_argument(
        "--frames",
        action="store_true",
        help="print each frame of frames.bin as a JSON line (its times, direction, SEQ, "
        "message and fields), and nothing else",
    )


def summary_text(folder: SessionFolder) -> str:
    if folder.summary_text is not None:
        return folder.summary_text.rstrip("\n")
    t = folder.telemetry.t
    lines = [f"session {folder.name}: no summary (it did not finish)"]
    if len(t):
        lines.append(
            f"{len(t)} POSEs recorded, vehicle time {t[0]:.2f} s to {t[-1]:.2f} s; "
            f"{folder.frames} frames in {folder.frames_file}"
        )
    return "\n".join(lines)


def print_frames(folder: Path) -> int:
    """frames.bin as JSON lines on stdout (a folder from before frames.bin: its frames.jsonl
    as it is, the same lines); a folder without either, or a file that is not a frame log,
    in one line on stderr."""
    if frames_file_of(folder) == OLDER_FRAME_LOG:
        sys.stdout.write((folder / OLDER_FRAME_LOG).read_text(errors="replace"))
        return EXIT_PASSED
    try:
        contents = frame_log.read(folder)
    except FileNotFoundError:
        print(f"scamp-station show: {folder} has no {frame_log.FILE_NAME}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (frame_log.FrameLogError, OSError) as err:
        print(f"scamp-station show: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = sys.stdout
    for frame in contents.frames:
        out.write(json.dumps(frame.record(), default=list) + "\n")
    if contents.cut_off:
        note = f"note: {frame_log.FILE_NAME} ends in a record cut off: read up to it"
        print(note, file=sys.stderr)
    return EXIT_PASSED


def run(args: argparse.Namespace) -> int:
    if args.frames:
        return print_frames(args.folder)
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
