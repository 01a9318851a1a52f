"""What the project's console scripts share, whichever package they are in: one convention
for exit statuses and for how a command ends, an argument parser whose errors are one line,
the argument types, and the package's version."""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import math
import signal
import sys
import tempfile
import traceback
from collections.abc import Callable
from types import FrameType
from typing import Any, NoReturn

from protocol.errors import ScampError

# Exit statuses, one convention for every console script of the project
EXIT_PASSED = 0  # it ran, and every check passed
EXIT_FAILED = 1  # it ran, and a check failed (or the session stopped short of its end)
EXIT_BAD_INPUT = 2  # bad input, or nothing could be started (no vehicle answered)
EXIT_LINK_FAILED = 3  # the link failed mid-session
EXIT_INFEASIBLE = 4  # physics forbids the run: the props left cannot hold the vehicle
EXIT_INTERRUPTED = 130  # Ctrl-C (SIGINT)
EXIT_TERMINATED = 143  # SIGTERM (systemd, docker stop, a batch scheduler)
EXIT_HUNG_UP = 129  # SIGHUP (the terminal closed)

EXIT_STATUSES = (
    "exit status: 0 passed, 1 a check failed, 2 bad input or nothing could be started, "
    "3 the link failed mid-session, 4 infeasible (physics forbids the run), 130/143/129 "
    "stopped by SIGINT (Ctrl-C)/SIGTERM/SIGHUP"
)

#: the signals that stop a console script the way Ctrl-C does, and the status each gives
STOP_SIGNALS = {
    signal.SIGINT: EXIT_INTERRUPTED,
    signal.SIGTERM: EXIT_TERMINATED,
    signal.SIGHUP: EXIT_HUNG_UP,
}
_stopped_by: list[int] = []  # the first stop signal received, once one is


def _like_ctrl_c(signum: int, frame: FrameType | None) -> None:
    """SIGTERM or SIGHUP: whatever handles Ctrl-C right now handles it (asyncio.Runner
    cancels the session, which zeroes the props, disarms and writes its folder; elsewhere
    KeyboardInterrupt), and the exit status names the signal."""
    if not _stopped_by:
        _stopped_by.append(signum)
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler):
        handler(signal.SIGINT, frame)
    else:
        raise KeyboardInterrupt


def stop_like_ctrl_c() -> None:
    """Make SIGTERM and SIGHUP stop this process as Ctrl-C does (main thread only)."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _like_ctrl_c)


def stop_signal() -> int:
    """The signal that stopped this process: SIGTERM or SIGHUP when one came, else SIGINT."""
    return _stopped_by[0] if _stopped_by else signal.SIGINT


def stop_status() -> int:
    """The exit status of the signal that stopped this process (130, 143, 129)."""
    return STOP_SIGNALS[signal.Signals(stop_signal())]


def stopped_status(prog: str) -> int:
    """One line saying which signal stopped `prog`, and its exit status."""
    print(f"{prog}: {stop_words()}", file=sys.stderr)
    return stop_status()


def stop_words(sig: int | None = None) -> str:
    """How a stop by `sig` (by default the one received) is said: "interrupted" for Ctrl-C,
    "stopped by SIGTERM" and "stopped by SIGHUP" for the others."""
    sig = stop_signal() if sig is None else sig
    return "interrupted" if sig == signal.SIGINT else f"stopped by {signal.Signals(sig).name}"


def dump_stacks_on_sigusr1() -> None:
    """`kill -USR1 PID`: every thread's stack on stderr (faulthandler), the process going
    on; its planning worker, forked from it, answers the same."""
    if not hasattr(signal, "SIGUSR1"):
        return
    # a stderr with no file behind it (a test capturing it) has nowhere to print to
    with contextlib.suppress(AttributeError, ValueError, OSError, RuntimeError):
        faulthandler.register(signal.SIGUSR1, all_threads=True)


def exit_status_of(prog: str, body: Callable[[], int]) -> int:
    """Run a console script's body and turn however it ends into one line and its exit
    status: the one place every CLI of the project does so. A ScampError (no vehicle, a
    link that could not be opened) is bad input or nothing started (2), Ctrl-C is 130, a
    closed pipe (output into `head`) is a quiet end, and any other exception, a fault of
    the project's own, is one line naming it, its traceback kept in a file. SIGTERM and
    SIGHUP stop it as Ctrl-C does, with 143 and 129. SIGUSR1 prints where every thread of
    it stands, to stderr, and it goes on: what a process that seems stuck is doing."""
    stop_like_ctrl_c()
    dump_stacks_on_sigusr1()
    try:
        return body()
    except ScampError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return stopped_status(prog)
    except BrokenPipeError:  # output piped into head and the like
        sys.stderr.close()
        return EXIT_PASSED
    except Exception as err:
        with tempfile.NamedTemporaryFile(
            "w", prefix=f"{prog}-error-", suffix=".txt", delete=False
        ) as f:
            traceback.print_exc(file=f)
        print(
            f"{prog}: internal error ({type(err).__name__}: {err}); the traceback is in "
            f"{f.name}: please report it",
            file=sys.stderr,
        )
        return EXIT_FAILED


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the problem (and exit status 2), and
    --help ends with the exit statuses."""

    def __init__(self, *args: Any, version: bool = False, **kwargs: Any) -> None:
        kwargs.setdefault("epilog", EXIT_STATUSES)
        super().__init__(*args, **kwargs)
        if version:
            self.add_argument(
                "--version", action="version", version=f"%(prog)s {package_version()}"
            )

    #: raise ArgumentsError instead of printing and exiting (a parser used inside a
    #: program of its own, as the in-process vehicle reads its URL's options)
    raising = False

    def error(self, message: str) -> NoReturn:
        if self.raising:
            raise ArgumentsError(message)
        sys.stderr.write(f"{self.prog}: {message} (see {self.prog} --help)\n")
        sys.exit(2)


class ArgumentsError(ValueError):
    """Arguments a raising OneLineParser refused: the one line it would have printed."""


IN_PROCESS_VEHICLE = "its own emulated vehicle in this process (sim://, lockstep)"
PTY_VEHICLE = "scamp-sim, its own installation's, on a pty"


def add_port_argument(ap: argparse.ArgumentParser, does: str, own: str = PTY_VEHICLE) -> None:
    """`--port`, as every station command that can start its own vehicle takes it: `does`
    says what the command does with the vehicle ("drives", "watches", "identifies"), and
    `own` which vehicle it starts without one (IN_PROCESS_VEHICLE, PTY_VEHICLE)."""
    ap.add_argument(
        "--port",
        help=f"the vehicle's port (pyserial URL); without it the station {does} {own}",
    )


def writable_folder(path: str, option: str = "--out") -> str:
    """The folder named by `option`, made if need be and checked writable before anything
    starts: one line naming it (an OSError's reason) where it cannot be."""
    import os
    import tempfile

    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{option} {path}: is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise argparse.ArgumentTypeError(
            f"{option} {path}: cannot write there: {err.strerror or err}"
        ) from None
    return path


def package_version() -> str:
    """The installed scamp-station's version (a checkout run without installing: unknown)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("scamp-station")
    except PackageNotFoundError:
        return "(not installed)"


def _whole_number(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def time_scale(text: str) -> int:
    """A --time-scale value: the vehicle's clock speed-up, a u8 in HELLO_ACK (docs/protocol.md)."""
    value = _whole_number(text)
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{value} must be 1..255 (a u8 in HELLO_ACK)")
    return value


def positive_int(text: str) -> int:
    value = _whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be 1 or more")
    return value


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    above: bool = False,
    whole: bool = False,
) -> Callable[[str], float]:
    """An argparse type for a number a user gives: finite, at least `low` (more than it,
    with `above`), at most `high`, a whole number with `whole`; argparse names the option
    in the one line it prints."""

    def parse(text: str) -> float:
        try:
            value = float(int(text)) if whole else float(text)
        except ValueError:
            kind = "a whole number" if whole else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        too_low = low is not None and (value <= low if above else value < low)
        if too_low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} must be {_range(low, high, above)}")
        return value

    return parse


def _range(low: float | None, high: float | None, above: bool) -> str:
    if low is not None and high is not None:
        return f"{'above ' if above else ''}{low:g}{' and up to ' if above else '..'}{high:g}"
    if low is not None:
        return f"{'above' if above else 'at least'} {low:g}"
    return f"at most {high:g}"


def whole_number(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """number(), for a whole number."""
    parse = number(low, high, whole=True)
    return lambda text: int(parse(text))


#: a seed of every random draw: what numpy's generators take
seed = whole_number(0, 2**32 - 1)
#: a TCP port to listen on (0: any free one)
tcp_port = whole_number(0, 65535)


def output_file(text: str) -> str:
    """A file a command will write: not a folder, in a folder that exists and takes files.
    Checked before anything starts, not after a flight."""
    import os

    path = os.path.abspath(text)
    if os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text}: no folder {folder}")
    existed = os.path.exists(path)
    try:  # opened to append, so nothing it holds is lost; made and removed if it was not there
        with open(path, "a"):
            pass
    except OSError as err:
        raise argparse.ArgumentTypeError(f"{text}: cannot write there: {err.strerror}") from None
    if not existed:
        os.remove(path)
    return text


def new_path(text: str) -> str:
    """A path a command will make (a symlink, say): not a folder, in a folder that exists
    and takes files. What is there now is replaced, and not opened."""
    import os

    path = os.path.abspath(text)
    folder = os.path.dirname(path)
    if os.path.isdir(path) and not os.path.islink(path):
        raise argparse.ArgumentTypeError(f"{text}: is a folder")
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text}: no folder {folder}")
    if not os.access(folder, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot write in {folder}")
    return text


def text_file(text: str) -> str:
    """A file a command will read: there, a file, readable, and text (UTF-8)."""
    import os

    if not os.path.exists(text):
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    try:
        with open(text, encoding="utf-8") as f:
            f.read()
    except OSError as err:
        raise argparse.ArgumentTypeError(f"{text}: cannot read it: {err.strerror}") from None
    except UnicodeDecodeError:
        raise argparse.ArgumentTypeError(f"{text}: is not a text file") from None
    return text


def existing_folder(text: str) -> str:
    """A folder a command will read: there, and a folder."""
    import os

    if not os.path.exists(text):
        raise argparse.ArgumentTypeError(f"{text}: no such folder")
    if not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    return text


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{value:g} must be a positive number")
    return value
