"""Campaigns as a researcher runs them: `scamp-station campaign` on a LocalCluster over
loopback, its runs each repeatable alone, a table that survives Ctrl-C and a worker killed
mid-run, and a bad campaign file named before anything runs."""

import contextlib
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from station.campaign.report import rerun_command
from station.campaign.spec import CampaignError, load_campaign
from station.runtime import frame_log
from station.session.spec.bundled_files import bundled
from station.session.spec.config import load
from station.session.spec.overrides import parse
from tests.processes import children
from tests.session_helpers import ROOT, station_process

# a short park: 4 s of maneuver and no Level 1, so that a run takes about a second
BASE = """
name = "short-park"
authority = "a"
[sim]
args = ["--pendulum-tau", "0"]
[[maneuver]]
script = "park-a"
gamma = [0, 0, 0, 0, 0.01, 0]
tf = 4
eps = 0.2
M = 2
[level1]
enabled = false
[[check]]
kind = "position_error_mm"
max = 1.0
"""


def _campaign(tmp_path: Path, runs: int = 5, extra: str = "") -> Path:
    (tmp_path / "short-park.toml").write_text(BASE)
    path = tmp_path / "small.toml"
    path.write_text(
        f"""
name = "small"
base = "short-park.toml"
seed = 11
runs = {runs}
[[param]]
key = "sim.pose_noise_mm"
values = [0.0, 0.4]
[[param]]
key = "current.speed_mm_s"
uniform = [0.0, 3.0]
[[param]]
key = "current.heading_deg"
uniform = [0.0, 360.0]
{extra}
"""
    )
    return path


def _station(*args: str) -> subprocess.Popen[str]:
    return station_process(*args, own_group=True)


def test_a_campaign_on_a_local_cluster_and_two_of_its_runs_alone(tmp_path) -> None:
    out = tmp_path / "out"
    station = _station("campaign", str(_campaign(tmp_path, runs=10)), "--workers", "2",
                       "--out", str(out), "--keep-all")  # fmt: skip
    text, _ = station.communicate(timeout=600)
    assert station.returncode in (0, 1), text
    assert "Traceback" not in text
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["index"] for r in table] == list(range(20))  # 2 cells x 10 runs, in order
    assert {r["sim.pose_noise_mm"] for r in table} == {0.0, 0.4}
    assert all(r["error"] == "" for r in table)
    assert (out / "report.md").read_text().count("rerun alone: `scamp-station run ") == 10
    campaign = load_campaign(tmp_path / "small.toml")
    for row in (table[3], table[14]):  # each repeated alone, by the command the report gives
        command = shlex.split(rerun_command(campaign, row))
        assert command[:2] == ["scamp-station", "run"]
        alone = tmp_path / f"alone-{row['index']}"
        subprocess.run([sys.executable, "-m", "station", *command[1:], "--out", str(alone)],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)  # fmt: skip
        folder = next(alone.iterdir())
        truth = (folder / "truth.jsonl").read_bytes()
        assert truth == (Path(row["folder"]) / "truth.jsonl").read_bytes()
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["final"]["position_error_mm"] == row["position_error_mm"]
        # a campaign's run writes no session.mcap (13% of its time); its rerun alone does
        assert not (Path(row["folder"]) / "session.mcap").exists()
        assert (folder / "session.mcap").stat().st_size > 0


@contextlib.contextmanager
def _dask_cluster(tmp_path: Path) -> Iterator[str]:
    """`dask scheduler` and `dask worker --nworkers 2` on loopback, as a cluster elsewhere is
    started; the scheduler's address."""
    address_file = tmp_path / "scheduler.json"
    scheduler = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1"]
    scheduler += ["--port", "0", "--no-dashboard", "--scheduler-file", str(address_file)]
    started = [subprocess.Popen(scheduler, cwd=ROOT, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60  # a bound on waiting, not a timing claim
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(address_file.read_text())["address"]
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address,
                  "--nworkers", "2", "--nthreads", "1", "--no-dashboard"]  # fmt: skip
        started.append(subprocess.Popen(worker, cwd=ROOT, stderr=subprocess.DEVNULL))
        yield address
    finally:
        for process in reversed(started):
            process.terminate()
            process.wait(timeout=30)


def test_the_same_seed_gives_the_same_table_however_the_runs_are_spread(tmp_path) -> None:
    """On 1 worker, on 2, and through a scheduler's address (workers started apart): the same
    table, errors and passes included, and the same exit status. Every run flies to its end
    and each lands elsewhere, so runs that all failed alike would not pass for a table."""
    tables, codes = [], []
    with _dask_cluster(tmp_path) as address:
        for way in (("--workers", "1"), ("--workers", "2"), ("--scheduler", address)):
            out = tmp_path / way[0].strip("-") / way[1].replace(":", "_").replace("/", "_")
            station = _station("campaign", str(_campaign(tmp_path, runs=2)), *way,
                               "--out", str(out))  # fmt: skip
            text, _ = station.communicate(timeout=600)
            codes.append(station.returncode)
            assert "Traceback" not in text, text
            rows = pq.read_table(out / "results.parquet").to_pylist()
            tables.append([{k: "nan" if v != v else v for k, v in r.items()  # NaN as itself
                            if k not in ("wall_s", "folder")} for r in rows])  # fmt: skip
    assert tables[0] == tables[1] == tables[2]
    assert codes[0] == codes[1] == codes[2] in (0, 1)
    # every run flew to its end, and they are not all alike: the tables say something
    assert all(r["error"] == "" for r in tables[0])
    assert len({r["position_error_mm"] for r in tables[0]}) == len(tables[0])


def _parts(out: Path) -> int:
    return len(list((out / "runs").glob("run-*.parquet")))


def test_ctrl_c_keeps_every_finished_run_and_resume_runs_the_rest(tmp_path) -> None:
    out = tmp_path / "out"
    campaign = str(_campaign(tmp_path, runs=6))
    station = _station("campaign", campaign, "--workers", "1", "--out", str(out))
    deadline = time.monotonic() + 300
    while (not out.exists() or _parts(out) < 3) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(station.pid, signal.SIGINT)
    text, _ = station.communicate(timeout=120)
    assert station.returncode == 130, text
    assert "finished runs kept" in text and "Traceback" not in text
    kept = _parts(out)
    assert 3 <= kept < 12
    again = _station("campaign", campaign, "--workers", "2", "--out", str(out), "--resume")
    text, _ = again.communicate(timeout=600)
    assert f"({12 - kept} run now, {kept} before" in text, text
    assert [r["index"] for r in pq.read_table(out / "results.parquet").to_pylist()] == list(
        range(12)
    )


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:
        return ""


def _is_worker(cmdline: str) -> bool:
    """A Dask worker process of a LocalCluster (multiprocessing's spawn, not its tracker)."""
    return "spawn_main" in cmdline and "resource_tracker" not in cmdline


def test_a_worker_killed_mid_run_has_its_run_flown_elsewhere(tmp_path) -> None:
    out = tmp_path / "out"
    station = _station("campaign", str(_campaign(tmp_path, runs=4)), "--workers", "2",
                       "--out", str(out))  # fmt: skip
    killed = None
    deadline = time.monotonic() + 300  # a bound on waiting, not a timing claim
    while killed is None and time.monotonic() < deadline:
        # each worker flies its run's vehicle in its own process (sim://): once a run is
        # armed, with two workers on four runs, each worker has one in flight
        flying = any(
            '"ARMED"' in t.read_text()[-4000:] for t in out.glob("sessions/*/*/truth.jsonl")
        )
        workers = [c for c in children(station.pid) if _is_worker(_cmdline(c))]
        if flying and workers:
            os.kill(workers[0], signal.SIGKILL)
            killed = workers[0]
        time.sleep(0.05)
    assert killed is not None
    text, _ = station.communicate(timeout=600)
    assert "Traceback" not in text, text
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["index"] for r in rows] == list(range(8))
    assert all(r["error"] == "" for r in rows), [r["error"] for r in rows]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('[[param]]\nkey = "sim.warp"\nvalues = [1]', "sim.warp: is not a key this table knows"),
        ('[[param]]\nkey = "sim.ber"\nuniform = [0.3, 0.1]', "param[4].uniform: needs lo < hi"),
        ('[[param]]\nkey = "sim.ber"\ngauss = [0, 1]', "param[4].gauss: is not a key"),
        ('[[param]]\nkey = "sim.ber"\nvalues = [2.0]', "sim.ber: must be 0..0.5, got 2.0"),
        ('[[param]]\nkey = "maneuver[0].tf"\nvalues = [2.0]', "tables are counted from 1"),
        (
            '[[param]]\nkeys = ["fault[1].kind", "fault[1].value"]\nchoice = [["STUCK"]]',
            "param[4].choice[1]: must be a list of 2 values, one a key",
        ),
    ],
)
def test_a_bad_campaign_file_is_one_line_before_anything_runs(tmp_path, extra, message) -> None:
    station = _station("campaign", str(_campaign(tmp_path, extra=extra)), "--out",
                       str(tmp_path / "out"))  # fmt: skip
    text, _ = station.communicate(timeout=120)
    assert station.returncode == 2, text
    assert message in text and len(text.strip().splitlines()) == 1, text
    assert not (tmp_path / "out").exists()


def test_the_bundled_campaigns_read_and_expand(tmp_path) -> None:
    campaigns = bundled("campaigns")
    assert set(campaigns) == {
        "level2-robustness", "level2-gentle", "tank-experiment", "tank-dynamics"
    }  # fmt: skip
    tank = load_campaign(campaigns["tank-experiment"])
    # the paper's question, decided by the yaw check alone at the paper's 10 degrees
    assert tank.decide == ("net yaw, open loop and uncompensated",)
    assert dict(tank.runs[0].values)["check[2].tolerance"] == 10
    robustness = load_campaign(campaigns["level2-robustness"])
    assert len(robustness.runs) == 1000
    # a fault's kind and value drawn together: a third STUCK at 3 or 6 units either way
    faults = [(dict(r.values)["fault[1].kind"], dict(r.values)["fault[1].value"])
              for r in robustness.runs]  # fmt: skip
    assert set(faults) == {("DEAD", 0)} | {("STUCK", v) for v in (-6, -3, 3, 6)}
    assert 0.25 < sum(kind == "STUCK" for kind, _ in faults) / len(faults) < 0.42
    for run in robustness.runs[:40]:  # each a valid session
        session = load(robustness.base, overrides=run.values)
        assert session.faults[0].kind.name == dict(run.values)["fault[1].kind"]
    assert len(load_campaign(campaigns["tank-experiment"]).runs) == 25
    gentle = load_campaign(campaigns["level2-gentle"])
    assert len(gentle.runs) == 200
    assert all(0 <= dict(r.values)["current.speed_mm_s"] <= 3 for r in gentle.runs)
    # the body in water known only roughly: each run a valid session on the scamp body,
    # identified first, its coefficients within the ranges
    dynamics = load_campaign(campaigns["tank-dynamics"])
    assert len(dynamics.runs) == 200
    for run in dynamics.runs[:20]:
        values = dict(run.values)
        assert 0.7 <= values["sim.body_change.added_mass"] <= 1.3
        assert 0.5 <= values["sim.body_change.drag"] <= 1.5
        assert 0.8 <= values["sim.body_change.pendulum"] <= 1.2
        assert all(abs(values[f"sim.body_change.misalign_deg.{n}"]) <= 3 for n in range(1, 7))
        session = load(dynamics.base, overrides=run.values)
        assert session.identify and session.sim_args.count("--body-change") == 9
    (tmp_path / "no-base.toml").write_text("runs = 3\n")
    with pytest.raises(CampaignError, match="base: is required"):
        load_campaign(tmp_path / "no-base.toml")


def test_a_campaign_decides_on_the_checks_it_names_and_says_which_failed(tmp_path) -> None:
    """`decide` names the checks that decide a run's pass; report.md names the failing
    checks of each failed run; the table says how many vehicle seconds each run flew."""
    base = BASE + '\n[[check]]\nname = "never"\nkind = "switches"\nexpected = 5\ntolerance = 0\n'
    (tmp_path / "short-park.toml").write_text(base)
    campaign = tmp_path / "decide.toml"
    campaign.write_text('name = "decide"\nbase = "short-park.toml"\nseed = 1\nruns = 2\n'
                        'decide = ["position_error_mm"]\n')  # fmt: skip
    other = tmp_path / "all.toml"
    other.write_text('name = "all"\nbase = "short-park.toml"\nseed = 1\nruns = 2\n')
    text, _ = _station("campaign", str(campaign), "--workers", "1", "--out",
                       str(tmp_path / "d")).communicate(timeout=300)  # fmt: skip
    assert "2 passed, 0 failed" in text, text
    text, _ = _station("campaign", str(other), "--workers", "1", "--out",
                       str(tmp_path / "a")).communicate(timeout=300)  # fmt: skip
    assert "0 passed, 2 failed" in text, text
    rows = pq.read_table(tmp_path / "a" / "results.parquet").to_pylist()
    assert [r["failed_checks"] for r in rows] == ["never", "never"]
    assert all(4.0 < r["vehicle_s"] < 30.0 for r in rows), [r["vehicle_s"] for r in rows]
    report = (tmp_path / "a" / "report.md").read_text()
    assert report.count("; failed: never") == 2
    assert "every check of the base session passed" in report
    assert "these checks passed: `position_error_mm`" in (tmp_path / "d" / "report.md").read_text()


def test_a_small_campaign_of_stuck_props_passes_every_run_physics_allows(tmp_path) -> None:
    """park-stuck with the stuck prop and its speed drawn together, in up to 3 mm/s of
    water: each run feasible, and each parks (the issue's small campaign)."""
    campaign = tmp_path / "stuck.toml"
    campaign.write_text(
        'name = "stuck"\nbase = "park-stuck"\nseed = 5\nruns = 4\n'
        '[[param]]\nkeys = ["fault[1].prop", "fault[1].value"]\n'
        "choice = [[5, 4], [1, -4], [3, 3], [2, 4]]\n"
        '[[param]]\nkey = "current.speed_mm_s"\nuniform = [0.0, 3.0]\n'
        '[[param]]\nkey = "current.heading_deg"\nuniform = [0.0, 360.0]\n'
    )
    station = _station("campaign", str(campaign), "--workers", "2", "--out",
                       str(tmp_path / "out"))  # fmt: skip
    text, _ = station.communicate(timeout=600)
    assert station.returncode == 0, text
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert len(rows) == 4 and all(r["fault[1].value"] != 0 for r in rows)
    assert [r["verdict"] for r in rows] == ["feasible"] * 4
    assert all(r["passed"] for r in rows), [(r["position_error_mm"], r["error"]) for r in rows]
    # the report's command flies a run alone to the same truth log, its whole numbers whole
    command = shlex.split(rerun_command(load_campaign(campaign), rows[0]))
    assert f"fault[1].value={rows[0]['fault[1].value']:.0f}" in command
    alone = tmp_path / "alone"
    subprocess.run([sys.executable, "-m", "station", *command[1:], "--out", str(alone)],
                   capture_output=True, text=True, timeout=120, cwd=tmp_path)  # fmt: skip
    truth = (next(alone.iterdir()) / "truth.jsonl").read_bytes()
    assert truth == (Path(rows[0]["folder"]) / "truth.jsonl").read_bytes()


def test_the_rerun_command_sets_each_key_as_the_campaign_drew_it() -> None:
    """The table keeps numbers as floats and lists as JSON text; a rerun sets the values
    the campaign drew: a list of props, a whole STUCK speed."""
    robustness = load_campaign(bundled("campaigns")["level2-robustness"])
    run = next(r for r in robustness.runs if dict(r.values)["fault[1].kind"] == "STUCK")
    drawn = dict(run.values)
    row = {"index": run.index, "seed": run.seed} | {
        k: float(v) if isinstance(v, int) else json.dumps(v) if isinstance(v, list) else v
        for k, v in drawn.items()
    }
    command = shlex.split(rerun_command(robustness, row))
    props = drawn["fault[1].props"]
    assert f"fault[1].props=[{', '.join(map(str, props))}]" in command
    assert f"fault[1].value={drawn['fault[1].value']}" in command
    sets = [command[i + 1] for i, arg in enumerate(command) if arg == "--set"]
    session = load(robustness.base, overrides=tuple(parse(text) for text in sets))
    assert session.faults[0].value == drawn["fault[1].value"]


def test_a_decide_that_names_no_check_is_one_line(tmp_path) -> None:
    (tmp_path / "short-park.toml").write_text(BASE)
    campaign = tmp_path / "nope.toml"
    campaign.write_text('base = "short-park.toml"\ndecide = ["nope"]\n')
    station = _station("campaign", str(campaign), "--out", str(tmp_path / "out"))
    text, _ = station.communicate(timeout=120)
    assert station.returncode == 2, text
    assert "decide: 'nope' is not a check of short-park.toml" in text
    assert len(text.strip().splitlines()) == 1, text


def test_no_dashboard_unless_asked_and_its_address_when_asked(tmp_path) -> None:
    """Dask's default dashboard port taken (another cluster): no warning about it; with
    --dashboard, the address is printed."""
    import socket

    try:
        taken = socket.create_server(("127.0.0.1", 8787))
    except OSError:
        taken = None  # someone holds it already: the case itself
    try:
        base = tmp_path / "short-park.toml"
        base.write_text(BASE)
        one = tmp_path / "one.toml"
        one.write_text('name = "one"\nbase = "short-park.toml"\nruns = 1\n')
        text, _ = _station("campaign", str(one), "--workers", "1", "--out",
                           str(tmp_path / "a")).communicate(timeout=300)  # fmt: skip
        assert "Port 8787" not in text and "Dask dashboard" not in text, text
        text, _ = _station("campaign", str(one), "--workers", "1", "--out", str(tmp_path / "b"),
                           "--dashboard").communicate(timeout=300)  # fmt: skip
        assert "Port 8787" not in text, text
        assert any(ln.startswith("Dask dashboard: http://127.0.0.1:")
                   for ln in text.splitlines()), text  # fmt: skip
    finally:
        if taken is not None:
            taken.close()


def test_the_report_draws_what_a_campaign_asks(tmp_path, monkeypatch) -> None:
    """The tank-experiment campaign's report, from a table of runs that all failed: no
    pass-rate bar is empty (passed and failed stacked, each bar with its count), net yaw is
    drawn against the paper's 180 +- 10 band, the axes say what the keys and metrics are,
    and no position error is drawn for a campaign of rotations only."""
    import pyarrow as pa

    from station.campaign import report

    figures: dict[str, object] = {}
    monkeypatch.setattr(report, "_save", lambda fig, path: figures.__setitem__(path.name, fig))
    campaign = load_campaign(bundled("campaigns")["tank-experiment"])
    rows = [dict(r.values) | {"index": r.index, "seed": r.seed, "passed": False,
                              "net_yaw_deg": 150.0 + i, "position_error_mm": 0.0,
                              "attitude_error_deg": 20.0, "error": "", "folder": "",
                              "failed_checks": "net yaw, open loop and uncompensated"}
            for i, r in enumerate(campaign.runs)]  # fmt: skip
    report.write_report(campaign, tmp_path, pa.Table.from_pylist(rows))
    lag = figures["pass-rate-sim.lag.png"].axes[0]
    bars = [b for b in lag.patches if b.get_height() > 0]
    assert len(bars) == 5 and all(b.get_facecolor()[0] > 0.5 for b in bars)  # red, not empty
    assert [t.get_text() for t in lag.texts] == ["0/5"] * 5
    assert lag.get_xlabel() == "the vehicle's prop lag, sim.lag (s)"
    yaw = figures["net_yaw_deg-against-sim.lag.png"].axes[0]
    (band,) = yaw.patches
    low = band.get_y()  # the band spans the axes' width, from 180 - 10 to 180 + 10
    assert (low, low + band.get_height()) == (170.0, 190.0)  # the paper's 10, as the run has it
    assert yaw.get_ylabel() == "net yaw from start to end (measured) (deg)"
    (errors,) = figures["errors.png"].axes  # the attitude's alone
    assert errors.get_xlabel().startswith("final attitude error")


def test_a_signed_campaign_on_a_tls_cluster_elsewhere(tmp_path) -> None:
    """campaign --scheduler tls://... with Dask's TLS (a certificate made here, on loopback,
    the cluster requiring encryption) and --key: each run flies signed on its worker; a
    scheduler at tls:// without the three files is one line."""
    import os

    from distributed import LocalCluster
    from distributed.security import Security

    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key),
         "-out", str(cert), "-days", "1", "-subj", "/CN=localhost",
         "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
        check=True, capture_output=True,
    )  # fmt: skip
    secret = tmp_path / "signing.key"
    fd = os.open(secret, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, os.urandom(32))
    os.close(fd)
    security = Security(
        tls_ca_file=str(cert), tls_scheduler_cert=str(cert), tls_scheduler_key=str(key),
        tls_worker_cert=str(cert), tls_worker_key=str(key), tls_client_cert=str(cert),
        tls_client_key=str(key), require_encryption=True,
    )  # fmt: skip
    out = tmp_path / "out"
    cluster_options = dict(
        n_workers=1, threads_per_worker=1, processes=True, protocol="tls", host="127.0.0.1"
    )
    # the cluster in this process sets its own SIGINT handling: put back what was there, so
    # that no later test in this worker starts a child with SIGINT ignored
    sigint = signal.getsignal(signal.SIGINT)
    with LocalCluster(security=security, dashboard_address=None, **cluster_options) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        refused = _station("campaign", str(_campaign(tmp_path, runs=1)), "--scheduler", address)
        said, _ = refused.communicate(timeout=60)
        assert refused.returncode == 2 and "needs --tls-ca, --tls-cert and" in said, said
        station = _station("campaign", str(_campaign(tmp_path, runs=1)), "--scheduler",
                           address, "--tls-ca", str(cert), "--tls-cert", str(cert),
                           "--tls-key", str(key), "--key", str(secret), "--limit", "1",
                           "--out", str(out), "--keep-all")  # fmt: skip
        text, _ = station.communicate(timeout=300)
    signal.signal(signal.SIGINT, sigint)
    assert station.returncode in (0, 1), text
    (row,) = pq.read_table(out / "results.parquet").to_pylist()
    assert row["error"] == "", row
    first = next(frame_log.records(Path(row["folder"])))
    assert first["msg"] == "HELLO_SIGNED"


def test_the_report_counts_infeasible_runs_apart(tmp_path, monkeypatch) -> None:
    """Runs physics forbade (verdict infeasible) are neither passed nor failed ones of the
    station's: the report gives feasible, infeasible and passed, and each key's table too."""
    import pyarrow as pa

    from station.campaign import report

    monkeypatch.setattr(report, "_save", lambda fig, path: None)
    campaign = load_campaign(bundled("campaigns")["level2-robustness"])
    verdicts = ["infeasible", "infeasible", "feasible", "feasible", "feasible", "feasible"]
    rows = [dict(r.values) | {"index": r.index, "seed": r.seed, "passed": i == 2,
                              "verdict": verdicts[i], "position_error_mm": 1.0,
                              "attitude_error_deg": 0.1, "net_yaw_deg": 0.0, "error": "",
                              "folder": "", "failed_checks": ""}
            for i, r in enumerate(campaign.runs[:6])]  # fmt: skip
    text = report.write_report(campaign, tmp_path, pa.Table.from_pylist(rows)).read_text()
    assert "**1 of 6 runs passed**" in text
    assert "4 were feasible, 2 infeasible" in text
    assert "of the feasible ones **1 passed** (25.0%)" in text
    assert "| value | runs | feasible | passed |" in text
