"""`scamp-station identify` on the embedded vehicle with props it does not know: it must
give back the profile scamp-sim was built with, within stated tolerances, in a few minutes
of vehicle time, and leave the vehicle where it found it."""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib
from pathlib import Path

import pytest

from firmware_sim.prop_profile import PropProfile, PropResponse
from station.commands.main import main

# one worker runs the module, so that its identification (the module's fixture) is flown
# once and not on each worker a test lands on (pyproject's --dist loadgroup)
pytestmark = pytest.mark.xdist_group("identify")

PROFILE = """
delay = 0.2
[prop.1]
gain_reverse = 0.7
[prop.3]
lag_forward = 0.5
[prop.5]
deadband = 5
"""


@pytest.fixture(scope="module")
def identified(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, Path]:
    folder = tmp_path_factory.mktemp("identify")
    (folder / "props.toml").write_text(PROFILE)
    truth = folder / "truth.jsonl"
    out = folder / "vehicle.toml"
    sim = f"--pendulum-tau 0 --prop-profile {folder / 'props.toml'} --truth-log {truth}"
    # prop 1's weak reverse bends pair 1's rotation line: a fit identify flags, so it says
    # so on its last line and exits 1, the profile written all the same
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["identify", "--out", str(out), "--sim", sim]) == 1
    (folder / "printed.txt").write_text(printed.getvalue())
    return tomllib.loads(out.read_text()), out, truth


def test_identify_gives_back_each_props_delay_lag_gain_and_deadband(identified) -> None:
    tables, _, _ = identified
    props, sigmas = tables["prop"], tables["uncertainty"]["prop"]
    true = PropProfile.from_tables(tomllib.loads(PROFILE), PropResponse())
    for n in range(1, 7):
        got, prop = props[str(n)], true.props[n - 1]
        # the delay as the station sees it: the vehicle's, and up to a tick to its next tick
        assert prop.delay_s <= got["delay"] <= prop.delay_s + 0.025, n
        assert got["lag_forward"] == pytest.approx(prop.lag_forward_s, rel=0.03), n
        assert got["lag_reverse"] == pytest.approx(prop.lag_reverse_s, rel=0.03), n
        assert got["gain_forward"] == pytest.approx(prop.gain_forward, rel=0.02), n
        assert got["gain_reverse"] == pytest.approx(prop.gain_reverse, rel=0.02), n
        assert abs(got["deadband"] - prop.deadband) <= 1.0, n
        assert all(sigmas[str(n)][k] >= 0 for k in got), n


def test_identify_does_the_papers_figure_11_and_writes_a_profile_scamp_sim_reads(
    identified,
) -> None:
    tables, out, _ = identified
    pair2 = tables["calibration"]["pair2"]  # pitch, with ideal props
    assert pair2["rot_units_per_rad_s"] == pytest.approx(163, rel=0.01)
    assert pair2["trans_units_per_m_s"] == pytest.approx(500, rel=0.01)
    assert pair2["rot_straight"] and len(pair2["rot_points"]) == 6
    assert not tables["calibration"]["pair1"]["rot_straight"]  # prop 1's weak reverse shows
    # the profile is one scamp-sim takes back (the vehicle as measured, emulated)
    again = PropProfile.from_tables({"prop": tables["prop"]}, PropResponse())
    assert again.props[0].gain_reverse == pytest.approx(0.7, rel=0.02)
    assert out.with_suffix(".png").read_bytes().startswith(b"\x89PNG")


def test_the_calibration_on_the_default_vehicle_covers_the_truth(tmp_path, capsys) -> None:
    """The default emulator has its pendulum on (tau 4 s): it rights roll and pitch as the
    pairs turn them, which read pairs 1 and 2 at 203 units per rad/s for a vehicle of 163.
    The fit models it, and each figure's uncertainty covers the truth (within 3 sigma)."""
    out = tmp_path / "vehicle.toml"
    assert main(["identify", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1].startswith("wrote "), printed[-1]
    for k, pair in tomllib.loads(out.read_text())["calibration"].items():
        for key, truth in (("rot_units_per_rad_s", 163.0), ("trans_units_per_m_s", 500.0)):
            sigma = pair[f"{key}_sigma"]
            assert abs(pair[key] - truth) <= 3 * sigma, (k, key, pair[key], sigma)
            assert sigma < 0.005 * truth, (k, key, sigma)  # and it says something
        assert pair["rot_straight"] and pair["trans_straight"], k


def test_identify_says_a_flagged_fit_last(identified) -> None:
    """The fixture's run exits 1 for pair 1's lines, bent by prop 1's weak reverse (both
    its rotation and its translation use prop 1 both ways): its last line says why."""
    _, out, _ = identified
    last = (out.parent / "printed.txt").read_text().splitlines()[-1]
    assert last == (
        "identify: pair 1's rotation calibration is not straight; pair 1's translation "
        f"calibration is not straight (see the points in {out}): the profile is written, "
        "and its calibration is in doubt"
    )


def test_identify_leaves_the_vehicle_where_it_found_it(identified) -> None:
    _, _, truth = identified
    records = [json.loads(line) for line in truth.read_text().splitlines()[1:]]
    # a few minutes of vehicle time: 6 here, the calibration waiting for the slowest prop
    # (lag 0.5 s, delay 0.2 s) to settle at each command
    assert records[-1]["t"] < 420
    last = records[-1]
    assert last["mode"] == "DISARMED" and last["cmd"] == [0] * 6
    assert last["p"] == [0.0, 0.0, 0.0] and last["q"] == [1.0, 0.0, 0.0, 0.0]  # SIM_RESET


def test_identify_tolerates_tracking_noise_and_a_noisy_line(tmp_path) -> None:
    """0.5 mm and 0.05 degree of tracking noise in every POSE, and a bit error rate of
    1e-4 both ways (frames lost and damaged): the same figures, within the same reach."""
    out = tmp_path / "vehicle.toml"
    sim = "--pendulum-tau 0 --pose-noise-mm 0.5 --pose-noise-deg 0.05 --ber 1e-4 --seed 3"
    assert main(["identify", "--out", str(out), "--sim", sim]) == 0
    tables = tomllib.loads(out.read_text())
    for n in range(1, 7):
        got = tables["prop"][str(n)]
        assert got["lag_forward"] == pytest.approx(0.3, rel=0.03)
        assert got["gain_reverse"] == pytest.approx(1.0, rel=0.02)
    for k in range(1, 4):
        pair = tables["calibration"][f"pair{k}"]
        assert pair["rot_units_per_rad_s"] == pytest.approx(163, rel=0.01)
        assert pair["trans_units_per_m_s"] == pytest.approx(500, rel=0.01)


def test_identify_flies_the_vehicle_back_where_it_found_it_without_sim_reset(tmp_path) -> None:
    """`--fly-back`, as on a vehicle without SIM_RESET: between the experiments and at the
    end the station steers the vehicle home on POSE, with what it has measured of the props
    so far. Slow props (lag 0.6 s, delay 0.2 s), one weak in reverse, one with a deadband,
    and no pendulum to right it: the truth ends 0.29 mm and 0.13 degree from the start, as
    docs/station.md says (held to 0.3 mm and 0.15 degree; the homing aims for 5 mm and 1).
    With the lag of 0.6 s the Figure-11 line still reads 163 and 500 (it waits for the
    slowest prop to settle).
    Prop 1's weak reverse bends pair 1's lines: identify flags them and exits 1."""
    (tmp_path / "props.toml").write_text(
        "delay = 0.2\nlag = 0.6\n[prop.1]\ngain_reverse = 0.5\n[prop.4]\ndeadband = 5\n"
    )
    truth, out = tmp_path / "truth.jsonl", tmp_path / "vehicle.toml"
    sim = f"--pendulum-tau 0 --prop-profile {tmp_path / 'props.toml'} --truth-log {truth}"
    assert main(["identify", "--fly-back", "--out", str(out), "--sim", sim]) == 1
    records = [json.loads(line) for line in truth.read_text().splitlines()[1:]]
    first, last = records[0], records[-1]
    assert last["t"] < 600 and last["mode"] == "DISARMED" and last["cmd"] == [0] * 6
    moved_mm = 1000 * math.dist(first["p"], last["p"])
    overlap = abs(sum(a * b for a, b in zip(first["q"], last["q"], strict=True)))
    turned_deg = math.degrees(2 * math.acos(min(1.0, overlap)))
    # it started where SIM_RESET would have put it, and ends within 0.3 mm and 0.15 degree
    assert max(abs(v) for v in first["p"]) < 1e-9 and first["q"][0] == 1.0
    print(f"\nflown back: {moved_mm:.3f} mm, {turned_deg:.4f} degrees from the start")
    assert moved_mm <= 0.3 and turned_deg <= 0.15, (moved_mm, turned_deg)
    assert max(math.hypot(*r["p"][:2]) for r in records) > 0.1  # it had been moved well away
    tables = tomllib.loads(out.read_text())
    assert tables["prop"]["1"]["gain_reverse"] == pytest.approx(0.5, rel=0.02)
    assert tables["prop"]["2"]["lag_forward"] == pytest.approx(0.6, rel=0.03)
    assert abs(tables["prop"]["4"]["deadband"] - 5) <= 1
    pair3 = tables["calibration"]["pair3"]
    assert pair3["rot_units_per_rad_s"] == pytest.approx(163, rel=0.01)
    assert pair3["trans_units_per_m_s"] == pytest.approx(500, rel=0.01)
