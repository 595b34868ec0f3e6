#!/usr/bin/env python3
"""Seconds of every command that reads a recording, against the recording's size.

    .venv/bin/python scripts/bench_reading.py [--durations 6 60 600] [--extra RUN.mcap ...]

Makes engine recordings of 6, 60 and 600 s of lab time (3000, 30000, 300000 steps), cached
under runs/bench_reading/ (the 600 s one takes a few minutes to make once; a cached file
whose message definitions are out of date is made again), then times each reader command
as a user runs it, one process each, and prints one row per recording:

    inspect   rths inspect RUN.mcap
    csv       rths inspect RUN.mcap --export OUT.csv   (every data topic)
    parquet   rths inspect RUN.mcap --export OUT.parquet
    plots     rths inspect RUN.mcap --plots DIR        (five PNG figures)
    html      rths inspect RUN.mcap --html PAGE.html
    verify    rths replay --verify RUN.mcap            (re-executes the four node cores)
    summary   python -m rths_nodes.cli.summary RUN.mcap

Every figure is the wall time of the whole command [s], Python's start-up and imports
included; the `start` column is that share (`rths inspect --help`), and `read` is the one
pass over the file that all of them share (rths_nodes.recording.reader, every message's step
counted, the data topics' payloads kept), timed in this process.  Extra recordings given on
`--extra` (e.g. a graph run, runs/r60g.mcap) get a row each.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rths_nodes import topics as t  # noqa: E402
from rths_nodes.recording.reader import RecordingError, read_recording  # noqa: E402

CACHE = ROOT / 'runs' / 'bench_reading'
COMMANDS = {
    'inspect': lambda run, out: ['rths_nodes.cli', 'inspect', run],
    'csv': lambda run, out: ['rths_nodes.cli', 'inspect', run, '--export', f'{out}/x.csv'],
    'parquet': lambda run, out: ['rths_nodes.cli', 'inspect', run, '--export',
                                 f'{out}/x.parquet'],
    'plots': lambda run, out: ['rths_nodes.cli', 'inspect', run, '--plots', f'{out}/png'],
    'html': lambda run, out: ['rths_nodes.cli', 'inspect', run, '--html', f'{out}/p.html'],
    'verify': lambda run, out: ['rths_nodes.cli', 'replay', '--verify', run],
    'summary': lambda run, out: ['rths_nodes.cli.summary', run],
}


def up_to_date(path: Path) -> bool:
    """A cached recording whose every data topic the installed messages can decode and
    whose recorded configuration this version accepts (so `replay --verify` can run)."""
    from rths_nodes.config import ConfigError
    from rths_nodes.replay.recording import Recording
    from rths_nodes.replay.verify import recorded_config
    try:
        rec = Recording(path)
        for topic in t.DATA_TOPICS:
            rec.message_type(topic)
        recorded_config(rec)
    except (RecordingError, ConfigError, OSError):
        return False
    return not read_recording(path, topics=(), warn=False).cut


def recording(duration: float) -> Path:
    """runs/bench_reading/engine_<duration>s.mcap, made with the engine if absent or stale."""
    from rths_nodes.config import load_config
    from rths_nodes.engine import Engine
    path = CACHE / f'engine_{duration:g}s.mcap'
    if path.is_file() and up_to_date(path):
        return path
    print(f'making {path} ({duration:g} s of lab time) ...', file=sys.stderr, flush=True)
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='rths_bench_reading_') as workdir:
        Engine(load_config(overrides={'clock': {'duration': duration}}), path, workdir).run()
    return path


def seconds(args: list[str]) -> float:
    """Wall time [s] of `python -m ARGS`; a command that fails is reported, not timed."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, '-m', *args], cwd=ROOT, capture_output=True,
                          text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        print(f'  {" ".join(args)} exited {done.returncode}: '
              f'{(done.stderr.strip().splitlines() or [""])[-1]}', file=sys.stderr)
        return float('nan')
    return wall


def read_seconds(path: Path) -> float:
    start = time.perf_counter()
    read_recording(path, t.DATA_TOPICS + (t.STEP, t.EVENT), warn=False)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--durations', type=float, nargs='+', default=[6.0, 60.0, 600.0],
                        metavar='S', help='lab time of each engine recording [s] '
                        '(default 6 60 600)')
    parser.add_argument('--extra', action='append', default=[], metavar='RUN.mcap',
                        help='one more recording to time, e.g. a graph run; repeatable')
    args = parser.parse_args(argv)
    for extra in args.extra:
        if not Path(extra).is_file():
            parser.error(f'{extra}: no such file')
    runs = [recording(d) for d in args.durations] + [Path(p).resolve() for p in args.extra]
    print(f'host load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (figures grow '
          'with it)')
    start = seconds(['rths_nodes.cli', 'inspect', '--help'])
    names = list(COMMANDS)
    print(f'{"recording":<28} {"steps":>7} {"MB":>7} {"start":>6} {"read":>6} '
          + ' '.join(f'{n:>8}' for n in names) + '   [s, wall]')
    for path in runs:
        contents = read_recording(path, topics=(), warn=False)
        steps = len(contents.topics[t.STEP]) if t.STEP in contents.topics else 0
        read = read_seconds(path)
        with tempfile.TemporaryDirectory(prefix='rths_bench_reading_') as out:
            timed = [seconds(COMMANDS[n](str(path), out)) for n in names]
        print(f'{path.name:<28} {steps:>7} {path.stat().st_size / 1e6:>7.1f} {start:>6.2f} '
              f'{read:>6.2f} ' + ' '.join(f'{s:>8.2f}' for s in timed), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
