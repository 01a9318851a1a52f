"""The package as a user installs it: a wheel, in a fresh venv, run from an empty directory,
with the bundled sessions as package data (not files beside a checkout), called by its path
with the venv not activated, another installation's broken scamp-sim first on PATH."""

import json
import os
import subprocess
import sys

from tests.session_helpers import ROOT


def test_a_wheel_in_a_fresh_venv_runs_a_bundled_session_from_an_empty_directory(
    tmp_path,
) -> None:
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w", str(wheels)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (wheel,) = wheels.glob("scamp_station-*.whl")
    venv = tmp_path / "venv"
    # its dependencies from this machine (numpy, scipy, ...): the station is the wheel's
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, timeout=120)  # fmt: skip
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--no-deps", str(wheel)],
                   check=True, capture_output=True, timeout=300)  # fmt: skip
    empty = tmp_path / "empty"
    empty.mkdir()
    # the venv is not on PATH (a pipx-style install, a script calling venv/bin/scamp-station),
    # and whatever scamp-sim is first there is not this installation's, and broken
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    broken = elsewhere / "scamp-sim"
    broken.write_text("#!/bin/sh\necho 'Traceback: not this scamp-sim' >&2\nexit 1\n")
    broken.chmod(0o755)
    env = os.environ | {"PATH": f"{elsewhere}{os.pathsep}{os.environ['PATH']}"}
    where = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import station; print(station.__file__)"],
        cwd=empty, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert where.stdout.startswith(str(venv))  # the wheel's, not the checkout's
    listed = subprocess.run([str(venv / "bin" / "scamp-station"), "sessions"], cwd=empty,
                            env=env, capture_output=True, text=True, check=True)  # fmt: skip
    assert "park-yaw-failure" in listed.stdout and "park " in listed.stdout
    run = subprocess.run(
        [str(venv / "bin" / "scamp-station"), "run", "park"],
        cwd=empty, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    (folder,) = (empty / "results").iterdir()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] and summary["clock"]["kind"] == "lockstep"
