#!/usr/bin/env python3
"""The scale proof of `rths study`: one 64-point study (Hs x Tp x 4 wave seeds, 10 s of lab
time per point) run serially in this process, then on a Dask LocalCluster (one worker
process per core, one thread each), with the same points and the same tables.

    .venv/bin/python scripts/bench_study.py [--duration 10] [--workers N] [--out runs/bench_study]

Prints both wall times and their ratio (with and without the cluster's start-up), the cost
of one point (the engine's run against the point's set-up and figures), and checks that
both tables hold the same figures (runs are deterministic).  Each table is written under
--out (serial/ and cluster/).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import yaml  # noqa: E402

from rths_nodes.study import plan, runner  # noqa: E402
from rths_nodes.study.point import METRICS  # noqa: E402

GRID = {'sea.hs': [0.5, 1.0, 1.5, 2.0], 'sea.tp': [6.0, 8.0, 10.0, 12.0]}   # full scale
SEEDS = [1, 2, 3, 4]


def _mean(values) -> float:
    return sum(values) / len(values)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='lab time per point [s]')
    parser.add_argument('--workers', type=int, default=runner.cores(),
                        help='LocalCluster worker processes (default: one per core)')
    parser.add_argument('--out', default='runs/bench_study', help='folder for both tables')
    args = parser.parse_args(argv)
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    study_file = out / 'bench.yaml'
    study_file.write_text(yaml.safe_dump({'fixed': {'clock.duration': args.duration},
                                          'grid': GRID, 'seeds': SEEDS}, sort_keys=False))
    study = plan.load_study(study_file)
    points = plan.prepare(study)
    print(f'{len(points)} points of {args.duration:g} s lab time, {runner.cores()} cores, '
          f'load average {os.getloadavg()[0]:.1f} before')

    serial = runner.execute(study, points, out / 'serial', serial=True)
    print(f'serial, one process:      {serial.wall_time:7.1f} s wall', flush=True)

    from distributed import Client
    tic = time.perf_counter()
    cluster = runner.local_cluster(args.workers)
    client = Client(cluster)
    startup = time.perf_counter() - tic
    try:
        parallel = runner.execute(study, points, out / 'cluster', client=client)
    finally:
        client.close()
        cluster.close()
    print(f'LocalCluster, {args.workers} workers: {parallel.wall_time:7.1f} s wall '
          f'(+ {startup:.1f} s to start the cluster)')
    print(f'ratio serial / cluster:   {serial.wall_time / parallel.wall_time:7.2f} x '
          f'({serial.wall_time / (parallel.wall_time + startup):.2f} x with the start-up)')

    tables = {name: runner.table(study, points, runner.ResultStore(out / name)).to_pylist()
              for name in ('serial', 'cluster')}
    same = all(a[m] == b[m] for a, b in zip(tables['serial'], tables['cluster'])
               for m in METRICS)
    failed = sum(bool(r['error']) for r in tables['serial'])
    rows = tables['serial']
    point_wall = _mean([r['point_wall [s]'] for r in rows])
    engine = _mean([r['engine_wall [s]'] for r in rows])
    steps = rows[0]['steps [-]']
    print(f'one point (serial, mean): {point_wall:.3f} s = engine {engine:.3f} s '
          f'({1e6 * engine / steps:.1f} us per step, '
          f'{args.duration / engine:.0f}x real time) + set-up and figures '
          f'{point_wall - engine:.3f} s')
    busy = [r['point_wall [s]'] for r in tables['cluster']]
    print(f'per point on the cluster: {parallel.wall_time / len(points):.3f} s of wall time '
          f'({args.workers} at once); each took {_mean(busy):.3f} s on its worker '
          f'({_mean(busy) / point_wall:.2f}x the serial point: cores shared), workers busy '
          f'{100 * sum(busy) / (args.workers * parallel.wall_time):.0f} % of the wall time')
    print(f'load average {os.getloadavg()[0]:.1f} after (1 min; this machine has '
          f'{runner.cores()} cores)')
    print(f'tables identical: {same}; failed points: {failed}')
    return 0 if same and not failed else 1


if __name__ == '__main__':
    sys.exit(main())
