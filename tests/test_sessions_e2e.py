"""End to end: the station runs bundled sessions against scamp-sim on a pty (time scale 2);
every assertion is on the emulator's ground-truth log, not on the station's own belief."""

import csv
import itertools
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from protocol import FaultKind
from station.session.spec.config import Fault
from tests.session_helpers import (
    angle_deg,
    assert_session_folder,
    final_pose,
    gamma3_deg,
    run_session,
    truth,
    zeroed_after,
)

pytestmark = pytest.mark.asyncio


async def test_tank_experiment_yaws_by_what_the_planner_predicts_for_the_lag(tmp_path) -> None:
    result = await run_session("tank-experiment", tmp_path)
    _, r = final_pose(truth(result))
    yaw = gamma3_deg(r)
    predicted = float(np.degrees(result["plans"][0]["predicted_gamma"][2]))
    print(f"\ntank experiment: yaw {yaw:.2f} deg (truth), planner's forecast {predicted:.2f}")
    assert yaw == pytest.approx(predicted, abs=1.0)  # tolerance: 1 degree
    assert 150 < yaw < 172.9  # short of the lag-free script, as in the tank


async def test_park_with_a_yaw_failure_parks_and_switches_within_200_ms(tmp_path) -> None:
    result = await run_session("park-yaw-failure", tmp_path)
    records = truth(result)
    p, r = final_pose(records)
    error_mm = 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0])))
    error_deg = angle_deg(r)
    # the fault as the vehicle had it, and the first tick after it of the props held at zero
    t_fault = next(rec["t"] for rec in records if rec["faults"])
    t_zero = zeroed_after(records, t_fault)
    print(
        f"\npark-yaw-failure: {error_mm:.3f} mm, {error_deg:.4f} deg from the target (truth); "
        f"Level 2 zeroed the props {1000 * (t_zero - t_fault):.0f} ms after the fault"
    )
    # docs/station.md: 0.19 mm, 0.016 degree, the props zeroed 100 ms after the fault (in
    # lockstep, the same on every run); held to Level 1's 0.5 mm, 0.1 degree and 120 ms
    assert error_mm <= 0.5
    assert error_deg <= 0.1
    assert 0.03 <= t_zero - t_fault <= 0.12
    assert len(result["switches"]) == 1
    assert result["switches"][0]["new"] == "{A1, A2, A4}"  # Example (b) authority
    # and the emulator's referee saw the station break no rule of the spec, end to end
    vehicle = json.loads((Path(result["folder"]) / "sim-summary.json").read_text())
    assert vehicle["violations"] == {}
    assert_session_folder(result)
    # where the session went, on the vehicle's clock: met, armed, planned, flew, switched
    # at the fault, planned and flew again, held, finished
    phases = [(ph["t"], ph["phase"]) for ph in result["phases"]]
    names = [name for _, name in phases]
    assert names[:4] == ["starting", "meeting", "arming", "planning"]
    assert names[-2:] == ["holding", "finishing"]
    assert names.count("switching") == 1 and "flying" in names
    switched = phases[names.index("switching")][0]
    assert switched == pytest.approx(result["switches"][0]["time_s"], abs=0.05)
    assert [t for t, _ in phases] == sorted(t for t, _ in phases)
    with open(Path(result["folder"]) / "telemetry.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[-1]["prop_ok"] == "15"  # props 5 and 6 failed: prop_ok 0b001111 to the end
    assert [float(rows[-1][f"target_{a}"]) for a in "xyz"] == [0.0, 0.05, 0.0]


async def test_session_under_link_faults_counts_what_the_emulator_damaged(tmp_path) -> None:
    result = await run_session("park", tmp_path, ("--ber", "1e-4", "--drop", "1e-4"), seed=5)
    vehicle = json.loads((Path(result["folder"]) / "sim-summary.json").read_text())
    damaged = vehicle["downlink_damaged_frames"]
    hello = [i for i in vehicle["hello_ack_frames"] if i not in set(damaged)]
    # the station counts from the HELLO_ACK it got at the start to the one it got at the end
    between = [i for i in damaged if hello[0] < i < hello[-1]]
    print(
        f"\nlink faults: station lost {result['link']['lost_since_hello']}, "
        f"emulator damaged {len(between)} of its frames in between; "
        f"vehicle rx CRC errors {result['link'].get('vehicle_rx_crc_errors')}"
    )
    assert len(between) > 0
    assert result["link"]["lost_since_hello"] == len(between)
    assert result["link"]["crc_errors"] > 0
    # and it still parks, if less closely: the vehicle drops the commands the line damaged,
    # which the station cannot know it held instead (about 1 in 100 at this error rate)
    p, _ = final_pose(truth(result))
    assert 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0]))) <= 3.0


async def test_large_maneuver_lands_under_the_current_through_level_1(tmp_path) -> None:
    """1 m forward, 0.5 m sideways and 90 degrees of yaw in six legs under a 2 cm/s current:
    Level 1 meets its 1 mm, and the final POSE, a tenth of a second later (the water has
    carried the vehicle 2 mm), is referred back along the drift to that landing: the truth
    there is 0.02 mm and under 0.03 degree from the target (docs/station.md). Held to 1 mm
    and 0.2 degree."""
    result = await run_session("large-maneuver", tmp_path)
    records = truth(result)
    at = result["final"]["pose_time_s"]
    rec = min(records, key=lambda r: abs(r["t"] - at))
    p = np.array(rec["p"])
    w, x, y, z = rec["q"]
    yaw = np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    error_mm = 1000 * float(np.linalg.norm(p - np.array([1.0, 0.5, 0.0])))
    print(f"\nlarge maneuver: {error_mm:.2f} mm, yaw {yaw:.3f} deg (truth at the final POSE)")
    assert error_mm <= 1.0
    assert abs(yaw - 90.0) <= 0.2
    assert result["final"]["referred_back_s"] == pytest.approx(0.1)
    # Level 1 met its 1 mm, and the current carried the vehicle off while the props were
    # held at zero for the final measurement: every end outside the tolerance says why
    if result["final"]["position_error_mm"] > 1.0:
        (stop,) = result["level1_stops"]
        assert "met the tolerance" in stop["why"] and "current" in stop["why"], stop
        text = (Path(result["folder"]) / "summary.txt").read_text()
        assert f"Level 1 ended outside its tolerance at t={stop['t']:.2f} s" in text


async def test_park_under_tracking_noise_parks_with_averaged_poses(tmp_path) -> None:
    """The tank's tracking system with 0.5 mm and 0.05 degree of normal error on each axis
    of every POSE; Level 1 averages 10 POSEs for each measurement. Its measurement is then
    about 0.28 mm off (the station says so), so the truth can end outside the 0.5 mm that
    Level 1 met as measured: 0.51 mm and 0.05 degree (docs/station.md), held to the
    tolerance and twice that measurement error, 1.1 mm, and 0.1 degree. It takes the still
    water for still:
    the drift from one noisy POSE to another read as a current of a few tenths of a mm/s,
    which a correction aimed millimetres upstream of."""
    noise = ("--pose-noise-mm", "0.5", "--pose-noise-deg", "0.05")
    result = await run_session(
        "park",
        tmp_path,
        noise,
        edit=lambda s: replace(s, level1=replace(s.level1, pose_samples=10)),
        seed=3,
    )
    p, r = final_pose(truth(result))
    error_mm = 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0])))
    print(f"\npark under tracking noise: {error_mm:.3f} mm, {angle_deg(r):.4f} deg (truth)")
    assert error_mm <= 1.1
    assert angle_deg(r) <= 0.1
    assert result["final"]["current_mm_s"] == [0.0, 0.0, 0.0]
    assert result["final"]["tracking_noise_mm"] == pytest.approx(0.5, rel=0.25)


async def test_in_a_current_the_final_measurement_is_referred_back_to_the_landing(
    tmp_path,
) -> None:
    """Park in 5 mm/s of water under 0.5 mm of tracking noise, Level 1 averaging as many
    POSEs as the noise needs ("auto": 8 here): the final measurement takes 8 POSEs more,
    their mean time 1.2 s after the landing's measurement, over which the water (4.5 mm/s as
    flown, whole mm/s on each axis) carries the vehicle 5.4 mm, and is referred back along
    the measured drift to when the landing was measured. The final pose is the landing's,
    within Level 1's 0.5 mm and the measurement's own noise (docs/station.md: 0.42 mm, 0.33
    by the truth at that moment); held to 1 mm both ways."""

    def in_water(s):
        level1 = replace(s.level1, pose_samples=None)  # "auto"
        return replace(s, level1=level1, current_asked_mm_s=(4.33, 2.5, 0.0))  # 5 mm/s

    result = await run_session("park", tmp_path, ("--pose-noise-mm", "0.5"), edit=in_water)
    final = result["final"]
    assert 0.7 <= final["referred_back_s"] <= 2.0, final
    assert final["position_error_mm"] <= 1.0, final
    at = final["pose_time_s"]
    landing = min(truth(result), key=lambda r: abs(r["t"] - at))
    # the target is 5 cm from the start as measured (a noisy POSE, the water moving it)
    error_mm = 1000 * float(np.linalg.norm(np.array(landing["p"]) - final["target_m"]))
    print(f"\npark in 5 mm/s, auto: {final['position_error_mm']:.3f} mm, truth {error_mm:.3f}")
    assert error_mm <= 1.0
    assert "referred back along the drift" in (Path(result["folder"]) / "summary.txt").read_text()


async def test_park_with_a_yaw_failure_and_recovery_switches_back_and_parks(tmp_path) -> None:
    """Level 2 on a recovery: the yaw pair comes back while the Example (b) script flies; the
    station zeroes the props, takes the authority back to Example (a) and parks with it."""
    result = await run_session("park-yaw-recovery", tmp_path)
    records = truth(result)
    p, r = final_pose(records)
    error_mm = 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0])))
    switches = result["switches"]
    assert [s["new"] for s in switches] == ["{A1, A2, A4}", "{A1, A2, A3, A4}"]
    assert switches[1]["reason"] == "prop 5 recovered, prop 6 recovered"
    # the recovery as the vehicle had it (the first prop to come back), and the first tick
    # after it of the props held at zero
    t_back = next(
        rec["t"]
        for before, rec in itertools.pairwise(records)
        if rec["prop_ok"] & ~before["prop_ok"]
    )
    t_zero = zeroed_after(records, t_back)
    print(
        f"\npark-yaw-recovery: {error_mm:.3f} mm, {angle_deg(r):.4f} deg from the target "
        f"(truth); Level 2 zeroed the props {1000 * (t_zero - t_back):.0f} ms after the recovery"
    )
    # docs/station.md: 0.005 mm and 0.005 degree; held to Level 1's 0.5 mm and 0.1 degree
    assert 0.03 <= t_zero - t_back <= 0.12
    assert error_mm <= 0.5
    assert angle_deg(r) <= 0.1


async def test_a_silent_weak_prop_is_corrected_by_level_1(tmp_path) -> None:
    """Prop 3 gives 60% of its thrust from 2 s on (WEAK: its health bit stays set, so Level 2
    never hears of it). The open-loop script lands millimetres off (8.6 mm and 1.5 degrees,
    once); Level 1's corrections, planned from the measured pose, bring it in: 0.38 mm and
    0.06 degree (docs/station.md), held to Level 1's 0.5 mm and 0.1 degree."""
    weak = Fault(2.0, 3, FaultKind.WEAK, 60)
    result = await run_session("park", tmp_path, edit=lambda s: replace(s, faults=(weak,)))
    assert result["switches"] == []
    # the first correction's aim (gamma, translation last): how far the fault threw the leg
    aim = result["plans"][1]["gamma"]
    p, r = final_pose(truth(result))
    error_mm = 1000 * float(np.linalg.norm(p - np.array([0.0, 0.05, 0.0])))
    print(f"\npark with prop 3 WEAK: {error_mm:.3f} mm, {angle_deg(r):.4f} deg (truth)")
    assert 1000 * float(np.linalg.norm(aim[3:])) > 2.0
    assert error_mm <= 0.5
    assert angle_deg(r) <= 0.1


async def test_a_fault_timed_after_the_session_ends_is_reported_not_injected(tmp_path) -> None:
    late = Fault(900.0, 5, FaultKind.DEAD)
    result = await run_session(
        "park",
        tmp_path,
        edit=lambda s: replace(s, faults=(late,), level1=replace(s.level1, enabled=False)),
    )
    (missed,) = result["faults_not_injected"]
    assert missed["at"] == 900.0 and missed["props"] == [5]
    assert missed["why"].startswith("ended at ")
    assert result["faults"] == []  # nothing was injected


async def test_without_matplotlib_the_summary_says_there_is_no_plot(tmp_path, monkeypatch) -> None:
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    result = await run_session(
        "park", tmp_path, edit=lambda s: replace(s, level1=replace(s.level1, enabled=False))
    )
    folder = Path(result["folder"])
    assert not (folder / "session.png").exists()
    assert "no session.png: matplotlib is not installed" in (folder / "summary.txt").read_text()


async def test_the_pictures_are_drawn_in_the_planning_worker_not_the_station(tmp_path) -> None:
    """A session run by name leaves session.png and path.png, drawn in its planning worker
    (which loads matplotlib while the legs fly): the station's own process never imports
    matplotlib, which cost a session's end 0.8 s (docs/station.md, "The session folder")."""
    import subprocess
    import sys

    from tests.session_helpers import ROOT

    script = (
        "import sys\n"
        "from station.commands.main import main\n"
        f"code = main(['run', 'park', '--out', {str(tmp_path)!r}])\n"
        "print('matplotlib' in sys.modules, code)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert run.stdout.strip().splitlines()[-1] == "False 0", run.stdout + run.stderr
    (folder,) = tmp_path.iterdir()
    assert (folder / "session.png").stat().st_size > 10_000
    assert (folder / "path.png").stat().st_size > 10_000
