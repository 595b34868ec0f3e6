"""`rths inspect`: what a recording holds, its figures, and its data as a table.

    rths inspect RUN.mcap [--json]
    rths inspect RUN.mcap --plots DIR | --html PAGE.html [--plot NAME ...]
    rths inspect RUN.mcap --export OUT.csv|OUT.parquet [--topics T ...]

Exit status: 0; 1 when steps are missing or repeated or the file is cut short (the summary is
still printed); 2 when the file is not a usable ROS 2 recording.  The recording is only read.
"""
from __future__ import annotations

import argparse
import logging
import sys
import warnings
from pathlib import Path

from .cli import warning_line

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .replay.plots import PLOTS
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


def run(args) -> int:
    from .recording.reader import RecordingError
    from .replay.stats import inspect

    logging.basicConfig(level=logging.INFO, format='%(message)s')
    saved, warnings.formatwarning = warnings.formatwarning, warning_line
    try:
        report = inspect(args.mcap)
        print(report.to_json() if args.json else report.text())
        if args.plots or args.html:
            from .replay.plots import PLOTS, figures, write_html, write_pngs
            figs = figures(args.mcap, report, tuple(args.plot or PLOTS))
            source = report.path
            if args.plots:
                for out in write_pngs(figs, args.plots, Path(source)):
                    print(f'wrote {out}')
            if args.html:
                print(f'wrote {write_html(figs, args.html, report, Path(source))}')
        if args.export:
            from .replay.export import export
            columns = export(args.mcap, args.export, args.topics)
            print(f'wrote {args.export}: {len(columns["step [-]"])} rows x '
                  f'{len(columns)} columns')
    except (RecordingError, ValueError) as exc:
        print(f'rths inspect: {exc}', file=sys.stderr)
        return 2
    finally:
        warnings.formatwarning = saved
    flawed = report.truncated or any(s.missing or s.repeated for s in report.topics)
    return 1 if flawed else 0
