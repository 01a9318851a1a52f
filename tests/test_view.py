"""What the operator sees: on a terminal a live panel with the maneuver's progress, the pose
against its target, the prop commands, speeds and health, and the link; plain lines
otherwise."""

import io

from rich.console import Console

import protocol as p
from station.planning.authority import Authority
from station.planning.poses import target_matrix
from station.session.records.progress import SessionProgress
from station.session.records.view import SessionView, health_text, progress_text


def test_health_marks_each_failed_prop_by_number() -> None:
    assert health_text(0b001111) == "1 2 3 4 5x 6x"
    assert health_text(0b111111) == "1 2 3 4 5 6"


def test_progress_is_the_share_of_the_flight_flown() -> None:
    assert progress_text(14.0, 10.0, 16.0, width=8) == "[##......]  25% of 16.0 s"
    assert progress_text(9.0, 10.0, 16.0, width=8).startswith("[........]   0%")
    assert progress_text(30.0, 10.0, 16.0, width=8).startswith("[########] 100%")


def test_the_live_panel_shows_progress_pose_against_target_commands_health_and_link() -> None:
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=140, color_system=None)
    view = SessionView("park", live=True, console=console)
    state = SessionProgress(
        Authority.parse("a"),
        maneuvers=2,
        maneuver_index=1,
        activity="leg: park-a",
        legs=4,
        legs_done=1,
        flight=(10.0, 16.0),
        target=target_matrix(0.0, 0.05, 0.0, 0.0),
    )
    view.pose(p.Pose(time_ms=13_950, position_um=(0, 40_000, 0)), state)
    status = p.Status(time_ms=14_000, prop_ok=0b001111, prop_speeds=(10, -10, 0, 0, 0, 0))
    view.status(status, {"lost": 0, "crc_errors": 2}, state, (12, -12, 30, 30, 0, 0))
    view.event("Level 2: prop 5 failed [bold]")  # an event's brackets are not markup
    view.close()
    text = out.getvalue()
    for shown in (
        "1 of 2: leg: park-a",
        "[#####...............]  25% of 16.0 s",
        "[######..............] 1.2 of 4 legs",  # the whole session: 1.25 legs of 4
        "y +0.0400",
        "off by 10.0 mm, 0.00 deg",
        " +12  -12  +30  +30   +0   +0",
        "1 2 3 4 5x 6x",
        "crc_errors 2",
        "Level 2: prop 5 failed [bold]",
    ):
        assert shown in text, shown


def test_off_a_terminal_each_event_is_one_plain_line(capsys) -> None:
    view = SessionView("park", live=False)
    view.event("t=   0.00s leg: park-a")
    view.close()
    assert capsys.readouterr().out == "[park] t=   0.00s leg: park-a\n"
