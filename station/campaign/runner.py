"""Running a campaign on Dask: a LocalCluster of worker processes on this machine, or a
cluster given by its scheduler's address (`dask scheduler`, `dask worker` on other hosts).

Each run is one task: a lockstep session with its own scamp-sim, on whichever worker Dask
gives it. Dask retries a run whose worker died on another one; a run that fails (a planner
refusal, an uncontrollable authority, a link that broke) is a row with its reason. Each
finished run is written at once as a Parquet part of its own (`runs/run-NNNNN.parquet`),
so that a crash or Ctrl-C loses no finished run, and `--resume` runs only what is missing;
`results.parquet` is all of them, in order.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import shutil
import threading
import time
from collections.abc import Callable, Coroutine, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..session.spec.result import SessionResult
from .metrics import Row, row_of
from .spec import Campaign, Run

PARTS = "runs"
SESSIONS = "sessions"
RESULTS = "results.parquet"

_planner: ThreadPoolExecutor | None = None
#: the runs this worker process is flying now: each one's loop and session task, so that a
#: campaign stopped by a signal can end them as a session ends on Ctrl-C
_flying: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Task[Any]]] = {}
_flying_lock = threading.Lock()
_stopping = threading.Event()  # set in a worker once its campaign is stopped: no new runs
STOP_WAIT_S = 60.0  # wall seconds a stopped campaign waits for its runs in flight to end


def _worker_planner() -> ThreadPoolExecutor:
    """The planning pool of this worker process, for all the runs it flies. A thread, not a
    process: a Dask worker may not have children of its own, and in lockstep the plan's
    cost in vehicle time is fixed however the CPU is shared."""
    global _planner
    if _planner is None:
        _planner = ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner")
    return _planner


def fly(base: str, values: tuple[tuple[str, Any], ...], seed: int, folder: str,
        metrics: tuple[str, ...], decide: tuple[str, ...] = ()) -> Row:  # fmt: skip
    """One run, on a worker: the base session with `values` set, lockstep, vehicle `seed`;
    its row, passed as the checks in `decide` say (all, if empty)."""
    from ..runtime.lockstep import lockstep_loop_factory
    from ..session.records.view import SessionView
    from ..session.runner import SessionRunner
    from ..session.spec.config import load

    started = time.perf_counter()
    row: Row
    if _stopping.is_set():  # the campaign was stopped: this run is for --resume
        return failed_row(RuntimeError("not flown: the campaign was stopped"))
    try:
        session = load(Path(base), values)
        runner = SessionRunner(
            session,
            None,
            folder,
            seed=seed,
            view=SessionView(session.name, quiet=True),
            planner=_worker_planner(),
            plot=False,
            record=False,  # the rerun command flies it again, session.mcap and all
        )
        with asyncio.Runner(loop_factory=lockstep_loop_factory) as loop:
            result = loop.run(_flown_here(runner.run()))
        row = row_of(result, metrics, decide) | {"folder": str(result.folder)}
    except Exception as err:  # a run that fails is a row with its reason
        row = failed_row(err)
    return row | {"wall_s": time.perf_counter() - started}


async def _flown_here(session: Coroutine[Any, Any, SessionResult]) -> SessionResult:
    """A run's session, known to `_stop_flying` while it flies."""
    task = asyncio.ensure_future(session)
    key = threading.get_ident()
    with _flying_lock:
        _flying[key] = (asyncio.get_running_loop(), task)
    try:
        return await task
    finally:
        with _flying_lock:
            _flying.pop(key, None)


def _stop_flying() -> int:
    """In each worker, when the campaign is stopped (Ctrl-C, SIGTERM, SIGHUP): cancel every
    run in flight, as Ctrl-C cancels a session, so that each zeroes its props, disarms its
    vehicle and writes its folder; the runs queued here are not started. How many were."""
    _stopping.set()
    with _flying_lock:
        flying = list(_flying.values())
    for loop, task in flying:
        loop.call_soon_threadsafe(task.cancel)
    return len(flying)


def failed_row(err: BaseException) -> Row:
    """A run that did not fly to its end: its reason."""
    return {
        "passed": False,
        "failed_checks": "",
        "error": f"{type(err).__name__}: {err}",
        "folder": "",
    }


def _column(values: list[Any]) -> Callable[[Any], Any]:
    """How a varied key is stored: as a number where every value is one, else as text."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return float
    return lambda v: v if isinstance(v, str) else json.dumps(v)


def _part(out: Path, index: int) -> Path:
    return out / PARTS / f"run-{index:05d}.parquet"


def finished(out: Path) -> set[int]:
    """Indices of the runs already written in `out`."""
    return {int(p.stem.split("-")[1]) for p in (out / PARTS).glob("run-*.parquet")}


def column_kinds(campaign: Campaign) -> dict[str, Callable[[Any], Any]]:
    """How each varied key is stored, from every value the campaign gives it."""
    return {k: _column([dict(r.values)[k] for r in campaign.runs]) for k in campaign.keys}


def write_row(out: Path, run: Run, row: Row, kinds: dict[str, Callable[[Any], Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    record: Row = {"index": run.index, "seed": run.seed}
    record |= {k: kinds[k](v) for k, v in run.values}
    record |= row
    table = pa.Table.from_pylist([record])
    final = _part(out, run.index)
    partial = final.with_suffix(".partial")
    pq.write_table(table, partial)
    partial.replace(final)  # whole or not there: a crash mid-write leaves no part


def assemble(out: Path) -> Any:
    """Every part, one table in run order, written as results.parquet."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((out / PARTS).glob("run-*.parquet"))
    if not parts:
        return None
    table = pa.concat_tables([pq.read_table(p) for p in parts], promote_options="default")
    table = table.sort_by("index")
    pq.write_table(table, out / RESULTS)
    return table


@dataclass
class Outcome:
    total: int
    ran: int
    failed: int
    skipped: int  # already done (--resume)
    wall_s: float


def _ignore_stop_signals() -> None:
    """In each worker: Ctrl-C at a terminal, SIGTERM or SIGHUP reach the whole process
    group, and are the campaign's to handle (it ends the runs in flight, each disarming its
    vehicle, keeps what finished and shuts the cluster down)."""
    import threading

    from ..runtime.lifetime import ignore_stop_signals

    if threading.current_thread() is threading.main_thread():
        ignore_stop_signals()


@contextlib.contextmanager
def _client(
    workers: int,
    scheduler: str | None,
    dashboard: Callable[[str], None] | None = None,
    tls: tuple[str, str, str] | None = None,
) -> Iterator[Any]:
    """A client of the cluster at `scheduler`, or of a LocalCluster of `workers` processes.
    The scheduler's web server listens on a free port of loopback, with no dashboard unless
    `dashboard` is given (it is handed the dashboard's address): Dask's default port 8787,
    taken by another cluster, printed a warning on every campaign."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        security = None
        if tls is not None:  # a cluster elsewhere, reached over TLS: Dask's own Security
            from distributed.security import Security

            ca, cert, key = tls
            security = Security(
                tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, require_encryption=True
            )
        with Client(scheduler, timeout="10s", security=security) as client:
            if dashboard is not None:
                dashboard(str(client.dashboard_link))
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0" if dashboard is not None else None,
            # without a dashboard the scheduler still serves /health and the like: on a
            # free port, not on 8787
            scheduler_kwargs=None if dashboard is not None else {"dashboard_address": ":0"},
            silence_logs=logging.CRITICAL,  # a worker that dies is retried, and said so here
            host="127.0.0.1",
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(_ignore_stop_signals)
        if dashboard is not None:
            dashboard(str(client.dashboard_link))
        yield client


def run_campaign(
    campaign: Campaign,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    on_row: Callable[[Run, Row], None] | None = None,
    dashboard: Callable[[str], None] | None = None,
    signed: tuple[tuple[str, Any], ...] = (),
    tls: tuple[str, str, str] | None = None,
) -> Outcome:
    """Fly every run not yet finished in `out`, writing each as it finishes; `dashboard`,
    if given, is handed the cluster's dashboard address (and there is one). `signed`: the
    session keys that fly each run signed ([link] key and key_id, from --key); `tls`: the CA,
    certificate and key for a scheduler at tls://..."""
    from distributed import as_completed

    started = time.perf_counter()
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    done = finished(out)
    if done and not resume:
        raise FileExistsError(
            f"{out} already holds {len(done)} finished run(s) of a campaign: --resume to "
            "run only what is missing, or another --out"
        )
    todo = [r for r in campaign.runs if r.index not in done]
    kinds = column_kinds(campaign)
    failed = 0
    with _client(workers or os.cpu_count() or 1, scheduler, dashboard, tls) as client:
        futures = {
            client.submit(
                fly,
                str(campaign.base),
                run.values + signed,
                run.seed,
                str(out / SESSIONS / f"run-{run.index:05d}"),
                campaign.metrics,
                campaign.decide,
                key=f"{campaign.name}-run-{run.index}-{campaign.seed}",
                pure=False,
            ): run
            for run in todo
        }
        try:
            for future in as_completed(futures):
                run = futures[future]
                try:
                    row = future.result()
                except Exception as err:  # the run's task itself was lost (its workers died)
                    row = failed_row(err)
                write_row(out, run, row, kinds)
                failed += not row["passed"]
                if on_row is not None:
                    on_row(run, row)
        except KeyboardInterrupt:  # a stop signal: the runs in flight end as sessions do
            _end_runs_in_flight(client, list(futures))
            raise
    return Outcome(len(campaign.runs), len(todo), failed, len(done), time.perf_counter() - started)


def _end_runs_in_flight(client: Any, futures: list[Any]) -> None:
    """End the runs in flight on every worker as Ctrl-C ends a session, start no more, and
    wait for them (a bounded wait: a worker that does not answer is shut down with the
    cluster). What they leave is not a finished run: --resume flies it."""
    from distributed import wait

    with contextlib.suppress(Exception):  # a worker that is gone has nothing to end
        client.run(_stop_flying)
    with contextlib.suppress(Exception):
        wait([f for f in futures if f.status == "pending"], timeout=STOP_WAIT_S)


def prune_folders(out: Path, keep: set[int]) -> None:
    """Remove the session folders of runs not in `keep` (the report's worst runs, and
    every failed one): a campaign of a thousand runs would keep gigabytes of truth logs."""
    for folder in (out / SESSIONS).glob("run-*"):
        if int(folder.name.split("-")[1]) not in keep:
            shutil.rmtree(folder, ignore_errors=True)
