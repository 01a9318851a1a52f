"""A session folder read back: what a session left, whole or cut off by a crash. Each file
is read as far as it is whole, and what is missing or cut off is said in one line."""

from __future__ import annotations

import contextlib
import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scamp_cli.json_documents import JsonObject

from ...runtime import frame_log
from .plots import Marks, Telemetry, marks_from, path_figure, session_figure, telemetry_from

#: the files a session folder may hold; one of the first three makes a folder a session's
SESSION_FILES = (frame_log.FILE_NAME, "telemetry.csv", "summary.json", "session.toml")
OLDER_FRAME_LOG = "frames.jsonl"  # the frame log of a folder an older station wrote
MCAP_MAGIC = b"\x89MCAP0\r\n"


class FolderError(Exception):
    """The folder cannot be read as a session folder at all."""


@dataclass
class SessionFolder:
    path: Path
    name: str
    summary: JsonObject | None
    summary_text: str | None
    telemetry: Telemetry
    truth: np.ndarray | None  # (n, 4): t, x, y, z, where the emulator's truth log is
    frames: int  # whole records of frames.bin
    notes: list[str] = field(default_factory=list)  # what is missing or cut off
    frames_file: str = frame_log.FILE_NAME  # frames.jsonl in a folder an older station wrote

    @classmethod
    def read(cls, path: Path, checked: bool = True) -> SessionFolder:
        """`checked`: also read frames.bin record by record and session.mcap's ending, for
        what a crash cut off (`show`); a session that just wrote its folder reads only what
        its pictures need."""
        if not path.exists():
            raise FolderError(f"{path}: no such folder")
        if not path.is_dir():
            raise FolderError(f"{path} is a file, not a session folder")
        if not any((path / f).exists() for f in SESSION_FILES[:3]):
            raise FolderError(
                f"{path} is not a session folder (it has none of {', '.join(SESSION_FILES[:3])})"
            )
        notes: list[str] = []
        summary = _summary(path, notes)
        text_path = path / "summary.txt"
        summary_text = text_path.read_text() if text_path.exists() else None
        name = str(summary["session"]) if summary else path.name.rsplit("-", 2)[0]
        telemetry = _telemetry(path, notes)
        frames_file = frames_file_of(path)
        frames = _count_frames(path / frames_file, notes) if checked else 0
        truth = _truth(path, notes)
        if checked:
            _check_mcap(path / "session.mcap", notes)
        return cls(path, name, summary, summary_text, telemetry, truth, frames, notes, frames_file)

    def draw(self) -> list[Path]:
        """session.png and path.png in the folder, from its files (needs matplotlib)."""
        marks = with_session_file(
            marks_from(self.summary, self.name, self.telemetry), self.path / "session.toml"
        )
        session_png, path_png = self.path / "session.png", self.path / "path.png"
        session_figure(self.telemetry, marks, session_png)
        path_figure(self.telemetry, self.truth, marks, path_png)
        return [session_png, path_png]


def frames_file_of(folder: Path) -> str:
    """The folder's frame log: frames.bin, or frames.jsonl where an older station wrote the
    folder (and no frames.bin is there)."""
    if not (folder / frame_log.FILE_NAME).exists() and (folder / OLDER_FRAME_LOG).exists():
        return OLDER_FRAME_LOG
    return frame_log.FILE_NAME


def draw_pictures(folder: Path) -> list[Path]:
    """session.png and path.png of a session folder as its files stand (needs matplotlib):
    what a session draws at its end, in its planning worker."""
    return SessionFolder.read(folder, checked=False).draw()


def load_the_pictures_library() -> None:
    """Import matplotlib for the pictures (0.8 s), ahead of them, where there is time."""
    from .plots import pyplot

    with contextlib.suppress(ImportError):  # not installed: the pictures say so when drawn
        pyplot()


def with_session_file(marks: Marks, path: Path) -> Marks:
    """The pictures' marks with what the folder's session.toml says: Level 1's tolerances
    (where it corrects), and the water current where the summary measured none. A file
    that cannot be read adds nothing (the pictures are drawn without it)."""
    from dataclasses import replace

    from ..spec.config import SessionError, load

    try:
        session = load(path)
    except (SessionError, OSError):
        return marks
    level1 = session.level1
    current = marks.current_mm_s
    if current is None and any(session.current_mm_s):
        current = tuple(float(v) for v in session.current_mm_s)  # type: ignore[assignment]
    return replace(
        marks,
        tolerance_mm=level1.tolerance_mm if level1.enabled else None,
        tolerance_deg=level1.tolerance_deg if level1.enabled else None,
        current_mm_s=current,
    )


def _summary(path: Path, notes: list[str]) -> JsonObject | None:
    f = path / "summary.json"
    if not f.exists():
        notes.append("no summary.json: the session did not finish (it crashed or was killed)")
        return None
    try:
        summary = json.loads(f.read_text())
    except ValueError as err:
        notes.append(f"summary.json cannot be read ({err}): shown without it")
        return None
    return summary if isinstance(summary, dict) else None


def _whole_lines(f: Path, notes: list[str]) -> list[str]:
    """The lines of a file written line by line, without a last line cut off."""
    text = f.read_text(errors="replace")
    lines = text.splitlines()
    if text and not text.endswith("\n"):
        notes.append(f"{f.name} ends in a line cut off (line {len(lines)}): read up to it")
        lines.pop()
    return lines


def _count_lines(f: Path, notes: list[str]) -> int:
    """The whole JSON lines of an older station's frames.jsonl."""
    lines = _whole_lines(f, notes)
    for n, line in enumerate(lines, 1):
        try:
            json.loads(line)
        except ValueError:
            notes.append(f"{f.name} line {n} is not JSON: read up to it")
            return n - 1
    return len(lines)


def _count_frames(f: Path, notes: list[str]) -> int:
    if not f.exists():
        notes.append(f"no {f.name}")
        return 0
    if f.name == OLDER_FRAME_LOG:
        return _count_lines(f, notes)
    try:
        contents = frame_log.read(f)
    except frame_log.FrameLogError as err:
        notes.append(str(err))
        return 0
    n = len(contents.frames)
    if contents.cut_off:
        notes.append(f"{f.name} ends in a record cut off (after frame {n}): read up to it")
    return n


def _telemetry(path: Path, notes: list[str]) -> Telemetry:
    f = path / "telemetry.csv"
    rows: list[list[str]] = []
    header: list[str] = ["vehicle_t"]
    if f.exists():
        lines = _whole_lines(f, notes)
        table = list(csv.reader(lines))
        if table:
            header, rows = table[0], table[1:]
    else:
        notes.append("no telemetry.csv: no POSE was recorded")
    try:
        return telemetry_from(header, rows)
    except ValueError as err:
        notes.append(f"telemetry.csv cannot be read ({err})")
        return telemetry_from(header, [])


def _truth(path: Path, notes: list[str]) -> np.ndarray | None:
    f = path / "truth.jsonl"
    if not f.exists():
        return None  # a vehicle on a port: no truth to show
    out = []
    for line in _whole_lines(f, notes):
        try:
            record = json.loads(line)
        except ValueError:
            notes.append("truth.jsonl has a line that is not JSON: read up to it")
            break
        if isinstance(record, dict) and "t" in record:
            out.append([record["t"], *record["p"]])
    return np.array(out, dtype=float) if out else None


def _check_mcap(f: Path, notes: list[str]) -> None:
    """A whole MCAP file ends with its magic; one a crash cut off does not (Foxglove reads
    it up to its last whole chunk)."""
    if not f.exists():
        notes.append("no session.mcap")
        return
    with open(f, "rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - len(MCAP_MAGIC)))
        tail = fh.read()
    if head != MCAP_MAGIC:
        notes.append("session.mcap is not an MCAP file")
    elif tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        notes.append(
            "session.mcap was cut off before its summary (the session did not close it): "
            "Foxglove reads it up to its last whole chunk"
        )
