#!/usr/bin/env python3
"""Concealed-effects sweep: run `diagnose` blind on truth-plant recordings and print the table.

FULL SWEEP (default): every library mechanism the actuator bench can reveal, on each carriage
(fixed, moving) that can show it: near the detection limit (magnitude from
`concealed.near_limit`: expected ΔBIC = NEAR_LIMIT_DBIC) with seeds 0–2, and well above it
with seed 0 (there detection does not hinge on the noise realisation; the parameter errors of
those fits are printed); two-effect combinations; 5 null cases per carriage.  95 recordings of
18 s at 1 kHz; about 8 min with --jobs 2 on a shared 2-core machine.
`--quick` runs the reduced set the test suite uses (strong magnitudes, one seed).

The tool sees only the CSV and config/actuator.yaml.  Columns: detection rate (the hidden
mechanism is a finding), confusable rate (named only as confusable_with a finding), wrong
findings, and held-out RMSE of f_out after modelling over the noise floor.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes.diagnosis.concealed import Case, MAGNITUDES, cases, write_case  # noqa: E402

PAIRS = [('cable_damping', 'slack'), ('coulomb_friction', 'quadratic_friction'),
         ('time_delay', 'offset')]


def run_case(args) -> dict:
    case, directory = args
    from rths_nodes.diagnosis.families import load_model
    from rths_nodes.diagnosis.selection import diagnose
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
    family = load_model(os.path.join(root, 'config', 'actuator.yaml'))
    path = write_case(case, directory)
    r = diagnose(family, [family.load(path)])['report']
    found = [f['mechanism'] for f in r['findings']]
    confusable = {c['mechanism'] for f in r['findings'] for c in f['confusable_with']}
    return {'case': case.name, 'hidden': sorted(case.hidden), 'truth': case.hidden, 'found': found,
            'confusable': sorted(confusable), 'verdict': r['verdict'],
            'rmse_over_floor': r['final']['validation_rmse']['f_out'] / r['noise_floor_primary'],
            'parameters': {f['mechanism']: {k: v['value'] for k, v in f['parameters'].items()}
                           for f in r['findings']}}


def quick_cases() -> list[Case]:
    out = []
    for mech, (_, strong, where) in MAGNITUDES.items():
        carriage = 'moving' if 'fixed' not in where else 'fixed'
        out.append(Case(f'{mech}-strong-{carriage}-s0', {mech: strong}, carriage == 'moving', 0))
    for carriage in ('fixed', 'moving'):
        for seed in (100, 101):
            out.append(Case(f'null-{carriage}-s{seed}', {}, carriage == 'moving', seed))
    out.append(Case('cable_damping+slack-moving', {'cable_damping': MAGNITUDES['cable_damping'][1],
                                                   'slack': MAGNITUDES['slack'][1]}, True, 7))
    # forward selection first takes viscous friction for this pair; pruning must remove it
    out.append(Case('coulomb_friction+quadratic_friction-moving',
                    {'coulomb_friction': MAGNITUDES['coulomb_friction'][1],
                     'quadratic_friction': MAGNITUDES['quadratic_friction'][1]}, True, 7))
    return out


def table(results: list[dict]) -> str:
    groups: dict[str, list[dict]] = {}
    for res in results:
        name = res['case']
        key = 'null' if not res['hidden'] else '-'.join(name.split('-')[:3]) \
            if '+' not in name else name
        groups.setdefault(key, []).append(res)
    lines = [f'{"case":44s} {"n":>3s} {"detected":>9s} {"confusable":>10s} {"wrong":>6s} '
             f'{"RMSE/floor":>10s}']
    for key, rs in groups.items():
        n = len(rs)
        if key == 'null':
            fa = sum(r['verdict'] != 'adequate' for r in rs)
            lines.append(f'{"null (false alarms)":44s} {n:3d} {"":>9s} {"":>10s} {fa:6d} '
                         f'{np.mean([r["rmse_over_floor"] for r in rs]):10.3f}')
            continue
        det = np.mean([all(h in r['found'] for h in r['hidden']) for r in rs])
        conf = np.mean([all(h in r['found'] or h in r['confusable'] for h in r['hidden'])
                        for r in rs])
        wrong = sum(len(set(r['found']) - set(r['hidden'])) for r in rs)
        lines.append(f'{key:44s} {n:3d} {det:9.2f} {conf:10.2f} {wrong:6d} '
                     f'{np.mean([r["rmse_over_floor"] for r in rs]):10.3f}')
    return '\n'.join(lines)


def summary(results: list[dict]) -> str:
    """Detection rate per mechanism and level (carriages pooled), false alarms on the nulls,
    and held-out RMSE after modelling over the noise floor."""
    lines = [f'{"mechanism":22s} {"near: detected":>15s} {"strong: detected":>17s} '
             f'{"RMSE/floor (detected)":>22s}']
    single = [r for r in results if len(r['hidden']) == 1]
    for mech in dict.fromkeys(r['hidden'][0] for r in single):
        cols = []
        for level in ('near', 'strong'):
            rs = [r for r in single if r['hidden'] == [mech] and f'-{level}-' in r['case']]
            k = sum(mech in r['found'] for r in rs)
            cols.append(f'{k}/{len(rs)} = {k / len(rs):.2f}' if rs else '-')
        det = [r['rmse_over_floor'] for r in single if r['hidden'] == [mech] and
               mech in r['found']]
        rm = f'{np.mean(det):.3f} (max {np.max(det):.3f})' if det else '-'
        lines.append(f'{mech:22s} {cols[0]:>15s} {cols[1]:>17s} {rm:>22s}')
    nulls = [r for r in results if not r['hidden']]
    fa = sum(r['verdict'] != 'adequate' for r in nulls)
    lines.append(f'false alarms on nulls: {fa}/{len(nulls)}; null RMSE/floor '
                 f'{np.mean([r["rmse_over_floor"] for r in nulls]):.3f}')
    multi = [r for r in results if len(r['hidden']) > 1]
    both = sum(all(h in r['found'] for h in r['hidden']) for r in multi)
    if multi:
        lines.append(f'two-effect cases with both effects found: {both}/{len(multi)}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='the reduced test-suite set')
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--only', nargs='*', help='mechanisms to include (full sweep)')
    args = parser.parse_args(argv)
    if args.quick:
        todo = quick_cases()
    else:
        from rths_nodes.diagnosis.families import load_model
        root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
        family = load_model(os.path.join(root, 'config', 'actuator.yaml'))
        todo = cases(family, mechanisms=args.only, pairs=PAIRS)
    with tempfile.TemporaryDirectory() as tmp:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(run_case, [(c, tmp) for c in todo]))
    for r in results:
        print(f'{r["case"]:44s} truth {r["truth"]} found {r["found"]} confusable '
              f'{r["confusable"]} {r["parameters"]}')
    print()
    print(table(results))
    print()
    print(summary(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
