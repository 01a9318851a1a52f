"""`scamp-station identify`: fly the experiments (experiments.py) on the vehicle as it is,
fit what it said (step_fit.py, calibration_fit.py), and write what was measured: the
vehicle profile as TOML (each prop's figures, in the keys of a scamp-sim prop profile,
their uncertainties, the calibration of each pair) and a Figure-11-style plot."""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import protocol as p
from protocol.vehicle import COMMAND_MAX, N_PAIRS, N_PROPS, ROTATION_AXIS
from scamp_cli import package_version
from scamp_cli.json_documents import JsonObject
from scamp_cli.keys import SigningKey

from ..planning.actuators import PropModel
from ..planning.prop_specs import PropSpec
from ..runtime.link import VehicleLink
from ..runtime.ports import in_process_url
from ..runtime.streamer import CommandStreamer
from .calibration_fit import MODEL_SHARE, LineFit, effective_commands, fit_line
from .experiments import (
    CALIBRATION_COMMANDS,
    POSE_MS_CALIBRATION,
    SETTLE_S,
    STAIRS,
    STATUS_MS_CALIBRATION,
    STEP_COMMAND,
    Experimenter,
    Readings,
    Schedule,
    calibration_schedule,
    props_schedule,
    props_status_ms,
    rate_over,
    resting,
    settle_time,
    tilt_over,
)
from .homing import TOLERANCE_DEG, TOLERANCE_MM, Homecoming, Homing
from .response_fit import KINEMATIC_SHARE, NAMES, RATE_HZ, Flown, ResponseFit, fit_response
from .step_fit import Figure, deadband, fit_step, gain

STREAM_HZ = 25.0  # MOTOR_CMD rate: room on the line for STATUS every 30 ms


@dataclass(frozen=True)
class PropFigures:
    delay: Figure
    lag_forward: Figure
    lag_reverse: Figure
    gain_forward: Figure
    gain_reverse: Figure
    deadband: Figure
    residual_rms: float

    KEYS = ("delay", "lag_forward", "lag_reverse", "gain_forward", "gain_reverse", "deadband")

    def spec(self) -> PropSpec:
        """The prop as the station steers it, each figure kept within PropSpec's ranges (a
        fit that strays outside them is not worth failing a flight home for)."""

        def within(value: float, low: float, high: float) -> float:
            return min(max(value, low), high)

        return PropSpec(
            delay_s=within(self.delay.value, 0.0, 10.0),
            lag_forward_s=within(self.lag_forward.value, 0.0, 10.0),
            lag_reverse_s=within(self.lag_reverse.value, 0.0, 10.0),
            gain_forward=within(self.gain_forward.value, 0.05, 10.0),
            gain_reverse=within(self.gain_reverse.value, 0.05, 10.0),
            deadband=within(self.deadband.value, 0.0, COMMAND_MAX - 1.0),
        )


@dataclass(frozen=True)
class Identification:
    vehicle: str
    props: tuple[PropFigures, ...]
    rotation: tuple[LineFit, ...]  # command units per rad/s, per pair
    translation: tuple[LineFit, ...]  # command units per m/s, per pair
    vehicle_s: float
    homecomings: tuple[Homecoming, ...] = ()  # flights back, on a vehicle not reset
    response: ResponseFit | None = None  # the body in water fitted to the Figure-11 POSEs

    def tables(self) -> JsonObject:
        """The vehicle profile: [prop.N] in a scamp-sim profile's keys, [uncertainty.prop.N]
        their standard uncertainties, [calibration.pairK] each pair's line and points."""
        props: JsonObject = {}
        sigmas: JsonObject = {}
        for n, figures in enumerate(self.props, 1):
            props[str(n)] = {k: round(getattr(figures, k).value, 6) for k in PropFigures.KEYS}
            sigmas[str(n)] = {k: round(getattr(figures, k).sigma, 6) for k in PropFigures.KEYS}
        calibration: JsonObject = {}
        body = self.response is not None and self.response.is_body
        for k in range(N_PAIRS):
            rot, trans = self.rotation[k], self.translation[k]
            if body:  # not at steady state: the points for the record, no line
                calibration[f"pair{k + 1}"] = {
                    "steady": False,
                    "rot_points": _points(rot),
                    "trans_points": _points(trans),
                }
                continue
            calibration[f"pair{k + 1}"] = {
                "rot_units_per_rad_s": round(rot.units_per_rate.value, 3),
                "rot_units_per_rad_s_sigma": round(rot.units_per_rate.sigma, 3),
                "rot_straight": rot.straight,
                "rot_points": _points(rot),
                "trans_units_per_m_s": round(trans.units_per_rate.value, 3),
                "trans_units_per_m_s_sigma": round(trans.units_per_rate.sigma, 3),
                "trans_straight": trans.straight,
                "trans_points": _points(trans),
            }
        uncertainty: JsonObject = {"prop": sigmas}
        tables: JsonObject = {"prop": props, "uncertainty": uncertainty, "calibration": calibration}
        fit = self.response
        if fit is not None and fit.is_body:
            r = fit.response
            tables["response"] = {
                "inertia_length": [round(v, 6) for v in r.inertia_length],
                "linear": [round(v, 6) for v in r.linear],
                "righting": round(r.righting, 6),
                "swing": [round(v, 6) for v in r.swing],
                "reaction": [round(v, 6) for v in r.reaction],
            }
            response_sigma: JsonObject = {
                name: round(sigma, 6) for name, sigma in zip(NAMES, fit.sigma, strict=True)
            }
            loose = fit.loose()
            if loose:
                response_sigma["not_separated"] = loose
            uncertainty["response"] = response_sigma
        return tables

    def flagged(self) -> list[str]:
        """The fits this identification flags, one phrase each (a calibration line that is
        not straight): a profile written from them is in doubt. On a body in water the
        Figure-11 windows are not at steady state (a body takes tens of seconds to reach
        it), so their lines are not straight by nature: the response fit explains those
        POSEs instead, and the lines are not flagged."""
        if self.response is not None and self.response.is_body:
            return []
        return [
            f"pair {k + 1}'s {kind} calibration is not straight"
            for k in range(N_PAIRS)
            for kind, line in (("rotation", self.rotation[k]), ("translation", self.translation[k]))
            if not line.straight
        ]

    def lines(self) -> list[str]:
        out = [f"identified {self.vehicle!r} in {self.vehicle_s:.0f} s of vehicle time"]
        for n, f in enumerate(self.props, 1):
            out.append(
                f"prop {n}: delay {f.delay} s, lag {f.lag_forward} / {f.lag_reverse} s, gain "
                f"{f.gain_forward} / {f.gain_reverse} (forward / reverse), deadband {f.deadband}"
            )
        for k in range(N_PAIRS):
            rot, trans = self.rotation[k], self.translation[k]
            if self.response is not None and self.response.is_body:
                out.append(
                    f"pair {k + 1}: its Figure-11 windows are not at steady state on a body in "
                    "water (the response below explains them): no line"
                )
                continue
            out.append(
                f"pair {k + 1}: {rot.units_per_rate} units per rad/s"
                f"{'' if rot.straight else ' (not straight: see the points)'}, "
                f"{trans.units_per_rate} units per m/s"
                f"{'' if trans.straight else ' (not straight: see the points)'}"
            )
        fit = self.response
        if fit is not None:
            ratio = fit.cost_kinematic / max(fit.cost_body, 1e-12)
            if fit.is_body:
                loose = fit.loose()
                out.append(
                    f"{fit.response.describe()} (its fit explains the POSEs "
                    f"{ratio:.0f} times better than the kinematics'"
                    + (f"; not separated: {', '.join(loose)}" if loose else "")
                    + ")"
                )
            else:
                out.append(
                    "it answers as the paper's kinematics: a body in water fits its POSEs no "
                    f"better (cost {fit.cost_body:.3g} against the kinematics' "
                    f"{fit.cost_kinematic:.3g}), so the profile has no [response]"
                )
        else:
            out.append(
                "it answers as the paper's kinematics: they follow its translations within "
                f"{KINEMATIC_SHARE:.0%} of the distance flown, so the profile has no [response]"
            )
        if self.homecomings:
            last = self.homecomings[-1]
            out.append(
                f"flown back where it was found {len(self.homecomings)} times (no SIM_RESET): "
                f"it ends {last.position_mm:.2f} mm and {last.attitude_deg:.3f} degrees from "
                "its starting pose"
                + (
                    ""
                    if last.home
                    else f", outside the {TOLERANCE_MM:g} mm and {TOLERANCE_DEG:g} degree it "
                    "aims for"
                )
            )
        return out


def _points(line: LineFit) -> list[list[float]]:
    return [
        [c, round(r, 6), round(e, 6)]
        for c, r, e in zip(line.commands, line.rates, line.residuals, strict=True)
    ]


def _mean(figures: Sequence[Figure]) -> Figure:
    """The figures' weighted mean (by 1/sigma^2) and its uncertainty."""
    weights = [1 / max(f.sigma, 1e-9) ** 2 for f in figures]
    total = sum(weights)
    value = sum(w * f.value for w, f in zip(weights, figures, strict=True)) / total
    return Figure(value, 1 / math.sqrt(total))


def analyse_prop(prop: int, readings: Readings, times: list[float]) -> PropFigures:
    """Prop `prop` (0-based) from its own STATUS speeds; times: the schedule's change times
    (props_schedule): rest, +c, -c, rest, stairs."""
    t = [s[0] for s in readings.status]
    speed = [float(s[1][prop]) for s in readings.status]
    forward = fit_step(t, speed, times[1], times[2])
    reverse = fit_step(t, speed, times[2], times[3])
    coast = fit_step(t, speed, times[3], times[4])
    stair_speeds = []
    for j in range(len(STAIRS)):
        end = times[5 + j]
        held = [s for ts, s in zip(t, speed, strict=True) if ts < end]
        stair_speeds.append(held[-1] if held else 0.0)
    band = deadband(STAIRS, stair_speeds)
    return PropFigures(
        delay=_mean([forward.delay, reverse.delay, coast.delay]),
        lag_forward=forward.lag,
        lag_reverse=_mean([reverse.lag, coast.lag]),
        gain_forward=gain(forward.settled, STEP_COMMAND, band),
        gain_reverse=gain(reverse.settled, -STEP_COMMAND, band),
        deadband=band,
        residual_rms=max(forward.residual_rms, reverse.residual_rms, coast.residual_rms),
    )


def analyse_pair(
    pair: int,
    rotation: bool,
    readings: Readings,
    times: list[float],
    settle_s: float = SETTLE_S,
    props: Sequence[PropFigures] = (),
) -> LineFit:
    """The pair's Figure-11 line. Each point's command is where the pair's props stood on
    average over its window, through their delay and lag as measured (`props`, all six;
    none: as commanded), and a roll or pitch pair's points carry the tilt's pendulum term
    (`tilt_over`), fitted alongside: both bias the rates (calibration_fit)."""
    signed = [float(c * s) for c in CALIBRATION_COMMANDS for s in (1, -1)]
    windows = [(times[1 + i] + settle_s, times[2 + i]) for i in range(len(signed))]
    rates = [rate_over(readings.poses, t0, t1, pair, rotation) for t0, t1 in windows]
    tilts = [tilt_over(readings.poses, t0, t1, pair) for t0, t1 in windows]
    commands, sigmas = signed, None
    own = [f for n, f in enumerate(props) if n // 2 == pair]
    if own:
        delay = float(np.mean([f.delay.value for f in own]))
        lag = float(np.mean([v for f in own for v in (f.lag_forward.value, f.lag_reverse.value)]))
        commands = effective_commands(times[:-1], [0.0, *signed, 0.0], windows, delay, lag)
        sigmas = [MODEL_SHARE * abs(e - c) for e, c in zip(commands, signed, strict=True)]
    rights = rotation and ROTATION_AXIS[pair] != 2
    return fit_line(commands, rates, tilts if rights else None, sigmas)


def settle_of(props: Sequence[PropFigures]) -> float:
    """How long the slowest prop measured so far takes to settle (SETTLE_S if none yet)."""
    if not props:
        return SETTLE_S
    return settle_time(
        max(f.delay.value for f in props),
        max(max(f.lag_forward.value, f.lag_reverse.value) for f in props),
    )


async def identify_on(link: VehicleLink, fly_back: bool = False) -> Identification:
    """The experiments on a vehicle whose link is open and met (HELLO_ACK in hand). Between
    and after them the vehicle is put back where it was found: by SIM_RESET where the
    vehicle offers it, else (or with `fly_back`) by flying it there on POSE."""
    assert link.info is not None
    reset = link.info.simulator and not fly_back
    if reset:
        await link.expect_ok(p.SimReset())
    streamer = CommandStreamer(link, STREAM_HZ)
    streamer.hand(resting)
    task = asyncio.create_task(streamer.run(), name="identify-stream")
    homing = None if reset else Homing(link, streamer)
    experimenter = Experimenter(link, streamer, homing)
    props: list[PropFigures] = []
    rotation: list[LineFit] = []
    translation: list[LineFit] = []
    flights: list[Flown] = []
    try:
        if homing is not None:
            await homing.note_home()
        await link.arm()
        await experimenter.rates(props_status_ms(link), 0)
        readings, times = await experimenter.play(props_schedule())
        props = [analyse_prop(prop, readings, times) for prop in range(N_PROPS)]
        if homing is not None:
            homing.props[:] = [f.spec() for f in props]
        await experimenter.put_back(settle_of(props))
        settle_s = settle_of(props)
        await experimenter.rates(STATUS_MS_CALIBRATION, POSE_MS_CALIBRATION)
        for rotating, out in ((True, rotation), (False, translation)):
            for pair in range(N_PAIRS):
                schedule = calibration_schedule(pair, rotating, settle_s)
                readings, times = await experimenter.play(schedule)
                out.append(analyse_pair(pair, rotating, readings, times, settle_s, props))
                flights.append(flown(schedule, times, readings, not rotating))
                await experimenter.put_back(settle_s)
    finally:
        streamer.stop()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
        if link.error is None:
            with contextlib.suppress(p.ScampError):
                link.send(p.MotorCmd((0,) * N_PROPS))
                await link.disarm()
                await experimenter.rates(0, 0)
                if reset:  # left where it was found
                    await link.expect_ok(p.SimReset())
    specs = tuple(f.spec() for f in props)
    model = PropModel(
        max(max(s.lag_forward_s, s.lag_reverse_s) for s in specs),
        max(s.delay_s for s in specs),
        specs,
    )
    return Identification(
        link.info.firmware_id,
        tuple(props),
        tuple(rotation),
        tuple(translation),
        experimenter.vehicle_s,
        tuple(homing.flights) if homing is not None else (),
        fit_response(flights, model, link.calibration),
    )


def flown(schedule: Schedule, times: list[float], readings: Readings, translation: bool) -> Flown:
    """A Figure-11 experiment as the response fit takes it: its commands a firmware tick
    each from its start, and its POSEs from the first (the vehicle at rest there);
    `translation`, a pair pushed together."""
    start, end = times[0], times[-1]
    ticks = start + np.arange(round((end - start) * RATE_HZ) + 1) / RATE_HZ
    entry = np.clip(np.searchsorted(times, ticks, side="right") - 1, 0, len(schedule) - 1)
    commands = np.array([schedule[i][1] for i in entry], dtype=float)
    first = np.linalg.inv(readings.poses[0][1])
    return Flown(
        commands,
        np.array([t - start for t, _ in readings.poses]),
        np.array([first @ x for _, x in readings.poses]),
        translation,
    )


async def identify(
    port: str | None,
    sim_args: Sequence[str] = (),
    fly_back: bool = False,
    key: SigningKey | None = None,
) -> Identification:
    """On the vehicle on `port`, or on the embedded vehicle with scamp-sim's `sim_args`, in
    lockstep in this process (`sim://`, as a session's); signed under `key` if given (the
    embedded vehicle is given the same key file)."""
    signed = key.words() if key is not None else []
    url = port if port is not None else in_process_url(["--lockstep", *sim_args, *signed])
    link = VehicleLink(url, lockstep=True, key=key)
    await link.open()
    try:
        await link.meet(embedded=port is None)
        return await identify_on(link, fly_back)
    finally:
        await link.close(zero_motors=True, leave_lockstep=port is not None)


def write(result: Identification, out: Path) -> list[Path]:
    """vehicle.toml and, beside it, its Figure-11 plot (where matplotlib is installed)."""
    import tomli_w

    head = (
        f"# {result.vehicle} as measured by scamp-station identify {package_version()} on "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n"
    )
    out.write_text(head + tomli_w.dumps(result.tables()))
    written = [out]
    with contextlib.suppress(ImportError):
        written.append(plot(result, out.with_suffix(".png")))
    return written


def plot(result: Identification, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, N_PAIRS, figsize=(12, 7), constrained_layout=True)
    for row, (lines, unit) in enumerate(((result.rotation, "rad/s"), (result.translation, "m/s"))):
        for k, line in enumerate(lines):
            ax = axes[row][k]
            c = np.array(line.commands)
            ax.plot(c, line.rates, "o", label="measured (POSE)")
            grid = np.linspace(c.min(), c.max(), 50)
            slope = 1 / line.units_per_rate.value
            ax.plot(grid, slope * grid + line.intercept.value, "-", label="fit")
            kind = "rotation" if row == 0 else "translation"
            ax.set_title(
                f"pair {k + 1} {kind}\n{line.units_per_rate} units per {unit}", fontsize="medium"
            )
            ax.set_xlabel("command (units)")
            ax.set_ylabel(f"rate ({unit})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
    fig.suptitle(f"{result.vehicle}: command against measured rate (the paper's Figure 11)")
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
