#!/usr/bin/env python3
"""What the accuracy tools cost, side by side in one run: the reference solution against the
engine (the same lab time, both writing their MCAP), and `rths metrics` on the result.

    .venv/bin/python scripts/bench_accuracy.py [--duration 60] [--repeat 3]

Prints the best of --repeat wall times [s] of each and the ratio reference ÷ engine (issue #10
asks for the reference at least as fast as the engine, and metrics on a 60 s run under 5 s).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rths_nodes.config import load_config  # noqa: E402
from rths_nodes.engine import Engine  # noqa: E402
from rths_nodes.reference import ReferenceSolution  # noqa: E402
from rths_nodes.run_metrics import accuracy  # noqa: E402


def best_of(repeat: int, work) -> float:
    walls = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        walls.append(time.perf_counter() - start)
    return min(walls)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='lab time per run [s]')
    parser.add_argument('--repeat', type=int, default=3, help='runs of each; the best counts')
    args = parser.parse_args(argv)
    config = load_config(overrides={'clock': {'duration': args.duration}})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run, ref = tmp / 'run.mcap', tmp / 'ref.mcap'

        def engine():
            run.unlink(missing_ok=True)
            Engine(config, run, tmp / 'md_run').run()

        def reference():
            ref.unlink(missing_ok=True)
            ReferenceSolution(config, ref, 1, tmp / 'md_ref').run()

        engine(), reference()                     # compile and warm the caches first
        walls = {}
        for _ in range(args.repeat):              # interleaved, so both see the same load
            for name, work in (('engine', engine), ('reference', reference)):
                walls[name] = min(walls.get(name, float('inf')), best_of(1, work))
        walls['metrics'] = best_of(args.repeat, lambda: accuracy(run, ref))
    print(f'{args.duration:g} s of lab time, best of {args.repeat}:')
    print(f'  engine (writing its MCAP)      {walls["engine"]:6.2f} s   '
          f'{args.duration / walls["engine"]:5.1f}x real time')
    print(f'  reference (writing its MCAP)   {walls["reference"]:6.2f} s   '
          f'{args.duration / walls["reference"]:5.1f}x real time')
    print(f'  reference / engine             {walls["reference"] / walls["engine"]:6.2f}')
    print(f'  metrics, run against reference {walls["metrics"]:6.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
