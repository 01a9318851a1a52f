"""`scamp-station show FOLDER`: any session folder again, a crashed one too; bad folders
are one line and exit status 2."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from station.cli import main
from tests.session_helpers import run_session


@pytest.fixture(scope="module")
def park_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import asyncio

    from station.runtime.lockstep import lockstep_loop_factory

    out = tmp_path_factory.mktemp("show")
    with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
        result = runner.run(run_session("large-maneuver", out))
    return Path(result["folder"])


def test_show_prints_the_summary_and_draws_the_pictures_again(park_folder, tmp_path, capsys):
    folder = tmp_path / park_folder.name
    shutil.copytree(park_folder, folder)
    (folder / "session.png").unlink()
    assert main(["show", str(folder)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("session large-maneuver: PASS\n")
    assert out.splitlines()[:-1] == (folder / "summary.txt").read_text().splitlines()
    for name in ("session.png", "path.png"):
        png = (folder / name).read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 20_000
    assert "note:" not in out  # a whole folder: nothing missing


def test_show_reads_a_folder_a_crash_cut_off(park_folder, tmp_path, capsys):
    """No summary, frames.jsonl and telemetry.csv ending mid-line, session.mcap without its
    summary: each said in one line, the pictures drawn from what is whole."""
    folder = tmp_path / park_folder.name
    shutil.copytree(park_folder, folder)
    for name in ("summary.json", "summary.txt", "session.png"):
        (folder / name).unlink()
    for name in ("frames.jsonl", "telemetry.csv", "session.mcap"):
        data = (folder / name).read_bytes()
        (folder / name).write_bytes(data[: len(data) * 2 // 3])
    assert main(["show", str(folder)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "session large-maneuver: no summary (it did not finish)"
    assert lines[1].endswith("frames in frames.jsonl")
    notes = [ln for ln in lines if ln.startswith("note: ")]
    assert any("no summary.json" in n for n in notes)
    assert any(n.startswith("note: frames.jsonl ends in a line cut off") for n in notes)
    assert any(n.startswith("note: telemetry.csv ends in a line cut off") for n in notes)
    assert any(n.startswith("note: session.mcap was cut off before its summary") for n in notes)
    assert (folder / "session.png").exists() and (folder / "path.png").exists()


@pytest.mark.parametrize("kind", ["missing", "file", "empty"])
def test_show_refuses_what_is_not_a_session_folder_in_one_line(kind, tmp_path, capsys):
    target = tmp_path / "x"
    if kind == "file":
        target.write_text("not a folder\n")
    elif kind == "empty":
        target.mkdir()
    assert main(["show", str(target)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    assert line.startswith("scamp-station show: ")
    assert {"missing": "no such folder", "file": "is a file", "empty": "not a session folder"}[
        kind
    ] in line


def test_show_draws_a_folder_whose_telemetry_has_no_target_columns(park_folder, tmp_path, capsys):
    """A folder written before telemetry.csv kept the targets: drawn without them."""
    import csv

    folder = tmp_path / park_folder.name
    shutil.copytree(park_folder, folder)
    rows = list(csv.reader((folder / "telemetry.csv").read_text().splitlines()))
    kept = [i for i, name in enumerate(rows[0]) if not name.startswith("target_")]
    with open(folder / "telemetry.csv", "w", newline="") as f:
        csv.writer(f).writerows([[row[i] for i in kept] for row in rows])
    (folder / "session.png").unlink()
    assert main(["show", str(folder)]) == 0
    assert "note:" not in capsys.readouterr().out
    assert (folder / "session.png").read_bytes().startswith(b"\x89PNG")
