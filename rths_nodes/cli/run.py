"""`rths run`: the virtual RTHS in one process (the engine), recorded and summarised.

Same configuration, seed and output as the six-process launcher (scripts/rths_launch.sh)
and the same message bytes; faster, and no DDS.
"""
from __future__ import annotations

import signal
import sys
import tempfile
import time
from pathlib import Path

from ..engine import Engine
from .launch import add_run_arguments, checked_run_config
from ..summary import summarize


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

    stopped: list[str] = []      # Ctrl-C or SIGTERM: finish the step, close the recording

    def on_signal(signum, frame):
        stopped.append(signal.Signals(signum).name)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with tempfile.TemporaryDirectory(prefix='rths_moordyn_') as workdir:
            result = Engine(config, out, workdir).run(
                progress if sys.stderr.isatty() else None,
                lambda: stopped[0] if stopped else None)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(summarize(out, config.froude(), result.wall_time).text())
    if stopped:
        return 130
    return 0 if result.end_reason == 'completed' else (3 if 'safe_stop' in result.end_reason
                                                        else 1)
