"""Ctrl-C typed at a real terminal: the station runs on a pty as its controlling terminal,
with its live panel drawn, and the terminal's line discipline turns ^C into SIGINT for the
whole foreground process group, as a user's terminal does."""

from __future__ import annotations

import json
import os
import pty
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from tests.terminal_helpers import read_to_the_end, read_until

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a Linux pty")
def test_ctrl_c_typed_at_a_terminal_stops_the_session_with_the_vehicle_disarmed(tmp_path):
    pid, fd = pty.fork()
    if pid == 0:  # the station, on the pty as its terminal
        # as a shell starts a foreground job: SIGINT at its default and nothing blocked,
        # whatever the test process had (a library an earlier test ran may have changed it)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_SETMASK, [])
        os.chdir(ROOT)
        os.environ["COLUMNS"] = "120"
        cmd = ["-m", "station", "run", "park-yaw-failure", "--time-scale", "2"]
        os.execv(sys.executable, [sys.executable, *cmd, "--out", str(tmp_path)])
    seen = bytearray()
    try:
        read_until(fd, b"leg: ", seen)  # the live panel shows the first leg under way
        time.sleep(0.5)
        os.write(fd, b"\x03")  # ^C
        read_to_the_end(fd, seen)
    finally:
        _, status = os.waitpid(pid, 0)
        os.close(fd)
    text = seen.decode(errors="replace")
    assert os.waitstatus_to_exitcode(status) == 130, text[-3000:]
    assert "Traceback" not in text
    match = re.search(r"session folder: (\S+)", text)
    assert match, text[-3000:]
    folder = Path(match.group(1))
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended"] == "interrupted"
    ticks = (folder / "truth.jsonl").read_text().splitlines()
    last = json.loads(ticks[-1])
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6
