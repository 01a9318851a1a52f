"""`scamp-station show FOLDER`: any session folder again, a crashed one too; bad folders
are one line and exit status 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from station.commands.main import main
from station.runtime import frame_log
from tests.session_helpers import run_session

# one worker runs the module, so that its flight of large-maneuver (the module's fixture)
# is flown once and not on each worker a test lands on (pyproject's --dist loadgroup)
pytestmark = pytest.mark.xdist_group("show")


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


def test_show_reads_a_folder_an_older_station_wrote_with_frames_jsonl(
    park_folder, tmp_path, capsys
):
    """A folder from before frames.bin holds frames.jsonl: `show` counts its lines, and
    `show --frames` prints them as they are."""
    folder = tmp_path / park_folder.name
    shutil.copytree(park_folder, folder)
    for name in ("summary.json", "summary.txt"):  # a crash: the summary says the count
        (folder / name).unlink()
    records = list(frame_log.records(folder))
    older = "".join(json.dumps(r, default=list) + "\n" for r in records)
    (folder / "frames.jsonl").write_text(older)
    (folder / "frames.bin").unlink()
    assert main(["show", str(folder), "--no-plots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].endswith(f"; {len(records)} frames in frames.jsonl"), lines
    assert not any("frames" in ln for ln in lines if ln.startswith("note: ")), lines
    assert main(["show", str(folder), "--frames"]) == 0
    assert capsys.readouterr().out == older


def test_show_reads_a_folder_a_crash_cut_off(park_folder, tmp_path, capsys):
    """No summary, frames.bin ending mid-record, telemetry.csv mid-line, session.mcap without its
    summary: each said in one line, the pictures drawn from what is whole."""
    folder = tmp_path / park_folder.name
    shutil.copytree(park_folder, folder)
    for name in ("summary.json", "summary.txt", "session.png"):
        (folder / name).unlink()
    for name in ("frames.bin", "telemetry.csv", "session.mcap"):
        data = (folder / name).read_bytes()
        cut = len(data) * 2 // 3
        while data[cut - 1 : cut] in (b"\n", b"\r"):  # mid-line, as a crash cuts it
            cut += 1
        (folder / name).write_bytes(data[:cut])
    assert main(["show", str(folder)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "session large-maneuver: no summary (it did not finish)"
    assert lines[1].endswith("frames in frames.bin")
    notes = [ln for ln in lines if ln.startswith("note: ")]
    assert any("no summary.json" in n for n in notes)
    assert any(n.startswith("note: frames.bin ends in a record cut off") for n in notes)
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


def _legend(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def test_path_png_draws_what_the_session_is_about(park_folder) -> None:
    """The large maneuver from above, in mm: measured on top of the truth, start and end
    with their headings, every target with Level 1's 1 mm circle, the current's arrow."""
    from matplotlib.patches import Circle

    from station.session.records.folder import SessionFolder, with_session_file
    from station.session.records.plots import marks_from, path_drawing

    folder = SessionFolder.read(park_folder)
    marks = with_session_file(
        marks_from(folder.summary, folder.name, folder.telemetry), park_folder / "session.toml"
    )
    assert marks.tolerance_mm == 1.0 and marks.current_mm_s is not None
    (ax,) = path_drawing(folder.telemetry, folder.truth, marks).axes
    assert ax.get_xlabel() == "x (mm, world)" and ax.get_ylabel() == "y (mm, world)"
    labels = _legend(ax)
    for label in ("measured (POSE)", "true (truth log)", "start, its heading",
                  "end, its heading", "target", "intermediate targets"):  # fmt: skip
        assert label in labels, labels
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert lines["measured (POSE)"].get_zorder() > lines["true (truth log)"].get_zorder()
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(circles) == 6 and all(c.get_radius() == 1.0 for c in circles)  # six legs
    texts = [t.get_text() for t in ax.texts]
    assert "current 20.0 mm/s" in texts, texts
    # the axes hold the path and no more than a margin of blank around it
    x0, x1 = ax.get_xlim()
    assert x0 < 0 < 1000 < x1 and x1 - x0 < 1.5 * 1000


def test_session_png_marks_each_correction_and_switch(park_folder) -> None:
    from station.session.records.folder import SessionFolder
    from station.session.records.plots import Marks, marks_from, session_drawing

    folder = SessionFolder.read(park_folder)
    # large-maneuver lands its last leg within Level 1's tolerance: one correction added
    summary = {**folder.summary, "correction_times": [120.5]}
    marks = marks_from(summary, folder.name, folder.telemetry)
    assert marks.corrections == [120.5]
    two = Marks([10.0, 12.0], corrections=marks.corrections)
    fig = session_drawing(folder.telemetry, two)
    assert [ax.get_ylabel() for ax in fig.axes[:3]] == [
        f"pair {k}\n(8-bit units)" for k in (1, 2, 3)
    ]
    top = [t.get_text() for t in fig.axes[0].texts]
    assert {"L2 #1", "L2 #2", "L1 #1"} <= set(top), top
    assert _legend(fig.axes[0]) == ["prop 1", "prop 2", "Level 2", "Level 1 correction"]


def test_a_session_of_rotations_only_draws_its_attitude() -> None:
    import numpy as np

    from station.session.records.plots import Marks, Telemetry, path_drawing

    n = 50
    t = np.linspace(0, 58, n)
    yaw = np.linspace(0, 164, n)
    telemetry = Telemetry(
        t=t,
        position=np.zeros((n, 3)),
        attitude_deg=np.column_stack([np.zeros(n), np.zeros(n), yaw]),
        commands=np.zeros((n, 6)),
        target_position=np.zeros((n, 3)),
        target_attitude_deg=np.tile([0.0, 0.0, 180.0], (n, 1)),
        maneuver=np.ones(n),
    )
    fig = path_drawing(telemetry, None, Marks(title="tank", tolerance_deg=0.5))
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "yaw (deg, world)",
        "roll (deg, world)",
        "pitch (deg, world)",
    ]
    assert "+-0.5 deg (Level 1)" in _legend(fig.axes[0])
