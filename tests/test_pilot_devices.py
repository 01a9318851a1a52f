"""The pilot's input devices, each a thin adapter on the same stream of stick states: the
keyboard's Textual screen through Textual's own test pilot, the gamepad through SDL's
virtual joystick. Both fly the embedded vehicle in real time (time scale 4: a test's wall
seconds are the vehicle's quarter seconds); what they did is read on vehicle time, from the
session's /pilot channel and the emulator's truth log."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from station.hand.faults import parse_fault
from station.hand.keys_app import SessionThread, fly_with_test_pilot
from station.hand.session import HandSession, PilotOptions, PilotResult
from station.runtime import frame_log
from station.runtime.lockstep import lockstep_loop_factory
from tests.pilot_helpers import Flown, heading_deg
from tests.session_helpers import ROOT
from tests.terminal_helpers import read_to_the_end, read_until

# real time on the wall clock: on one worker with the other such tests (pyproject's addopts)
pytestmark = pytest.mark.xdist_group("wallclock")

ROT_TOP_DEG_S = 127 / 163 * 180 / 3.141592653589793
TIME_SCALE = 2  # the 500 ms watchdog is 250 ms of wall time, which a screen redrawn keeps


def _text(app, widget: str) -> str:
    """What a widget of the screen shows, as text."""
    import io

    from rich.console import Console

    console = Console(width=110, file=io.StringIO(), record=True)
    console.print(app.query_one(widget).content)
    return console.export_text()


async def _shown_once(pilot, widget: str, text: str, bound_s: float = 30.0) -> str:
    """What a widget shows once it shows `text` (or at the bound): the screen catches up
    with the session's thread when it can, which on a loaded machine may be seconds late,
    so the test waits for what it checks rather than for a fixed wall time."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + bound_s
    while True:
        await pilot.pause()
        shown = _text(pilot.app, widget)
        if text in shown or loop.time() > deadline:
            return shown
        await asyncio.sleep(0.1)


def _options(
    tmp_path: Path,
    faults: tuple[str, ...] = (),
    time_scale: int = TIME_SCALE,
    sim_args: tuple[str, ...] = (),
) -> PilotOptions:
    return PilotOptions(
        out=tmp_path,
        clock="real-time",
        time_scale=time_scale,
        faults=tuple(parse_fault(f) for f in faults),
        sim_args=sim_args,
    )


#: the keys' screen tests check what the screen shows and what the vehicle did, not the
#: watchdog (test_pilot.py and the watchdog tests hold that): the screen's thread shares
#: the interpreter with the session's, and under a clean-clone CI run's load a 500 ms
#: watchdog tripped even in real time, so their vehicle waits 2 s
SCREEN_SIM_ARGS = ("--watchdog-ms", "2000")


def _fly(
    tmp_path: Path, source: object, faults: tuple[str, ...] = (), time_scale: int = TIME_SCALE
) -> tuple[HandSession, PilotResult]:
    session = HandSession(_options(tmp_path, faults, time_scale))
    with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
        result = runner.run(session.run(source))  # type: ignore[arg-type]
    return session, result


def _fly_keys(
    tmp_path: Path, drive, faults: tuple[str, ...] = ()
) -> tuple[HandSession, PilotResult]:
    """The keys' screen under Textual's test pilot, the session on its own thread."""
    # in real time: the screen's thread shares the interpreter with the session's, and on a
    # loaded machine twice real time (a 250 ms watchdog) was now and then too tight
    session = HandSession(_options(tmp_path, faults, time_scale=1, sim_args=SCREEN_SIM_ARGS))

    async def bounded() -> SessionThread:
        async with asyncio.timeout(180):  # a bound on waiting, not a timing claim
            return await fly_with_test_pilot(session, drive)

    flight = asyncio.run(bounded())
    assert flight.error is None, flight.error
    assert flight.result is not None
    return session, flight.result


def _between(flown: Flown, start: float, end: float) -> float:
    """Degrees of heading turned between two vehicle times."""
    rows = flown.truth()
    times = [r["t"] for r in rows]
    heading = heading_deg(rows)
    return float(
        heading[times.index(flown.at(end)["t"])] - heading[times.index(flown.at(start)["t"])]
    )


def test_the_keys_screen_flies_the_vehicle_and_shows_what_it_does(tmp_path) -> None:
    shown: dict[str, str] = {}

    async def drive(pilot) -> None:  # Textual's test pilot at the keys
        app = pilot.app
        await pilot.press("l", "l")  # two steps of yaw: 40 % of its top
        await asyncio.sleep(4.0)
        await pilot.pause()
        shown["sticks"] = _text(app, "#sticks")
        shown["head"] = _text(app, "#head")
        await pilot.press("space")
        await asyncio.sleep(0.5)
        await pilot.press("escape")
        await asyncio.sleep(0.5)
        await pilot.press("q")

    _, result = _fly_keys(tmp_path, drive)
    assert result.ended == "quit" and result.exit_status == 0, result.lines
    flown = Flown(None, result.folder)  # type: ignore[arg-type]
    events = {d["event"]: d for d in reversed(flown.demands()) if d["event"] != "flying"}
    steps = [d for d in flown.demands() if d["event"] == "sticks"]
    assert [d["sticks"]["yaw"] for d in steps[:2]] == [0.2, 0.4]
    pressed, centred = steps[1]["vehicle_t"], steps[2]["vehicle_t"]
    assert steps[2]["sticks"]["yaw"] == 0.0
    # the vehicle turned the way the keys asked, from the second press to the centring (its
    # props' delay and lag settled 1.5 s after the press), about as fast as asked. In real
    # time on a loaded machine (the suite's other workers) commands miss their ticks (and are
    # paid back later) and the vehicle's own ticks run late: the rate itself is held to 1 % in
    # lockstep by test_pilot.py, which flies the same flight code
    assert centred - pressed > 4.0
    rate = _between(flown, pressed + 1.5, centred) / (centred - pressed - 1.5)
    assert 0.5 * 0.4 * ROT_TOP_DEG_S < rate < 1.15 * 0.4 * ROT_TOP_DEG_S, rate
    assert "+17.86 deg/s" in shown["sticks"] and "direct" in shown["sticks"]
    assert "ARMED" in shown["head"]
    assert "all stop" in events and "quit" in events
    sent = flown.commands()
    assert all(c == [0] * 6 for t, c in sent if t >= events["all stop"]["vehicle_t"])
    assert flown.truth()[-1]["mode"] == "DISARMED"


def test_the_screen_says_what_brackets_fly_when_the_yaw_pair_is_dead(tmp_path) -> None:
    shown: dict[str, str] = {}

    async def drive(pilot) -> None:
        app = pilot.app
        await asyncio.sleep(0.3)
        await pilot.press("l")  # a fifth of the assist's top rate
        shown["sticks"] = await _shown_once(pilot, "#sticks", "(flying)")
        shown["props"] = _text(app, "#props")
        shown["head"] = _text(app, "#head")
        await pilot.press("q")

    _, result = _fly_keys(tmp_path, drive, faults=("5,6:DEAD",))
    assert result.exit_status == 0, result.lines
    assert "brackets of roll and pitch (flying)" in shown["sticks"]
    assert "brackets of roll and heave" in shown["sticks"]  # sway
    assert "authority: roll, pitch, surge, heave direct; yaw, sway by brackets" in shown["sticks"]
    assert "FAILED" in shown["props"]
    assert "flying yaw by brackets" in shown["head"]
    assert any("yaw by brackets of roll and pitch, up to" in line for line in result.lines)


def test_ctrl_c_on_the_screen_interrupts_and_leaves_the_vehicle_disarmed(tmp_path) -> None:
    """The screen takes the terminal raw, so Ctrl-C is a key there: it stops the station as
    Ctrl-C does everywhere (130, the folder written, the vehicle disarmed at zero)."""
    run = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "scripts" / "keys_ctrl_c.py"), str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 130, run.stdout + run.stderr
    (folder,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    rows = [json.loads(line) for line in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    assert any(any(r["cmd"]) for r in rows)
    assert rows[-1]["mode"] == "DISARMED" and rows[-1]["cmd"] == [0] * 6
    assert json.loads((folder / "summary.json").read_text())["ended"] == "interrupted"


# ---------------------------------------------------------------------- the gamepad
sdl2 = pytest.importorskip("sdl2")


class VirtualPad:
    """An SDL virtual joystick laid out as an Xbox-style pad (6 axes, 11 buttons)."""

    def __init__(self) -> None:
        sdl2.SDL_SetHint(sdl2.SDL_HINT_JOYSTICK_ALLOW_BACKGROUND_EVENTS, b"1")
        assert sdl2.SDL_InitSubSystem(sdl2.SDL_INIT_JOYSTICK) == 0
        self.index = sdl2.SDL_JoystickAttachVirtual(sdl2.SDL_JOYSTICK_TYPE_GAMECONTROLLER, 6, 11, 0)
        assert self.index >= 0, sdl2.SDL_GetError()
        self.handle = sdl2.SDL_JoystickOpen(self.index)
        for trigger in (2, 5):  # triggers rest at their lowest
            sdl2.SDL_JoystickSetVirtualAxis(self.handle, trigger, -32768)

    def axis(self, n: int, value: int) -> None:
        sdl2.SDL_JoystickSetVirtualAxis(self.handle, n, value)

    def button(self, n: int, down: bool) -> None:
        sdl2.SDL_JoystickSetVirtualButton(self.handle, n, 1 if down else 0)

    def unplug(self) -> None:
        sdl2.SDL_JoystickClose(self.handle)
        sdl2.SDL_JoystickDetachVirtual(self.index)


@pytest.fixture
def pad():
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    pad = VirtualPad()
    yield pad
    sdl2.SDL_QuitSubSystem(sdl2.SDL_INIT_JOYSTICK)


def _gamepad(pad: VirtualPad):
    from station.hand.gamepad import GamepadInput, open_pad, read_map

    return GamepadInput(open_pad(pad.index), read_map())


def test_the_gamepad_sticks_fly_the_vehicle_and_unplugging_it_is_a_lost_input(
    tmp_path, pad
) -> None:
    source = _gamepad(pad)

    class Hands:
        async def feed(self, session: HandSession) -> None:
            moves = asyncio.create_task(self.move(session))
            try:
                await source.feed(session)
            finally:
                moves.cancel()

        async def move(self, session: HandSession) -> None:
            await session.armed()
            await asyncio.sleep(0.2)
            pad.axis(3, 32767)  # right stick full right: yaw at its top
            pad.axis(1, -16384)  # left stick half up: surge forward
            await asyncio.sleep(3.0)
            pad.axis(3, 1000)  # inside the deadzone: centred
            pad.axis(1, 0)
            await asyncio.sleep(0.5)
            pad.unplug()

    # in real time, as the keys' screen flies: at twice real time a 250 ms stall of this
    # loaded machine now and then tripped the watchdog mid-demand (no turn at all in CI)
    _, result = _fly(tmp_path, Hands(), time_scale=1)
    assert result.exit_status == 1 and result.ended.startswith("input lost"), result.lines
    flown = Flown(None, result.folder)  # type: ignore[arg-type]
    steps = [d for d in flown.demands() if d["event"] == "sticks"]
    full = next(d for d in steps if d["sticks"]["yaw"] == 1.0)
    assert abs(full["sticks"]["surge"] - (0.5 - 0.12) / 0.88) < 0.01  # beyond the deadzone
    assert steps[-1]["sticks"]["yaw"] == 0.0 and steps[-1]["sticks"]["surge"] == 0.0
    rows = flown.truth()
    assert any(r["mode"] == "FAILSAFE" for r in rows)  # the watchdog starved once unplugged
    assert rows[-1]["mode"] == "DISARMED"
    # from the full stick to its centring, once the props' delay and lag settled (1.5 s), at
    # about its top rate (as above: real time)
    pressed = full["vehicle_t"]
    centred = next(
        d["vehicle_t"] for d in steps if d["vehicle_t"] > pressed and d["sticks"]["yaw"] == 0.0
    )
    assert centred - pressed > 2.5
    rate = _between(flown, pressed + 1.5, centred) / (centred - pressed - 1.5)
    assert 0.5 * ROT_TOP_DEG_S < rate < 1.15 * ROT_TOP_DEG_S, rate


def test_the_gamepad_quit_button_ends_the_flight(tmp_path, pad) -> None:
    source = _gamepad(pad)

    class Hands:
        async def feed(self, session: HandSession) -> None:
            asyncio.get_running_loop().call_later(1.0, pad.button, 7, True)  # Start
            await source.feed(session)

    _, result = _fly(tmp_path, Hands())
    assert result.ended == "quit" and result.exit_status == 0, result.lines


def test_without_a_gamepad_the_pilot_says_so_in_one_line(tmp_path) -> None:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy")
    run = subprocess.run(
        [sys.executable, "-m", "station", "pilot", "--gamepad", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.count("\n") == 1 and "no gamepad 0" in run.stderr


def test_a_watchdog_trip_stops_the_commands_until_the_pilot_centres_and_it_re_arms(
    tmp_path,
) -> None:
    """The station's loop stalls past the vehicle's watchdog: the vehicle stops its props
    (FAILSAFE); the station sends no MOTOR_CMD while tripped (HEARTBEAT only), and re-arms
    once the pilot centres the sticks, with nothing demanded."""
    import time

    from station.hand.sticks import CENTRED, Quit, Sticks

    class Stalling:
        async def feed(self, session: HandSession) -> None:
            await session.armed()
            session.put(Sticks(surge=0.5))
            await asyncio.sleep(0.5)
            time.sleep(1.0)  # the whole station stalls: 2 vehicle seconds at time scale 2
            await asyncio.sleep(0.5)
            session.put(CENTRED)
            await asyncio.sleep(0.5)
            session.put(Quit())
            await asyncio.sleep(30)

    session, result = _fly(tmp_path, Stalling())
    assert result.exit_status == 0, result.lines
    assert any("watchdog tripped" in e for e in session.events)
    assert any("re-armed with the sticks centred" in e for e in session.events)
    flown = Flown(None, result.folder)  # type: ignore[arg-type]
    # in the order the station heard and sent them: from the first STATUS saying FAILSAFE
    # to the ARM that re-arms, HEARTBEAT only (the station's clock estimate is not used,
    # for the stall is what shifts it)
    frames = list(frame_log.records(result.folder))
    heard = next(i for i, f in enumerate(frames) if f.get("mode") == "FAILSAFE")
    rearm = next(i for i, f in enumerate(frames) if i > heard and f["msg"] == "ARM")
    sent = {f["msg"] for f in frames[heard:rearm] if f["dir"] == "tx"}
    assert sent == {"HEARTBEAT"}, sent  # nothing commanded while tripped
    assert any(f["msg"] == "MOTOR_CMD" for f in frames[rearm:])  # flying again after
    assert flown.truth()[-1]["mode"] == "DISARMED"


# ---------------------------------------------------------------------- a real terminal
def _pilot_on_a_terminal(tmp_path: Path) -> tuple[int, int]:
    """`scamp-station pilot` (the keys, the default) on a pty as its terminal, as a shell
    starts it; its pid and the terminal's fd."""
    import pty
    import signal

    pid, fd = pty.fork()
    if pid == 0:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_SETMASK, [])
        os.chdir(ROOT)
        os.environ.update(COLUMNS="110", LINES="40", TERM="xterm-256color")
        cmd = ["-m", "station", "pilot", "--time-scale", str(TIME_SCALE), "--out", str(tmp_path)]
        os.execv(sys.executable, [sys.executable, *cmd])
    return pid, fd


def _wait(pid: int, fd: int, seen: bytearray) -> int:
    read_to_the_end(fd, seen)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a Linux pty")
@pytest.mark.parametrize(("how", "status"), [("q", 0), ("ctrl-c", 130), ("SIGTERM", 143)])
def test_the_keys_screen_on_a_real_terminal_ends_with_the_vehicle_disarmed(
    tmp_path, how, status
) -> None:
    import signal

    pid, fd = _pilot_on_a_terminal(tmp_path)
    seen = bytearray()
    read_until(fd, b"ARMED", seen)
    os.write(fd, b"w")  # a step of surge
    read_until(fd, b"+50.80 mm/s", seen)
    if how == "q":
        os.write(fd, b"q")
    elif how == "ctrl-c":
        os.write(fd, b"\x03")  # the screen has the terminal raw: a key, not the tty's SIGINT
    else:
        os.kill(pid, signal.SIGTERM)
    code = _wait(pid, fd, seen)
    text = seen.decode(errors="replace")
    assert code == status, text[-2000:]
    assert "Traceback" not in text
    (folder,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    rows = [json.loads(line) for line in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    assert any(any(r["cmd"]) for r in rows)  # the surge was flown
    assert rows[-1]["mode"] == "DISARMED" and rows[-1]["cmd"] == [0] * 6
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended"] == ("quit" if how == "q" else "interrupted")
