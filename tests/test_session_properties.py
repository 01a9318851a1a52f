"""Session files as a user might write them, generated: every one is either read or refused
with one SessionError naming the key, never another exception (a traceback at the CLI)."""

import copy
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from station.session.spec.bundled_files import bundled
from station.session.spec.config import Session, SessionError, load, loads

BASES = {name: tomllib.loads(path.read_text()) for name, path in bundled().items()}

KEYS = {
    "": ["name", "description", "authority", "colour"],
    "vehicle": ["baud", "stream_hz", "status_ms", "pose_ms", "lag", "delay", "compensate"],
    "sim": ["time_scale", "args", "seed", "lag", "delay", "ber", "drop", "pose_noise_mm",
            "pose_noise_deg", "pendulum_tau", "warp"],
    "current": ["mm_s", "speed_mm_s", "heading_deg"],
    "level1": ["enabled", "tolerance_mm", "tolerance_deg", "max_corrections",
               "correction_tf", "pose_samples"],
    "lockstep": ["plan_s"],
    "maneuver": ["script", "gamma", "target", "tf", "eps", "M", "refine", "legs"],
    "fault": ["at", "prop", "props", "kind", "value"],
    "check": ["kind", "max", "expected", "tolerance", "name"],
}  # fmt: skip

values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.one_of(st.integers(-300, 300), st.floats(-1e3, 1e3), st.text(max_size=4)),
             max_size=8),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)  # fmt: skip


def _set(data: dict[str, Any], table: str, key: str, value: Any) -> None:
    if table == "":
        target = data
    elif table in ("maneuver", "fault", "check"):
        tables = data.setdefault(table, [{}])
        if not isinstance(tables, list) or not tables:
            data[table] = tables = [{}]
        target = tables[0] if isinstance(tables[0], dict) else {}
    else:
        target = data.setdefault(table, {})
        if not isinstance(target, dict):
            data[table] = target = {}
    if value is None:
        target.pop(key, None)  # TOML has no null: a key left out
    else:
        target[key] = value


def _toml(data: dict[str, Any]) -> str:
    import tomli_w

    return tomli_w.dumps(data)


@given(
    base=st.sampled_from(sorted(BASES)),
    edits=st.lists(st.tuples(st.sampled_from(sorted(KEYS)), st.data()), min_size=1, max_size=4),
    values=st.lists(values, min_size=4, max_size=4),
)
def test_a_session_file_is_read_or_refused_with_one_line(base, edits, values) -> None:
    data = copy.deepcopy(BASES[base])
    for (table, draw), value in zip(edits, values, strict=False):
        key = draw.draw(st.sampled_from(KEYS[table]))
        _set(data, table, key, value)
    try:
        text = _toml(data)
    except (TypeError, ValueError):
        return  # not a TOML document at all (tomli-w refuses it): nothing to read
    try:
        session = loads(text, Path("generated.toml"))
    except SessionError as err:
        message = str(err)
        assert message.startswith("generated.toml: ") and "\n" not in message
        return
    assert isinstance(session, Session) and session.maneuvers


@pytest.mark.parametrize("name", sorted(BASES))
def test_every_bundled_session_reads_back_from_its_own_tables(name: str) -> None:
    session = load(bundled()[name])
    again = loads(_toml(session.tables), bundled()[name])
    assert again == session


# keys that set how long a session flies, held short so that each generated one flies in
# seconds (everything else as generated)
SHORT = {("maneuver", "tf"): 20.0, ("level1", "correction_tf"): 5.0, ("maneuver", "legs"): 2}


def _shortened(data: dict[str, Any]) -> None:
    for (table, key), most in SHORT.items():
        tables = data.get(table)
        for t in tables if isinstance(tables, list) else [tables]:
            if isinstance(t, dict) and isinstance(t.get(key), (int, float)):
                t[key] = min(t[key], most)
    level1 = data.get("level1")
    if isinstance(level1, dict) and isinstance(level1.get("max_corrections"), int):
        level1["max_corrections"] = min(level1["max_corrections"], 1)


@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(
    edits=st.lists(st.tuples(st.sampled_from(sorted(KEYS)), st.data()), min_size=1, max_size=3),
    values=st.lists(values, min_size=3, max_size=3),
)
def test_a_generated_session_flies_or_is_refused_in_one_line_at_the_cli(
    edits, values, tmp_path_factory
) -> None:
    """Through `scamp-station run`, as a user runs a file: it flies (exit 0, 1, or 3 for a
    link the file made too noisy) or it is refused before anything starts with one line and
    exit 2; never a traceback."""
    import subprocess
    import sys

    data = copy.deepcopy(BASES["park"])
    for (table, draw), value in zip(edits, values, strict=False):
        _set(data, table, draw.draw(st.sampled_from(KEYS[table])), value)
    _shortened(data)
    try:
        text = _toml(data)
    except (TypeError, ValueError):
        return
    folder = tmp_path_factory.mktemp("generated")
    path = folder / "generated.toml"
    path.write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "station", "run", str(path), "--out", str(folder / "out")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    said = run.stdout + run.stderr
    assert "Traceback" not in said, text + said
    assert run.returncode in (0, 1, 2, 3), text + said
    if run.returncode == 2:
        lines = run.stderr.strip().splitlines() or [
            ln for ln in run.stdout.splitlines() if "session stopped:" in ln
        ]
        assert len(lines) == 1, text + said
