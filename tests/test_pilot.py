"""`scamp-station pilot`, flown end to end by a scripted input stream on the embedded vehicle
(lockstep: each moment at its vehicle time, the same on every run), as docs/pilot.md says
it flies: direct rates at the demanded rate, a lost direction by brackets up to the top rate
shown, centring, Escape, a lost input device, the mix kept within 8 bits, the authority
switched live, the folder recorded like a session's."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import pytest

from station.runtime.sim_process import SimProcess
from tests.pilot_helpers import euler_deg, fly, heading_deg, script
from tests.rfc2217_server import rfc2217_server
from tests.session_helpers import ROOT

ROT_TOP_DEG_S = 127 / 163 * 180 / 3.141592653589793  # 8 bits alone, the spec's calibration
STREAM_PERIOD_S = 0.02
DIRECT_TOLERANCE = 0.01  # of the demanded rate, over 20 s (docs/pilot.md)
BRACKET_TOLERANCE = 0.03


def _top(text: str, axis: str) -> float:
    """The top rate the log says the assist flies `axis` at."""
    m = re.search(rf"{axis} by brackets of \w+ and \w+, up to ([0-9.]+) (deg/s|mm/s)", text)
    assert m, text
    return float(m.group(1))


def test_a_yaw_demand_held_20_s_turns_the_vehicle_at_the_demanded_rate(tmp_path) -> None:
    flown = fly(
        tmp_path, {"t": 1.0, "yaw": 0.1}, {"t": 21.0, "centre": True}, {"t": 23.0, "quit": True}
    )
    assert flown.run.returncode == 0, flown.text
    t0 = flown.summary["t_armed"]
    rows = flown.truth()
    heading = heading_deg(rows)
    turned = heading[-1] - heading[0]
    demanded = 0.1 * ROT_TOP_DEG_S * 20.0
    assert abs(turned - demanded) < DIRECT_TOLERANCE * demanded, (turned, demanded)
    # nothing else moved
    last = rows[-1]
    assert max(abs(v) for v in last["p"]) < 1e-6
    roll, pitch, _ = euler_deg(last["q"])
    assert abs(roll) < 1e-6 and abs(pitch) < 1e-6
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6
    # the demand is on session.mcap's /pilot channel
    events = [d for d in flown.demands() if d["event"] == "sticks"]
    assert events[0]["sticks"]["yaw"] == 0.1
    assert abs(events[0]["demanded"]["yaw"] - 0.1 * ROT_TOP_DEG_S) < 1e-3
    assert abs(events[0]["vehicle_t"] - (t0 + 1.0)) < STREAM_PERIOD_S


@pytest.mark.parametrize("stick", [0.5, 1.0])
def test_with_the_yaw_pair_dead_brackets_turn_it_at_the_demanded_rate(tmp_path, stick) -> None:
    """Five whole cycles (4 s each) of yaw by roll and pitch: the heading they turn, against
    the stick's share of the top rate the log states."""
    flown = fly(
        tmp_path,
        {"t": 1.0, "yaw": stick},
        {"t": 20.5, "centre": True},
        {"t": 32.0, "quit": True},
        args=("--fault", "5,6:DEAD"),
    )
    assert flown.run.returncode == 0, flown.text
    top = _top(flown.text, "yaw")
    assert "yaw by brackets of roll and pitch" in flown.summary["bracketed"][0]
    rows = flown.truth()
    heading = heading_deg(rows)
    rate = (heading[-1] - heading[0]) / 20.0
    assert abs(rate - stick * top) < BRACKET_TOLERANCE * stick * top, (rate, stick * top)
    # the borrowed axes were brought back level, and nothing drifted away in position
    roll, pitch, _ = euler_deg(rows[-1]["q"])
    assert abs(roll) < 0.5 and abs(pitch) < 0.5, (roll, pitch)
    assert max(abs(v) for v in rows[-1]["p"]) < 1e-6


def test_centring_ends_a_direct_demand_within_one_stream_period(tmp_path) -> None:
    flown = fly(
        tmp_path,
        {"t": 1.0, "surge": 0.5, "yaw": 0.2},
        {"t": 5.0, "centre": True},
        {"t": 6.0, "quit": True},
    )
    assert flown.run.returncode == 0, flown.text
    centred = flown.summary["t_armed"] + 5.0
    sent = flown.commands()
    assert any(any(c) for t, c in sent if t < centred)
    late = [(t, c) for t, c in sent if t > centred + STREAM_PERIOD_S]
    assert late and all(c == [0] * 6 for _, c in late)


def test_centring_a_bracketed_direction_ends_its_cycle_and_levels_what_it_borrowed(
    tmp_path,
) -> None:
    """Let go at 3 s, a second into a cycle that began at 1 s: the cycle runs to its end
    (5 s), then roll and pitch are brought back level, and every command ends."""
    flown = fly(
        tmp_path,
        {"t": 1.0, "yaw": 1.0},
        {"t": 3.0, "centre": True},
        {"t": 16.0, "quit": True},
        args=("--fault", "5,6:DEAD"),
    )
    assert flown.run.returncode == 0, flown.text
    t0 = flown.summary["t_armed"]
    rows = flown.truth()
    mid = flown.at(t0 + 3.0)
    assert abs(euler_deg(mid["q"])[0]) > 2.0  # mid-cycle: roll and pitch swung out
    heading = heading_deg(rows)
    times = [r["t"] for r in rows]
    at_end = heading[times.index(flown.at(t0 + 5.5)["t"])]
    assert abs(heading[-1] - at_end) < 0.05  # no yaw once the cycle ended
    assert heading[-1] > 1.5  # a whole cycle's yaw: about 2.4 deg
    roll, pitch, _ = euler_deg(flown.at(t0 + 15.0)["q"])
    assert abs(roll) < 0.5 and abs(pitch) < 0.5, (roll, pitch)
    sent = flown.commands()
    assert all(c == [0] * 6 for t, c in sent if t > t0 + 14.0)


def test_escape_zeroes_every_command_at_once_mid_cycle(tmp_path) -> None:
    flown = fly(
        tmp_path,
        {"t": 1.0, "yaw": 1.0, "surge": 0.3},
        {"t": 3.0, "escape": True},
        {"t": 5.0, "quit": True},
        args=("--fault", "5,6:DEAD"),
    )
    assert flown.run.returncode == 0, flown.text
    (stop,) = [d["vehicle_t"] for d in flown.demands() if d["event"] == "all stop"]
    assert abs(stop - (flown.summary["t_armed"] + 3.0)) < 1e-3
    sent = flown.commands()
    before = [c for t, c in sent if stop - 0.1 < t < stop]
    assert before and all(any(c) for c in before)
    first_after = next((t, c) for t, c in sent if t >= stop)
    assert first_after[1] == [0] * 6 and first_after[0] - stop < 1e-3  # not a period later
    assert all(c == [0] * 6 for t, c in sent if t >= stop)
    assert "all stop" in flown.text


def test_a_lost_input_device_stops_the_commands_and_starves_the_watchdog(tmp_path) -> None:
    flown = fly(tmp_path, {"t": 1.0, "surge": 0.5}, {"t": 3.0, "lost": True})
    assert flown.run.returncode == 1, flown.text
    assert "input lost" in flown.summary["ended"]
    (lost,) = [d["vehicle_t"] for d in flown.demands() if d["event"] == "input lost"]
    assert abs(lost - (flown.summary["t_armed"] + 3.0)) < 1e-3
    rows = flown.truth()
    tripped = next(r["t"] for r in rows if r["mode"] == "FAILSAFE")
    assert lost + 0.5 - 0.05 < tripped < lost + 0.5 + 0.1  # the watchdog's 500 ms
    sent = flown.commands()
    assert all(c == [0] * 6 for t, c in sent if t >= lost)
    assert rows[-1]["mode"] == "DISARMED"


def test_a_demand_beyond_8_bits_is_scaled_whole_never_clipped_prop_by_prop(tmp_path) -> None:
    """Full surge and full pitch both ask pair 2 for all of its 8 bits: prop 3 would need
    254 units, prop 4 none. Clipping prop 3 alone would fly half the surge and half the
    pitch; scaling the demand flies both at half, and so keeps its mix."""
    flown = fly(tmp_path, {"t": 1.0, "surge": 1.0, "pitch": 1.0}, {"t": 4.0, "quit": True})
    assert flown.run.returncode == 0, flown.text
    t0 = flown.summary["t_armed"]
    steady = [c for t, c in flown.commands() if t0 + 2.0 < t < t0 + 3.5]
    assert steady and all(c == [0, 0, 127, 0, 0, 0] for c in steady)


def test_the_authority_is_switched_live_when_the_yaw_pair_fails(tmp_path) -> None:
    flown = fly(
        tmp_path,
        {"t": 1.0, "yaw": 0.5},
        {"t": 33.0, "quit": True},
        args=("--fault", "5,6:DEAD@5"),
    )
    assert flown.run.returncode == 0, flown.text
    t0 = flown.summary["t_armed"]
    rows = flown.truth()
    times = [r["t"] for r in rows]
    heading = heading_deg(rows)

    def turned(a: float, b: float) -> float:
        return (
            heading[times.index(flown.at(t0 + b)["t"])]
            - heading[times.index(flown.at(t0 + a)["t"])]
        )

    assert abs(turned(3.0, 4.9) / 1.9 - 0.5 * ROT_TOP_DEG_S) < 0.01 * 0.5 * ROT_TOP_DEG_S
    top = _top(flown.text, "yaw")
    # cycles from the switch on, whole ones between 10 s and 30 s (they start on its grid)
    rate = turned(10.0, 30.0) / 20.0
    assert abs(rate - 0.5 * top) < 0.1 * 0.5 * top, (rate, 0.5 * top)
    assert [f["prop"] for f in flown.summary["faults"]] == [5, 6]


def test_the_same_script_flies_the_same_truth_log(tmp_path) -> None:
    moments = (
        {"t": 0.5, "yaw": 0.7, "sway": -0.4},
        {"t": 9.0, "centre": True},
        {"t": 12.0, "quit": True},
    )
    first = fly(tmp_path, *moments, args=("--fault", "5,6:DEAD@2"), name="a")
    second = fly(tmp_path, *moments, args=("--fault", "5,6:DEAD@2"), name="b")
    assert first.run.returncode == second.run.returncode == 0, first.text + second.text
    a = (first.folder / "truth.jsonl").read_text().splitlines()[1:]
    b = (second.folder / "truth.jsonl").read_text().splitlines()[1:]
    assert a == b


def test_the_folder_is_a_session_folder_show_reads(tmp_path) -> None:
    flown = fly(tmp_path, {"t": 0.5, "surge": 0.4}, {"t": 4.0, "quit": True})
    assert flown.run.returncode == 0, flown.text
    for name in (
        "frames.bin",
        "telemetry.csv",
        "session.mcap",
        "truth.jsonl",
        "summary.json",
        "session.png",
        "path.png",
    ):
        assert (flown.folder / name).exists(), name
    shown = subprocess.run(
        [sys.executable, "-m", "station", "show", str(flown.folder)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert shown.returncode == 0, shown.stdout + shown.stderr
    assert "flown by hand" in shown.stdout and "pictures:" in shown.stdout
    assert "Traceback" not in shown.stdout + shown.stderr


def _armed_ticks(folder) -> list[dict]:
    rows = [json.loads(line) for line in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    return [{k: v for k, v in r.items() if k != "t"} for r in rows if r["mode"] == "ARMED"]


def test_each_way_to_a_vehicle_on_a_port_flies_the_same(tmp_path) -> None:
    """A scamp-sim started apart, reached on its pty, through socket:// and rfc2217://: a
    script engages its lockstep and every armed tick is the same."""
    file = script(
        tmp_path / "s.toml", {"t": 0.5, "yaw": 0.3, "heave": 0.2}, {"t": 3.0, "quit": True}
    )
    ticks = {}
    for way in ("pty", "socket", "rfc2217"):
        truth = tmp_path / f"{way}.jsonl"
        with SimProcess("--lockstep", "--truth-log", str(truth)) as sim:
            if way == "pty":
                run = _pilot_on(sim.port, file, tmp_path / way)
            else:
                with rfc2217_server(sim.port, telnet=way == "rfc2217") as server:
                    # pyserial's RFC 2217 client waits 3 s for each option by default; the
                    # test's server shares a loaded worker's process: give it 30 (a clean-
                    # clone CI run once waited more than 10 for the answer to its purge)
                    url = server.url + ("&timeout=30" if way == "rfc2217" else "")
                    run = _pilot_on(url, file, tmp_path / way)
        assert run.returncode == 0, f"{way}: {run.stdout}{run.stderr}"
        rows = [json.loads(line) for line in truth.read_text().splitlines()[1:]]
        assert rows[-1]["mode"] == "DISARMED" and rows[-1]["cmd"] == [0] * 6
        ticks[way] = [
            {k: v for k, v in r.items() if k != "t"} for r in rows if r["mode"] == "ARMED"
        ]
    assert len(ticks["pty"]) > 100
    assert ticks["socket"] == ticks["pty"] and ticks["rfc2217"] == ticks["pty"]


def _pilot_on(port: str, file, out) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "station", "pilot", "--script", str(file), "--port", port,
         "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
)
def test_a_stop_signal_leaves_the_vehicle_disarmed_at_zero(tmp_path, sig, status) -> None:
    """A pilot in real time (time scale 4), stopped while the props push: props zeroed,
    vehicle disarmed, folder written, the signal's exit status."""
    file = script(
        tmp_path / "s.toml", {"t": 0.2, "surge": 0.5, "yaw": 0.3}, {"t": 600.0, "quit": True}
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "station", "pilot", "--script", str(file), "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if "direct:" in line:
            break
    time.sleep(0.3)
    proc.send_signal(sig)
    rest, _ = proc.communicate(timeout=60)
    text = "".join(seen) + rest
    assert proc.returncode == status, text
    (folder,) = out.iterdir()
    rows = [json.loads(line) for line in (folder / "truth.jsonl").read_text().splitlines()[1:]]
    assert any(any(r["cmd"]) for r in rows)  # it was flying
    assert rows[-1]["mode"] == "DISARMED" and rows[-1]["cmd"] == [0] * 6
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended"] == "interrupted"
    assert "Traceback" not in text


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("--fault", "9:DEAD"), "props are numbers 1..6"),
        (("--fault", "5:STUCK"), "STUCK needs a value"),
        (("--fault", "5:DEAD@-1"), "@T is vehicle seconds"),
        (("--script", "/nonexistent/s.toml"), "No such file"),
        (("--keys",), "--keys needs a terminal"),
        (("--port", "/dev/nonexistent-port", "--script", "SCRIPT"), "nonexistent"),
        (("--script", "SCRIPT", "--time-scale", "4"), "a --script runs lockstep"),
        (("--script", "SCRIPT", "--vehicle", "/nonexistent/vehicle.toml"), "--vehicle"),
        (("--script", "SCRIPT", "--prop-profile", "/nonexistent/p.toml"), "no such file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, says) -> None:
    file = script(tmp_path / "ok.toml", {"t": 1.0, "quit": True})
    args = tuple(str(file) if a == "SCRIPT" else a for a in args)
    run = subprocess.run(
        [sys.executable, "-m", "station", "pilot", *args, "--out", str(tmp_path / "out")],
        cwd=ROOT, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert run.returncode == 2, run.stdout + run.stderr
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and says in err[0], run.stderr
    assert "Traceback" not in run.stdout + run.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_bad_script_names_the_moment_and_key(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[[at]]\nt = 1.0\nyaw = 2.0\n")
    run = subprocess.run(
        [sys.executable, "-m", "station", "pilot", "--script", str(bad),
         "--out", str(tmp_path / "o")],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 2
    assert "at[1].yaw must be a fraction -1..1" in run.stderr


def test_the_flight_is_served_live_to_foxglove(tmp_path) -> None:
    """`--foxglove 0`: the same channels (the /pilot one with them) served live on any free
    port of loopback while the flight runs; a Foxglove client is connected and sees them."""
    file = script(tmp_path / "s.toml", {"t": 0.5, "yaw": 0.3}, {"t": 600.0, "quit": True})
    proc = subprocess.Popen(
        [sys.executable, "-m", "station", "pilot", "--script", str(file), "--foxglove", "0",
         "--out", str(tmp_path / "out")],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    url = None
    for line in proc.stdout:
        m = re.search(r"connect to (ws://127\.0\.0\.1:\d+)", line)
        if m:
            url = m.group(1)
            break
    assert url, "no live view line"

    import struct

    import websockets.sync.client

    def first_demand() -> tuple[set[str], dict]:
        """The channels advertised, and the first /pilot record received, subscribed to it
        as the Foxglove app subscribes."""
        with websockets.sync.client.connect(url, subprotocols=["foxglove.sdk.v1"]) as ws:
            seen: set[str] = set()
            while True:
                data = ws.recv(timeout=30)
                if isinstance(data, str):
                    op = json.loads(data)
                    if op["op"] == "advertise":
                        seen |= {c["topic"] for c in op["channels"]}
                        ids = [c["id"] for c in op["channels"] if c["topic"] == "/pilot"]
                        if ids:
                            subscription = [{"id": 1, "channelId": ids[0]}]
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscription}))
                    continue
                opcode, sub_id, _ = struct.unpack_from("<BIQ", data)
                if opcode == 1 and sub_id == 1:
                    return seen, json.loads(data[13:])

    try:
        seen, demand = first_demand()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert demand["sticks"]["yaw"] in (0.0, 0.3) and "demanded" in demand
    assert {"/pilot", "/pose/measured", "/wire"} <= seen
    assert proc.returncode == 130


def _asymmetric_profile(path) -> str:
    """Props 1 to 4 giving half their thrust in reverse (as the bundled asymmetric.toml),
    written whole, as a vehicle.toml for the station and a prop profile for scamp-sim."""
    text = "".join(f"[prop.{n}]\ngain_reverse = {0.5 if n <= 4 else 1.0}\n" for n in range(1, 7))
    path.write_text(text)
    return str(path)


def test_a_measured_vehicle_profile_is_inverted_in_the_mix(tmp_path) -> None:
    """Surge astern on props that give half their thrust in reverse: with the vehicle's
    profile the pilot flies the demanded rate; without it, about half."""
    profile = _asymmetric_profile(tmp_path / "vehicle.toml")
    moments = ({"t": 1.0, "surge": -0.3}, {"t": 11.0, "centre": True}, {"t": 14.0, "quit": True})
    known = fly(
        tmp_path, *moments, args=("--prop-profile", profile, "--vehicle", profile), name="k"
    )
    naive = fly(tmp_path, *moments, args=("--prop-profile", profile), name="n")
    assert known.run.returncode == naive.run.returncode == 0, known.text + naive.text
    demanded = -0.3 * 0.254 * 10.0  # m, over the 10 s held
    assert abs(known.truth()[-1]["p"][0] - demanded) < 0.01 * abs(demanded)
    assert abs(naive.truth()[-1]["p"][0] - 0.5 * demanded) < 0.05 * abs(demanded)
