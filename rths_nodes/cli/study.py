"""`rths study STUDY.yaml --out DIR`: a parametric study, one engine run per point, on Dask.

    rths study config/studies/sea_states.yaml --out runs/sea_states            # all cores
    rths study STUDY.yaml --out DIR --scheduler tcp://10.0.0.5:8786            # a cluster
    rths study STUDY.yaml --out DIR --workers 0                                # no Dask

The study file (rths_nodes.study.plan) is checked before anything runs or is written: a key
that is unknown, a value of the wrong type or out of range, a bad range, a plots entry that
names something the table lacks, an --out that is a file or a non-empty folder that holds
no study (unless --force) is refused in one line naming it, exit status 2, nothing created.
A folder that holds a study resumes it: the points already stored are not run again.

Exit status: 0 when every point ran through; 1 when some failed (their rows hold the error;
the study went on); 2 for a refused study file or option, or a cluster that cannot be
reached; 130 when interrupted by Ctrl-C or SIGTERM (what was done is kept: run the same
command to go on).
"""
from __future__ import annotations

import logging
import signal
import sys
from pathlib import Path

from ..command_paths import OutputPathError, check_output_folder, input_file

PROG = 'rths study'


def add_arguments(parser) -> None:
    parser.add_argument('study', metavar='STUDY.yaml',
                        help='the study file: keys, values and plots (see docs/studies.md)')
    parser.add_argument('--out', metavar='DIR', required=True,
                        help='folder for the table (results.parquet), the per-point rows, '
                        'the figures and report.html; a folder that holds a study resumes it')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='the Dask scheduler of an existing cluster (tcp://host:8786); '
                        'default: a LocalCluster on this machine')
    parser.add_argument('--workers', type=int, metavar='N',
                        help='worker processes of the LocalCluster, one thread each (default: '
                        'one per core); 0 runs every point in this process, without Dask')
    parser.add_argument('--keep-recordings', action='store_true',
                        help='also write each point run now as DIR/recordings/INDEX_KEY.mcap '
                        '(default: no recordings; figures come from the engine directly)')
    parser.add_argument('--retry-failed', action='store_true',
                        help='run again the stored points that failed (default: keep them)')
    parser.add_argument('--force', action='store_true',
                        help='run every point again, even those stored, and write into a '
                        'non-empty folder that holds no study (default: refuse; resume)')
    parser.add_argument('--timeout', type=float, default=30.0, metavar='S',
                        help='wall time to wait for the --scheduler to answer [s]')


def _fail(message: str) -> int:
    print(f'{PROG}: {message}', file=sys.stderr)
    return 2


def _check_out(out: Path, force: bool) -> None:
    from ..study.runner import MARKER
    resumable = (out / MARKER).is_file()
    check_output_folder(out, force or resumable, '--out')


def _connect(args):
    """(client, cluster or None); ValueError when the scheduler cannot be reached."""
    from distributed import Client
    from ..study.runner import local_cluster
    if args.scheduler:
        try:
            return Client(args.scheduler, timeout=f'{args.timeout}s'), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f'--scheduler {args.scheduler}: cannot connect '
                             f'({type(exc).__name__}: {" ".join(str(exc).split())})') from None
    cluster = local_cluster(args.workers)
    return Client(cluster), cluster


def summary_text(study, table, outcome) -> str:
    """What the study holds and what this invocation did, as printed and on report.html."""
    data = table.column('error').to_pylist()
    failed = sum(bool(e) for e in data)
    lines = [f'{len(study.assignments)} points ({study.design}, keys: {", ".join(study.keys)}); '
             f'{len(data)} in the table, {failed} failed',
             f'this run: {outcome.run} run on {outcome.workers} worker(s), {outcome.skipped} '
             f'already stored, {outcome.lost} lost to dead workers, '
             f'{outcome.wall_time:.1f} s wall']
    costs = [c for c in table.column('point_wall [s]').to_pylist() if c == c and c]
    if costs:
        lines.append(f'cost per point: {sum(costs) / len(costs):.2f} s of one worker (mean)')
    errors = [e for e in data if e]
    if errors:
        lines.append(f'first error: {errors[0]}')
    return '\n'.join(lines)


def run(args) -> int:
    from ..study.plan import StudyError, load_study, prepare
    from ..study import plots, runner
    if args.workers is not None and args.workers < 0:
        return _fail(f'--workers {args.workers}: must be >= 0')
    if args.workers is not None and args.scheduler:
        return _fail('--workers sizes the local cluster; the cluster at --scheduler has its '
                     'own workers (give one of them)')
    if args.timeout <= 0:
        return _fail(f'--timeout {args.timeout}: must be > 0 s')
    out = Path(args.out)
    try:
        study = load_study(input_file(args.study, 'STUDY.yaml'))
        _check_out(out, args.force)
        points = prepare(study, record=args.keep_recordings)
    except (StudyError, OutputPathError, FileNotFoundError) as exc:
        return _fail(str(exc))
    logging.basicConfig(level=logging.WARNING, format=f'{PROG}: %(message)s')
    import distributed  # noqa: F401  (its loggers exist from here on)
    for name in list(logging.root.manager.loggerDict):   # Dask's own chatter, not ours
        if name.split('.')[0] in ('distributed', 'bokeh', 'tornado'):
            logging.getLogger(name).setLevel(logging.ERROR)
    client = cluster = None
    serial = args.workers == 0
    if not serial:
        try:
            client, cluster = _connect(args)
        except ValueError as exc:
            return _fail(str(exc))
    tty = sys.stderr.isatty()

    def starting(to_run, stored):
        n = 0 if serial else len(client.nthreads())
        where = 'in this process' if serial else \
            f'on {n} worker{"s" * (n != 1)} at {client.scheduler.address}' + \
            (f' (dashboard {client.dashboard_link})' if cluster is None or
             cluster.dashboard_link else '')
        print(f'{PROG}: {to_run} points to run {where}, {stored} already done', file=sys.stderr)

    def terminated(signum, frame):     # a batch system's SIGTERM: as Ctrl-C
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        outcome = runner.execute(study, points, out, client=client, serial=serial,
                                 rerun=args.force, retry_failed=args.retry_failed,
                                 progress=tty, on_start=starting)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; the points done are kept in {out}: run the same command '
              'to go on', file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    table = runner.table(study, points, runner.ResultStore(out))
    text = summary_text(study, table, outcome)
    written = plots.write(study, table, out, text)
    print(text)
    figures = len(written) - 1
    print(f'wrote {out / runner.TABLE} ({table.num_rows} rows x {table.num_columns} columns), '
          f'{figures} figure{"s" * (figures != 1)} in {out / "plots"} and '
          f'{out / "report.html"}')
    failed = sum(bool(e) for e in table.column('error').to_pylist())
    return 1 if failed or outcome.lost else 0
