"""One convention of exit statuses for every console script: 0 passed, 1 a check failed,
2 bad input or nothing could be started, 3 the link failed mid-session, 4 infeasible, 130
interrupted; each script's --help says so."""

import os
import pty
import random
import subprocess
import sys
import threading
import tty

import pytest

from scamp_cli import EXIT_STATUSES

STATION = (sys.executable, "-m", "station")


@pytest.mark.parametrize(
    "command",
    [["-m", "station", "run"], ["-m", "station", "campaign"], ["-m", "firmware_sim"],
     ["-c", "import sys; from conformance.cli import main; sys.exit(main())"]],
    ids=["run", "campaign", "scamp-sim", "scamp-conformance"],
)  # fmt: skip
def test_every_console_script_states_the_exit_statuses(command: list[str]) -> None:
    help_text = subprocess.run(
        [sys.executable, *command, "--help"], capture_output=True, text=True, timeout=60
    ).stdout
    assert " ".join(EXIT_STATUSES.split()) in " ".join(help_text.split())


@pytest.mark.parametrize("script", ["scamp-station", "scamp-sim", "scamp-conformance"])
def test_every_console_script_says_its_version(script: str) -> None:
    from scamp_cli import package_version

    run = subprocess.run([script, "--version"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and run.stdout.strip() == f"{script} {package_version()}"
    assert package_version()[0].isdigit()


def test_a_port_where_nothing_answers_is_nothing_started(tmp_path) -> None:
    master, slave = pty.openpty()  # nobody on the far end
    tty.setraw(slave)
    try:
        run = subprocess.run(
            [sys.executable, "-m", "station", "run", "park", "--port", os.ttyname(slave),
             "--out", str(tmp_path)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stdout + run.stderr
    stopped = [ln for ln in run.stdout.splitlines() if "session stopped:" in ln]
    assert len(stopped) == 1 and "nothing answered on" in stopped[0]


@pytest.mark.parametrize("command", [["run", "park"], ["demo"], ["campaign", "tank-experiment"]])
def test_a_results_folder_that_is_a_file_is_one_line(tmp_path, command: list[str]) -> None:
    taken = tmp_path / "a-file"
    taken.write_text("")
    run = subprocess.run(
        [sys.executable, "-m", "station", *command, "--out", str(taken)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 2
    assert run.stderr.strip().endswith(f"--out {taken}: is a file, not a folder")
    assert len(run.stderr.strip().splitlines()) == 1 and not run.stdout


def test_a_port_that_answers_garbage_is_nothing_started(tmp_path) -> None:
    """Random bytes, never a frame: one line that says so, exit 2, and the folder's frame
    log whole."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def babble() -> None:
        draw = random.Random(1)
        while not stop.is_set():
            os.write(master, bytes(draw.randrange(256) for _ in range(64)))
            stop.wait(0.01)

    thread = threading.Thread(target=babble, daemon=True)
    thread.start()
    try:
        proc = subprocess.run(
            [*STATION, "run", "park", "--port", os.ttyname(slave), "--out", str(tmp_path)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        stop.set()
        thread.join()
        os.close(master)
        os.close(slave)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    stopped = [ln for ln in proc.stdout.splitlines() if "session stopped:" in ln]
    assert len(stopped) == 1 and "none of them a SCAMP frame" in stopped[0], proc.stdout


def test_every_cli_turns_how_it_ends_into_one_line_and_its_status(capsys) -> None:
    """scamp_cli.exit_status_of, the one place each console script's end goes
    through."""
    from pathlib import Path

    from protocol import LinkError
    from scamp_cli import exit_status_of

    def raises(err: BaseException):
        def body() -> int:
            raise err

        return body

    assert exit_status_of("x", lambda: 0) == 0
    assert exit_status_of("x", raises(LinkError("no vehicle on /dev/null"))) == 2
    assert capsys.readouterr().err == "x: no vehicle on /dev/null\n"
    assert exit_status_of("x", raises(KeyboardInterrupt())) == 130
    assert capsys.readouterr().err == "x: interrupted\n"
    assert exit_status_of("x", raises(ZeroDivisionError("a bug"))) == 1
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("x: internal error (ZeroDivisionError: a bug); the traceback is in ")
    kept = Path(line.split("the traceback is in ", 1)[1].split(": please", 1)[0])
    assert "ZeroDivisionError: a bug" in kept.read_text()
    kept.unlink()
