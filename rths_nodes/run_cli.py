"""`rths run`: the virtual RTHS in one process (the engine), recorded and summarised.

Same configuration, seed and output as the six-process launcher (scripts/rths_launch.sh)
and the same message bytes; faster, and no DDS.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from .engine import Engine
from .launch_prep import add_run_arguments, checked_run_config
from .summary import summarize


def add_arguments(parser) -> None:
    add_run_arguments(parser)
    parser.set_defaults(out=None)
    for action in parser._actions:
        if action.dest == 'out':
            action.required = False
            action.help = 'MCAP file to write (default: runs/engine_<date>_<time>.mcap)'


def run(args) -> int:
    if args.out is None:
        args.out = time.strftime('runs/engine_%Y%m%d_%H%M%S.mcap')
    config = checked_run_config(args, 'rths run')
    if config is None:
        return 2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    total = config.schedule().steps_for(config.node('clock')['duration'])

    def progress(step, _total):
        print(f'\r  step {step}/{total} ({100 * step / total:.0f} %)', end='', file=sys.stderr,
              flush=True)

    with tempfile.TemporaryDirectory(prefix='rths_moordyn_') as workdir:
        try:
            result = Engine(config, out, workdir).run(progress if sys.stderr.isatty() else None)
        except KeyboardInterrupt:
            print(f'\nrths run: interrupted; {out} holds the steps run so far', file=sys.stderr)
            print(summarize(out, config.froude()).text())
            return 130
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(summarize(out, config.froude(), result.wall_time).text())
    return 0 if result.end_reason == 'completed' else (3 if 'safe_stop' in result.end_reason
                                                        else 1)
