"""The truth log's lines, written out by hand for speed, are json.dumps's own bytes for any
state the vehicle can be in: floats of any size, numpy's among them, faults, a body in
water's velocity; a number that is not finite is written as json writes it."""

from __future__ import annotations

import io
import json
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.body import BodyModel, WaterBody
from firmware_sim.emulator import Emulator, EmulatorConfig
from firmware_sim.props import Fault, FaultKind
from firmware_sim.truth_log import TruthLog, record

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=200, deadline=None)
@given(
    now=st.floats(0, 1e6),
    position=st.tuples(floats, finite, finite),
    attitude=st.tuples(finite, finite, finite, finite),
    speeds=st.lists(floats, min_size=6, max_size=6),
    commands=st.tuples(*[st.integers(-127, 127)] * 6),
    faults=st.dictionaries(
        st.integers(1, 6),
        st.tuples(st.sampled_from(list(FaultKind)), st.integers(-127, 127)),
        max_size=3,
    ),
    as_numpy=st.booleans(),
)
def test_each_line_is_what_json_dumps_writes(
    now, position, attitude, speeds, commands, faults, as_numpy
) -> None:
    emu = Emulator(EmulatorConfig())
    out = io.StringIO()
    log = TruthLog(out, emu.config)
    emu.body.position = tuple(np.float64(v) for v in position) if as_numpy else position
    emu.body.attitude = attitude
    emu.props.speeds = speeds
    emu.commands = commands
    emu.props.faults.clear()
    for prop, (kind, value) in faults.items():
        emu.props.faults[prop] = Fault(kind, value)
    start = out.tell()
    log.write(emu, now)
    line = out.getvalue()[start:]
    assert line == json.dumps(record(emu, now)) + "\n"
    if not all(math.isfinite(v) for v in (*position, *speeds)):
        assert "NaN" in line or "Infinity" in line


def test_a_body_in_water_writes_its_velocity_as_json_would() -> None:
    config = EmulatorConfig(body=BodyModel.load("scamp"))
    emu = Emulator(config)
    assert isinstance(emu.body, WaterBody)
    out = io.StringIO()
    log = TruthLog(out, config)
    for velocity in (
        (0.1234567891234, -2e-12, 0.0, 1.5, float("nan"), 3.0),
        (0.1234567891234, -2e-12, 0.0, 1.5, 2.0, 3.0),
    ):
        emu.body.velocity = velocity
        start = out.tell()
        log.write(emu, 1.0)
        assert out.getvalue()[start:] == json.dumps(record(emu, 1.0)) + "\n"
    assert '"nu": [0.123456789, -0.0, 0.0, 1.5, 2.0, 3.0]' in out.getvalue()
