"""Running a study's points: on a Dask cluster (a LocalCluster by default, or the scheduler
at an address) or serially in this process, each point's row stored as it arrives, so that a
study interrupted and started again runs only the points not yet done.

The output folder:
    study.yaml          the study file the folder was last run with (marks a study folder)
    points/KEY.json     one point's row, by the hash of its merged configuration (plan.py)
    results.parquet     the table: one row per point of the plan, in the plan's order
    recordings/         POINT_KEY.mcap per point run with --keep-recordings
    plots/, report.html the figures (plots.py)

Every worker runs one point at a time (one thread per worker process): numba's compiled
kernels are called from one thread each and MoorDyn's C library is not thread-safe, so
threads_per_worker=1 and processes=True.  A task holds its files' text, so a worker needs
this package installed and nothing from the client's filesystem; files shared by many
points (the excitation table, a BEM database) are scattered to the cluster once and handed
to each task by Dask.  At most a few tasks per worker are in flight at once, so a
10,000-point study holds only those in the scheduler.  A task is a batch of points
(batch_size): a point costs about as little as Dask's own work per task.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .plan import Point, Study, column
from .point import METRICS, TIMING, run_point

log = logging.getLogger(__name__)

POINTS_DIR, RECORDINGS_DIR, TABLE, MARKER = 'points', 'recordings', 'results.parquet', \
    'study.yaml'
IN_FLIGHT_PER_WORKER = 2
BATCHES_PER_WORKER = 8       # Dask tasks per worker a study is cut into, about (batch_size)
MAX_BATCH = 16               # points per Dask task, at most
SHARED_FILE_BYTES = 16384        # files this large go to the cluster once, not in every task


class ResultStore:
    """The rows of a study folder's points, one JSON file per point key."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.points = self.directory / POINTS_DIR

    def get(self, key: str) -> dict | None:
        path = self.points / f'{key}.json'
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None        # a row cut short by a kill: the point runs again

    def put(self, row: dict) -> None:
        self.points.mkdir(parents=True, exist_ok=True)
        path = self.points / f'{row["key"]}.json'
        partial = path.with_suffix('.part')
        partial.write_text(json.dumps(row))
        os.replace(partial, path)           # a row is either whole or absent

    def put_recording(self, point: Point, data: bytes) -> Path:
        path = self.directory / RECORDINGS_DIR / f'{point.index:05d}_{point.key}.mcap'
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return path


@dataclass
class Outcome:
    """What one invocation did: points run now, already stored, failed, and wall time."""

    run: int = 0
    skipped: int = 0
    failed: int = 0
    lost: int = 0            # tasks whose worker died: not stored, run again next time
    wall_time: float = 0.0   # [s]
    workers: int = 0


def failed_row(point: Point, error: str) -> dict:
    """The row of a point that never ran."""
    return {'key': point.key, **dict.fromkeys(METRICS + TIMING), 'error': error}


def todo(points: list[Point], store: ResultStore, rerun: bool, retry_failed: bool,
         outcome: Outcome) -> list[Point]:
    """The points to run now: each key once, not already stored (unless rerun, or failed and
    retry_failed); a point that cannot run is stored with its error at once."""
    out, seen = [], set()
    for point in points:
        if point.key in seen:
            continue
        seen.add(point.key)
        stored = None if rerun else store.get(point.key)
        if stored is not None and not (retry_failed and stored['error']):
            outcome.skipped += 1
            continue
        if point.task is None:
            store.put(failed_row(point, point.error))
            outcome.failed += 1
            continue
        out.append(point)
    return out


def _bar(total: int, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, disable=not enabled, unit='point', dynamic_ncols=True,
                file=sys.stderr, desc='study')


def _record(point: Point, result: dict, store: ResultStore, outcome: Outcome, bar) -> None:
    row = result['row']
    store.put(row)
    if result.get('mcap') is not None:
        store.put_recording(point, result['mcap'])
    outcome.run += 1
    outcome.failed += bool(row['error'])
    bar.set_postfix(done=outcome.run, failed=outcome.failed, refresh=False)
    bar.update(1)


def run_serial(points: list[Point], store: ResultStore, outcome: Outcome,
               progress: bool = False) -> None:
    """Every point in this process, one after the other."""
    outcome.workers = 1
    with _bar(len(points), progress) as bar:
        for point in points:
            _record(point, run_point(point.task), store, outcome, bar)


def _shipped(task: dict, client, shared: dict) -> dict:
    """The task with each file of SHARED_FILE_BYTES or more replaced by a future of its
    bytes, scattered to the cluster once per distinct content (Dask hands the bytes to the
    worker in place of the future): a 0.5 MB database goes over the network once per
    worker, not once per point."""
    files = {}
    for name, data in task['files'].items():
        if len(data) < SHARED_FILE_BYTES:
            files[name] = data
            continue
        digest = hashlib.sha256(data).hexdigest()
        if digest not in shared:
            shared[digest] = client.scatter(data, hash=False)
        files[name] = shared[digest]
    return {**task, 'files': files}


def run_points(tasks: list[dict]) -> list[dict]:
    """run_point of each task, in order: one Dask task for a batch of points."""
    return [run_point(task) for task in tasks]


def batch_size(points: int, workers: int) -> int:
    """Points per Dask task: about BATCHES_PER_WORKER tasks per worker, at most MAX_BATCH
    points each.  A point of the engine costs ~0.1 s per 10 s of lab time, as little as
    Dask's own work per task; a batch keeps the workers busy and the client quiet, and
    enough batches per worker still balance the load and move the progress bar."""
    return max(1, min(MAX_BATCH, points // max(1, BATCHES_PER_WORKER * workers)))


def run_dask(points: list[Point], store: ResultStore, outcome: Outcome, client,
             progress: bool = False) -> None:
    """Every point on the cluster behind `client`, in batches (batch_size), a bounded number
    in flight; a batch whose worker died is counted as lost (not stored: its points run
    again when the study restarts)."""
    from distributed import as_completed
    workers = sum(client.nthreads().values())
    outcome.workers = max(len(client.nthreads()), 1)
    window = max(IN_FLIGHT_PER_WORKER * workers, 2)
    size = batch_size(len(points), workers)
    queue = [points[i:i + size] for i in range(0, len(points), size)][::-1]
    by_future = {}
    shared: dict[str, object] = {}      # sha-256 of a large file -> its future on the cluster

    def submit():
        batch = queue.pop()
        future = client.submit(run_points, [_shipped(p.task, client, shared) for p in batch],
                               key=f'rths-points-{batch[0].key}', pure=False)
        by_future[future] = batch
        return future

    with _bar(len(points), progress) as bar:
        running = as_completed([submit() for _ in range(min(window, len(queue)))])
        try:
            for future in running:
                batch = by_future.pop(future)
                try:
                    results = future.result()
                except Exception as exc:     # the worker died (KilledWorker) or vanished
                    outcome.lost += len(batch)
                    log.warning('%d points from point %d (%s) lost: %s: %s', len(batch),
                                batch[0].index, batch[0].key, type(exc).__name__, exc)
                    bar.set_postfix(done=outcome.run, failed=outcome.failed,
                                    lost=outcome.lost, refresh=False)
                    bar.update(len(batch))
                else:
                    for point, result in zip(batch, results):
                        _record(point, result, store, outcome, bar)
                if queue:
                    running.add(submit())
        finally:
            for future in list(by_future):
                future.cancel()


def cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:           # not on Linux
        return os.cpu_count() or 1


def local_cluster(workers: int | None):
    """A LocalCluster of `workers` processes (default: one per core), one thread each."""
    import dask
    from distributed import LocalCluster
    n = workers or cores()
    try:
        import bokeh  # noqa: F401   the dashboard needs it
        dashboard = ':0'
    except ImportError:
        dashboard = None
    # no statistical profiler in the workers: sampling every 10 ms, it slowed the points of
    # a study by ~10 % (its profile page on the dashboard stays empty)
    with dask.config.set({'distributed.worker.profile.enabled': False}):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            dashboard_address=dashboard, silence_logs=logging.ERROR)


def table(study: Study, points: list[Point], store: ResultStore):
    """The tidy table of every stored point, in the plan's order (pyarrow.Table): the
    point's index, its parameters (their units in the column names), its key, its figures
    and its error ('' when it ran through)."""
    import pyarrow as pa
    keys = study.keys
    rows = []
    for point in points:
        stored = store.get(point.key)
        if stored is None:
            continue
        row = {'point [-]': point.index}
        row.update({column(k): point.params.get(k) for k in keys})
        row.update(stored)
        rows.append(row)
    names = ['point [-]', *(column(k) for k in keys), 'key', *METRICS, *TIMING, 'error']
    columns = {name: [row.get(name) for row in rows] for name in names}
    meta = {'rths_study': json.dumps({'study': str(study.path), 'design': study.design,
                                      'analysis': study.analysis, 'points': len(points),
                                      'timing_columns': list(TIMING)})}
    return pa.table(columns).replace_schema_metadata(meta)


def write_table(study: Study, points: list[Point], store: ResultStore) -> Path:
    import pyarrow.parquet as pq
    path = store.directory / TABLE
    partial = path.with_suffix('.part')
    pq.write_table(table(study, points, store), partial)
    os.replace(partial, path)
    return path


def execute(study: Study, points: list[Point], out: str | Path, *, client=None,
            serial: bool = False, rerun: bool = False, retry_failed: bool = False,
            progress: bool = False,
            on_start: Callable[[int, int], None] | None = None) -> Outcome:
    """Run the points not yet stored in `out` (on `client`, or serially) and write the
    table; `on_start(to_run, stored)` is told how many before the first runs."""
    start = time.perf_counter()
    store = ResultStore(out)
    store.directory.mkdir(parents=True, exist_ok=True)
    (store.directory / MARKER).write_text(study.path.read_text())
    outcome = Outcome()
    pending = todo(points, store, rerun, retry_failed, outcome)
    if on_start is not None:
        on_start(len(pending), outcome.skipped)
    try:
        if serial:
            run_serial(pending, store, outcome, progress)
        elif pending:
            run_dask(pending, store, outcome, client, progress)
    finally:
        write_table(study, points, store)
        outcome.wall_time = time.perf_counter() - start
    return outcome
