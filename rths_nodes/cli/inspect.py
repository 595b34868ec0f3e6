"""`rths inspect`: what a recording holds, its figures, and its data as a table.

    rths inspect RUN.mcap [--json]
    rths inspect RUN.mcap --plots DIR | --html PAGE.html [--plot NAME ...]
    rths inspect RUN.mcap --export OUT.csv|OUT.parquet [--topics T ...]

Exit status: 0; 1 when steps are missing or repeated or the file is cut short (the summary is
still printed, of the file's readable prefix); 2 when the file is not a usable ROS 2
recording or an argument is wrong (checked before the file's messages are read; an existing
output file is kept unless --force).  The recording is only read, once.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ..recording.reader import reports_cut_files

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..replay.plots import PLOTS
    parser.add_argument('mcap', metavar='RUN.mcap', help='the recording (never modified)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--plots', metavar='DIR', help='write the figures as PNG files to DIR')
    parser.add_argument('--html', metavar='PAGE.html',
                        help='write the summary and every figure to one HTML page')
    parser.add_argument('--plot', action='append', choices=PLOTS, metavar='NAME',
                        help=f'only these figures ({", ".join(PLOTS)}); repeatable')
    parser.add_argument('--export', metavar='OUT',
                        help='write topics to OUT.csv or OUT.parquet, one row per step, units '
                        'in the column names')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='--export: these topics (default: every data topic)')
    parser.add_argument('--force', action='store_true',
                        help='overwrite existing --export, --html and --plots files')


@reports_cut_files
def run(args) -> int:
    from ..recording.reader import RecordingError
    from ..replay.recording import Recording

    logging.basicConfig(level=logging.INFO, format='%(message)s')
    try:
        rec = Recording(args.mcap)
        needed = _check_arguments(args, rec)          # before any message is read
        rec.load(needed)
        return _report(args, rec)
    except (RecordingError, ValueError) as exc:
        print(f'rths inspect: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'rths inspect: cannot write {exc.filename}: {exc.strerror}', file=sys.stderr)
        return 2


def _check_arguments(args, rec) -> list[str]:
    """Check every output path and topic name against the recording's head; return the
    topics the one read of the file must keep."""
    from .. import topics as t
    from ..replay.export import check_export, check_output
    from ..replay.plots import PLOT_TOPICS, PLOTS
    if args.topics and not args.export:
        raise ValueError('--topics selects what --export writes; give --export OUT too')
    needed = [t.EVENT]
    if args.export:
        needed += check_export(rec, args.export, args.topics, overwrite=args.force)[2]
    if args.plots:
        check_output(Path(args.plots), rec.path, directory=True)
        for name in args.plot or PLOTS:
            check_output(Path(args.plots) / f'{name}.png', rec.path, overwrite=args.force)
    if args.html:
        check_output(Path(args.html), rec.path, overwrite=args.force)
    if args.plots or args.html:
        needed += PLOT_TOPICS
    return [n for n in dict.fromkeys(needed) if n in rec.topic_types()]


def _report(args, rec) -> int:
    from ..replay.stats import inspect
    report = inspect(rec)
    print(report.to_json() if args.json else report.text())
    if args.plots or args.html:
        from ..replay.plots import PLOTS, figures, write_html, write_pngs
        figs = figures(rec, report, tuple(args.plot or PLOTS))
        if args.plots:
            for out in write_pngs(figs, args.plots, rec.path):
                print(f'wrote {out}')
        if args.html:
            print(f'wrote {write_html(figs, args.html, report, rec.path)}')
    if args.export:
        from ..replay.export import export
        columns = export(rec, args.export, args.topics)
        print(f'wrote {args.export}: {len(columns["step [-]"])} rows x '
              f'{len(columns)} columns')
    flawed = report.truncated or any(s.missing or s.repeated for s in report.topics)
    return 1 if flawed else 0
