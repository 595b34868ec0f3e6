#!/usr/bin/env python3
"""Speed benchmark (not a test): one diagnosis of a 3 × 3-period multisine recording at 1 kHz.

Three phase realisations (each a 3 s ramp-in and three 5 s periods, 18 s at 1 kHz) of the
concealed-effect bench with hidden cable damping; two are estimation data, the third is held
out.  Prints the wall time of `diagnose` (numba compilation excluded: warmed up first).
`--generator independent`: the same three realisations from the independent truth plant
(rths_nodes/validation/truth_plant.py: parameters moved ±15 %, quantising encoder, settled
pretension, so three 5 s periods without the ramp).

Session 26 (2-core host, noisy: within one hour the code before fit's memo ran 56.9, 85.7
and 99.4 s, and e00b98a 66.4, 166.3 and 79.1 s, with nothing else running): 4a39eec 57.8 s,
10 980 model predictions of 198 M samples (5.3 ms each), findings ['cable_damping'];
e00b98a 11 290 predictions; before the memo 12 088.  The predictions count the work
whatever the host's speed.
Session 15 (idle 2-core machine, with the screens from both GIVEN_MOVES): 43.7 s,
findings ['cable_damping']; `--generator independent`: 22.9 s, the same (48.6 s and 21.0 s
at 2e6f9c8 in the same session).
Commit 13395e1 (session 11): 33.9 s, verdict missing_physics,
findings ['cable_damping']; `--generator independent`: 35.8 s, the same findings (commit
24fc9c5, before BLAS was held to one thread and the Jacobian columns ran in threads: 49.4 s).
Earlier (commit 6ae98cf, session 6): 34.4 s wall, verdict
missing_physics, findings ['cable_damping'] (target < 60 s); `--generator independent`: 33.0 s,
verdict missing_physics, findings ['cable_damping'].  (Commit 6383840: 42.3 s and 37.8 s;
since then the calibration restarts and the second screen from the model file's values added
work, and the actuator kernel became 2.2-2.4x faster; b45f982, before parameters were
re-estimated first and the floor tested: 10.6 s.)
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes.diagnosis.concealed import Case, MAGNITUDES, write_case  # noqa: E402
from rths_nodes.diagnosis.families import load_model  # noqa: E402
from rths_nodes.diagnosis.selection import diagnose  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--mechanism', default='cable_damping')
    parser.add_argument('--moving', action='store_true', help='moving carriage')
    parser.add_argument('--generator', choices=('concealed', 'independent'),
                        default='concealed')
    args = parser.parse_args(argv)
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
    family = load_model(os.path.join(root, 'config', 'actuator.yaml'))
    hidden = {args.mechanism: MAGNITUDES[args.mechanism][1]} if args.mechanism != 'none' else {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.generator == 'concealed':
            paths = [write_case(Case(f'realisation{i}', hidden, args.moving, 10 + i), tmp)
                     for i in range(3)]
        else:
            from rths_nodes.validation import truth_plant as tp
            plant = tp.case_plant(hidden, 10)          # one plant, three phase realisations
            paths = [tp.write(f'realisation{i}', plant, tp.BenchRun(10 + i, args.moving), tmp)
                     for i in range(3)]
        data = [family.load(p) for p in paths]
        family.predict(data[0], family.nominal, {})          # warm up numba
        predict, predictions = family.predict, []

        def counted(*a):
            predictions.append(len(a[0]))
            return predict(*a)
        family.predict = counted
        t0 = time.perf_counter()
        result = diagnose(family, data[:2], data[2:])
        elapsed = time.perf_counter() - t0
    r = result['report']
    print(f'samples: {sum(len(d) for d in data)} at 1 kHz; verdict {r["verdict"]}; findings '
          f'{[f["mechanism"] for f in r["findings"]]}')
    print(f'diagnosis wall time: {elapsed:.1f} s (target < 60 s on 2 cores)')
    # the work done, whatever the host's speed: model predictions and the samples they span
    print(f'model predictions: {len(predictions)} of {sum(predictions) / 1e6:.1f} M samples '
          f'({elapsed / len(predictions) * 1e3:.1f} ms each)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
