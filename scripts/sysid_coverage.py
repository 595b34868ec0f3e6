#!/usr/bin/env python3
"""Do `rths sysid fit`'s standard errors hold, on its own bench and on a plant it did not write?

For each seed the same moved parameters (Table 1, each of I, b, τ_c, k_cable, k_motor moved by
up to ±15 %, truth_plant.moved_parameters) drive two generators, each with its own excitation:

  own          rths_nodes.sysid.bench: the fit's own kernel (motor_model.simulate, 10
               substeps), a 0.2–1.25 Hz multisine of 5 s period repeated 3 times at 1 kHz,
               the carriage driven at 0.5 Hz, 20 mm, measured exactly, 0.5 N load cell,
               2^20-count encoder;
  independent  rths_nodes.validation.truth_plant: own RK4 with located stick/slip events,
               set-valued friction, 0.2–1.2 Hz multisine of 5 s period repeated 3 times
               after a settled pretension, carriage 0.2/0.4/0.6 Hz 20 mm measured with
               2 µm noise, same load cell and encoder.

Each recording is fitted from the Table-1 prior (config/actuator.yaml) as `rths sysid fit
REC.csv --grid-points 3` fits it (the CLI's defaults but a 3-point grid, as the tests use).
Printed per generator and parameter: RMS and largest |error| / SE (≈ 1 and ≲ 2.5 when the
SEs hold), the share of estimates within 2 SE (≈ 95 %), the largest relative error, the
share the report trusts (model form adequate, 2 SE within 5 %, not hostage to a held
parameter) and the largest relative error among those, then the verdicts with residual ÷
floor and plant substeps.
`--seeds 40 --jobs 2 --generator both` (80 fits) took 99 s on a 2-core host at commit
a07f9a9, 288 s at 24fc9c5 (before the fits held BLAS to one thread).

    python scripts/sysid_coverage.py --seeds 8 --jobs 2 [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes.motor_model import MotorCableParams  # noqa: E402
from rths_nodes.sysid.greybox import DEFAULT_FREE  # noqa: E402

GENERATORS = ('own', 'independent')
NOISE = 0.5            # load-cell noise of both benches [N]


def recording(generator: str, seed: int, law: str = 'set_valued'):
    """(recording, true parameters) of one generator at one seed; `law` is the independent
    plant's friction law (truth_plant.LAWS)."""
    from rths_nodes.validation import truth_plant as tp
    truth = tp.moved_parameters(seed)
    if generator == 'independent':
        plant = tp.Plant(truth, {}, law)
        rec = tp.generate(f'independent_{seed}', plant, tp.BenchRun(seed=seed, moving=True,
                                                                     periods=3))
        return rec, truth
    from rths_nodes.sysid.bench import moved_multisine_recording
    params, rec = moved_multisine_recording(seed, NOISE)
    return rec, {n: getattr(params, n) for n in truth}


def fit_one(job):
    """Fit one recording as `rths sysid fit REC.csv --grid-points 3` does; errors in SE."""
    from dataclasses import replace
    from rths_nodes.sysid.adequacy import assess_form
    from rths_nodes.sysid.greybox import FitOptions, fit_greybox
    generator, seed, law = job
    rec, truth = recording(generator, seed, law)
    options = FitOptions(grid_points=3, progress=False)
    result = fit_greybox([rec], MotorCableParams(), options)
    form = assess_form(result, [rec], replace(options, substeps=result.substeps))
    row = {'generator': generator, 'seed': seed, 'substeps': result.substeps,
           'converged': result.converged, 'rounds': len(result.rounds), 'failed': form['failed'],
           'verdict': form['verdict'], 'ratio': form['tests']['residual_to_floor']['ratio'],
           'parameters': {}}
    for name in result.free:
        value, se = getattr(result.params, name), result.se_corrected[name]
        row['parameters'][name] = {'value': value, 'se': se, 'truth': truth[name],
                                   'z': (value - truth[name]) / se,
                                   'relative_error': value / truth[name] - 1.0,
                                   'trusted': form['trust'][name].startswith('trusted')}
    return row


def table(rows) -> str:
    out = [f'{"generator":12s} {"parameter":17s} {"RMS z":>6s} {"max|z|":>7s} {"≤2SE":>5s} '
           f'{"max|rel|":>9s} {"trusted":>8s} {"max|rel| trusted":>17s}']
    for g in GENERATORS:
        mine = [r for r in rows if r['generator'] == g]
        if not mine:
            continue
        for name in DEFAULT_FREE:
            got = [r['parameters'][name] for r in mine if name in r['parameters']]
            if not got:
                out.append(f'{g:12s} {name:17s} held (not identifiable) in every fit')
                continue
            z = np.array([p['z'] for p in got])
            rel = np.array([p['relative_error'] for p in got])
            trusted = np.array([p['trusted'] for p in got])
            rel_t = f'{np.max(np.abs(rel[trusted])) * 100:16.2f}%' if trusted.any() else \
                f'{"none trusted":>17s}'
            out.append(f'{g:12s} {name:17s} {np.sqrt(np.mean(z ** 2)):6.2f} '
                       f'{np.max(np.abs(z)):7.2f} {np.mean(np.abs(z) <= 2) * 100:4.0f}% '
                       f'{np.max(np.abs(rel)) * 100:8.2f}% {trusted.mean() * 100:7.0f}% {rel_t}')
        verdicts = ', '.join(f'{r["seed"]}:{r["verdict"]} ({r["ratio"]:.2f}× floor, '
                             f'{r["substeps"]} substeps)' for r in mine)
        out.append(f'{g:12s} verdicts {verdicts}')
    return '\n'.join(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=8, help='seeds 1…N per generator')
    parser.add_argument('--jobs', type=int, default=2, help='fits in parallel (processes)')
    parser.add_argument('--generator', choices=GENERATORS + ('both',), default='both')
    parser.add_argument('--law', default='set_valued',
                        help='friction law of the independent plant: set_valued (Eq. 3\'s), '
                             'tanh, dahl or lugre (the fit then has the wrong form)')
    parser.add_argument('--json', help='write every fit here')
    args = parser.parse_args(argv)
    gens = GENERATORS if args.generator == 'both' else (args.generator,)
    jobs = [(g, s, args.law) for s in range(1, args.seeds + 1) for g in gens]
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(fit_one, jobs):
            rows.append(row)
            print(f'{row["generator"]} seed {row["seed"]}: ' + ', '.join(
                f'{n} {p["z"]:+.2f} SE' for n, p in row['parameters'].items()), flush=True)
    print(table(rows))
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
