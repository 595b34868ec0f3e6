#!/usr/bin/env python3
"""Concealed-effects sweep: run `diagnose` blind on truth-plant recordings of two generators.

The same case list runs on both generators, side by side:
  concealed    rths_nodes/diagnosis/concealed.py: the actuator family's own kernel with twice
               its substeps, Table-1 parameters, ideal sensors, the ramp-in recorded;
  independent  rths_nodes/validation/truth_plant.py: a plant written without the fitted
               kernels (own RK4 with located stick/slip events), Table-1 parameters moved by
               up to ±15 % (seeded), a 2^20-count encoder, the record starting after the
               pretension has settled.
Then rows only the independent generator can make: nulls with nominal parameters and the
concealed generator's θ sensor (2 µrad white noise, no quantisation: the generator itself
against the tool), and the friction laws of real benches
(tanh-regularised, Dahl, LuGre), whose library names are regularised_friction and
presliding_friction, and the experiments that separate a tie of the standard bench: slack
and a stiffness hardening (both named `slack` on a settled record), their strong
fixed-carriage cases with the 3 s ramp-in from zero tension recorded, and seed 1's strong
delay (taken for b on the standard bench, whose multisine ends at 1.2 Hz) with a multisine
to 15 Hz; counted on their own goal line.

FULL SWEEP (default): every library mechanism the actuator bench can reveal, on each carriage
that can show it, near its detection limit (`concealed.near_limit`, seeds 0–2) and well above
it (seed 0); two-effect combinations; 5 nulls per carriage.  About 20 s–60 s per recording on
a shared 2-core machine, twice the concealed-only sweep.
`--quick`: strong magnitudes, one seed, 2 nulls per carriage, two pairs (17 cases per
generator plus the independent-only rows).

The tool sees only the CSV and config/actuator.yaml.  Columns per generator: detection rate
(every hidden mechanism is a finding, or, for Coulomb and viscous friction, which add to the
nominal τ_c and b, a parameter change that recovers the plant's total within 5 %),
confusable rate (a finding or named in confusable_with), wrong findings, R/F = the largest
held-out residual after modelling over the floor the verdict tests it against, among the
outputs (f_out and θ), own = the same for the plant's own model (its parameters and hidden
mechanisms in the family; – for a friction law the family writes otherwise), and the verdicts
(a = adequate, m = missing_physics, u = unexplained, e = the diagnosis stopped with an error,
listed per recording).  Goals (issue 9): nulls 0 false alarms and `adequate`; strong effects
named 100 %; final residual/floor ≤ 1.1 on every output where the effect is in the library
(counted also as "or at the plant's own model's level": a fixed carriage's θ, whose
quantisation error holds one value for thousands of samples, is 0.76–1.35× its floor with
the plant's own model over seeds of one case); `unexplained` where it is not.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes.actuator_mechanisms import PARAMS  # noqa: E402
from rths_nodes.diagnosis import calibration  # noqa: E402
from rths_nodes.diagnosis.concealed import Case, MAGNITUDES, cases, write_case  # noqa: E402

PAIRS = [('cable_damping', 'slack'), ('coulomb_friction', 'quadratic_friction'),
         ('time_delay', 'offset')]
GENERATORS = ('concealed', 'independent')
SEPARATED_BY_RAMP = ('slack', 'stiffness_hardening')
# the library's name for each friction law of the independent plant (set-valued is nominal)
LAW_MECHANISM = {'tanh': 'regularised_friction', 'dahl': 'presliding_friction',
                 'lugre': 'presliding_friction'}
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')


@dataclass(frozen=True)
class Job:
    """One recording: the case, which generator makes it, and the independent plant's
    friction law, parameter move, sensors, whether its record starts at the ramp-in and the
    band of its multisine."""

    generator: str
    case: Case
    law: str = 'set_valued'
    move: float = 0.15
    ideal: bool = False
    encoder_noise: float = 0.0
    record_ramp: bool = False     # the record holds the ramp-in from zero tension
    top_line: float = 1.2         # [Hz] the multisine's highest line

    @property
    def separating(self) -> bool:
        """The recording is an experiment that separates a tie of the standard bench."""
        return self.record_ramp or self.top_line != Job.top_line

    @property
    def truth(self) -> list[str]:
        extra = [LAW_MECHANISM[self.law]] if self.law in LAW_MECHANISM else []
        return sorted(set(self.case.hidden) | set(extra))


def write_job(job: Job, directory: str) -> str:
    """Write the recording of `job` as bench CSV; returns the path."""
    if job.generator == 'concealed':
        return write_case(job.case, directory)
    from rths_nodes.validation import truth_plant as tp
    c = job.case
    run = tp.BenchRun(seed=c.seed, moving=c.moving, periods=c.periods,
                      encoder_noise=job.encoder_noise, record_ramp=job.record_ramp,
                      top_line=job.top_line)
    if job.ideal:
        run.encoder_counts = None            # load-cell noise stays: the floor
    plant = tp.case_plant(c.hidden, c.seed, job.law, job.move)
    return tp.write(f'{c.name}-independent', plant, run, directory)


def plant_parameters(job: Job, family) -> dict:
    """The Table-1 values the recording's plant ran with (before its hidden mechanisms)."""
    if job.generator == 'concealed':
        return dict(family.nominal)
    from rths_nodes.validation import truth_plant as tp
    return tp.moved_parameters(job.case.seed, job.move) if job.move > 0 else dict(tp.TABLE1)


NOMINAL_EQUIVALENT = calibration.NOMINAL_EQUIVALENT['actuator']  # mechanism → τ_c, b
RECOVERED_WITHIN = 0.05   # relative error of the re-estimated total that counts as naming it


def named_as_parameter(job: Job, family, report: dict) -> list[str]:
    """Hidden mechanisms that are the same term as a re-estimated nominal parameter (Coulomb
    and viscous friction add to τ_c and b) and came out as that parameter's change, with the
    plant's total (its moved Table-1 value plus the hidden increment) recovered within
    RECOVERED_WITHIN or 3 standard errors."""
    plant = plant_parameters(job, family)
    estimates = {c['parameter']: c for c in report.get('parameter_changes', [])}
    out = []
    for mech, values in job.case.hidden.items():
        name = NOMINAL_EQUIVALENT.get(mech)
        if name is None or mech not in report.get('represented_by_nominal', ()):
            continue
        total = plant[name] + values[PARAMS[mech][0]]     # the mechanism's one increment
        c = estimates.get(name)
        if c and abs(c['estimate'] - total) <= max(RECOVERED_WITHIN * total,
                                                   3 * c['standard_error']):
            out.append(mech)
    return out


def plant_model(job: Job, family) -> tuple[dict, dict] | None:
    """(nominal, mechanisms) of the actuator family that are the recording's own plant: its
    parameters and hidden mechanisms; None for a friction law the family writes with other
    parameters (tanh, Dahl, LuGre)."""
    if job.law != 'set_valued':
        return None
    params = plant_parameters(job, family)
    nominal = dict(family.nominal, **{k: v for k, v in params.items() if k in family.nominal})
    return nominal, {k: dict(v) for k, v in job.case.hidden.items()}


def own_over_floor(job: Job, family, split) -> dict:
    """Held-out RMS residual ÷ the floor the verdict would test it against, per output, of
    the plant's own model (`plant_model`) on the held-out data the diagnosis used: what the
    right model, exactly parametrised, reaches (`selection.tested_over_floor`: on a moving
    carriage θ's floor holds the noise the measured carriage carries in, computed with this
    model).  A fixed carriage's θ dwells on one encoder count for thousands of samples, so a
    held-out period holds a few independent values of its quantisation error and the
    plant's own θ ranges 0.76–1.35× its floor over seeds 0–6 of one case; a diagnosed model
    at that level is as good as these data allow.  {} where there is no such model."""
    from rths_nodes.diagnosis import selection
    model = plant_model(job, family)
    if model is None:
        return {}
    return selection.tested_over_floor(family, split, *model)


def _get(d, *keys, default=float('nan')):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def run_job(args) -> dict:
    job, directory = args
    from rths_nodes.diagnosis.families import load_model
    from rths_nodes.diagnosis.selection import diagnose
    family = load_model(os.path.join(ROOT, 'config', 'actuator.yaml'))
    path = write_job(job, directory)
    t0 = time.perf_counter()
    try:
        out = diagnose(family, [family.load(path)])
        r = out['report']
        own = own_over_floor(job, family, out['split'])
    except Exception as exc:  # noqa: BLE001  (a failing diagnosis is a row, not a crash)
        return {'generator': job.generator, 'case': job.case.name, 'label': label(job),
                'separating': job.separating, 'truth': job.truth, 'hidden': job.case.hidden,
                'found': [], 'confusable': [],
                'verdict': f'error ({type(exc).__name__}: {exc})', 'rmse_over_floor': math.nan,
                'worst_over_floor': math.nan,
                'parameter_changes': [], 'seconds': time.perf_counter() - t0, 'parameters': {},
                'as_parameter': [], 'final_over_floor': {}, 'tested_over_floor': {},
                'own_over_floor': {}}
    found = [f['mechanism'] for f in r['findings']]
    as_parameter = named_as_parameter(job, family, r)
    confusable = {c['mechanism'] for f in r['findings'] for c in f.get('confusable_with', [])}
    floor = r.get('noise_floor_primary', float('nan'))
    if isinstance(floor, dict):
        floor = floor.get('sigma', float('nan'))
    final = _get(r, 'final', 'validation_rmse', 'f_out')
    changes = [c.get('parameter', c.get('name', '?')) for c in r.get('parameter_changes', [])
               if isinstance(c, dict)]
    return {'generator': job.generator, 'case': job.case.name, 'label': label(job),
            'separating': job.separating, 'truth': job.truth, 'hidden': job.case.hidden,
            'found': found,
            'confusable': sorted(confusable), 'verdict': r['verdict'],
            'as_parameter': as_parameter,
            'rmse_over_floor': float(final) / float(floor) if floor else float('nan'),
            'worst_over_floor': max(o['level']['residual_over_floor']
                                    for o in r['floor_test']['outputs'].values()),
            'final_over_floor': dict(r['final']['residual_over_floor']),
            'tested_over_floor': {o: v['level']['residual_over_floor']
                                  for o, v in r['floor_test']['outputs'].items()},
            'own_over_floor': own,
            'parameter_changes': changes, 'seconds': time.perf_counter() - t0,
            'parameters': {f['mechanism']: {k: v['value'] for k, v in f['parameters'].items()}
                           for f in r['findings']}}


def run_case(args) -> dict:
    """`run_job` for a case of the concealed generator (what test_diagnosis_concealed uses)."""
    case, directory = args
    return run_job((Job('concealed', case), directory))


def label(job: Job) -> str:
    """The table row a job belongs to."""
    name = job.case.name
    carriage = 'moving' if job.case.moving else 'fixed'
    if job.law != 'set_valued':
        return f'{job.law} friction law-{carriage}'
    if job.record_ramp:
        return f'{"-".join(name.split("-")[:3])} ramp-in'
    if job.separating:
        return f'{"-".join(name.split("-")[:3])} to {job.top_line:g} Hz'
    if not job.case.hidden:
        kind = 'null, nominal params, 2 µrad θ noise' if job.ideal else 'null'
        return f'{kind}-{carriage}'
    if '+' in name:
        return name
    return '-'.join(name.split('-')[:3])


def quick_cases(seeds=(0,), only=None) -> list[Case]:
    """The quick list: each mechanism strong on one carriage at each of `seeds`, then (unless
    `only` names mechanisms: their strong cases alone) the nulls and pairs."""
    out = []
    for mech, (_, strong, where) in MAGNITUDES.items():
        if only and mech not in only:
            continue
        carriage = 'moving' if 'fixed' not in where else 'fixed'
        out += [Case(f'{mech}-strong-{carriage}-s{seed}', {mech: strong}, carriage == 'moving',
                     seed) for seed in seeds]
    if only:
        return out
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


def independent_only() -> list[Job]:
    """Rows only the independent plant can make."""
    jobs = []
    for moving in (False, True):
        carriage = 'moving' if moving else 'fixed'
        # the concealed generator's sensors: θ exact but for 2 µrad white noise
        jobs.append(Job('independent', Case(f'null-ideal-{carriage}-s200', {}, moving, 200),
                        move=0.0, ideal=True, encoder_noise=2e-6))
        for law, seed in (('tanh', 210), ('dahl', 220), ('lugre', 230)):
            jobs.append(Job('independent', Case(f'{law}-{carriage}-s{seed}', {}, moving, seed),
                            law=law))
    # the experiments that separate a tie of the standard bench: slack and the hardening
    # with the ramp from zero tension recorded (named `slack` alike on the settled record),
    # and seed 1's delay (taken for b 3.8x the model's) with a multisine to 15 Hz
    for mech in SEPARATED_BY_RAMP:
        jobs.append(Job('independent', Case(f'{mech}-strong-fixed-s0-ramp',
                                            {mech: MAGNITUDES[mech][1]}, False, 0),
                        record_ramp=True))
    jobs.append(Job('independent', Case('time_delay-strong-fixed-s1-to-15-Hz',
                                        {'time_delay': MAGNITUDES['time_delay'][1]}, False, 1),
                    top_line=15.0))
    return jobs


def named(r: dict) -> set:
    """What a recording's diagnosis named: its findings, and the hidden terms it recovered as
    the nominal parameter they add to (`named_as_parameter`)."""
    return set(r['found']) | set(r.get('as_parameter', []))


def worst(r: dict) -> float:
    """The largest final held-out residual ÷ the floor the verdict tests it against (the
    comparison floor: on a periodic recording the period-to-period spread, which holds the
    noise a measured carriage position carries into θ) over a recording's outputs; f_out's
    ÷ its noise floor in results written before it was kept."""
    return r.get('worst_over_floor', r['rmse_over_floor'])


OWN_MARGIN = 1.05   # a final residual within 5 % of the plant's own model's is at its level


def own_worst(r: dict) -> float:
    """The plant's own model's largest held-out residual ÷ floor over the outputs; nan where
    there is none (`own_over_floor`) or in results written before it was kept."""
    own = r.get('own_over_floor') or {}
    return max(own.values()) if own else float('nan')


def at_floor_or_own(r: dict) -> bool:
    """Final held-out residual ≤ 1.1× the floor on every output (`worst`), or, output by
    output, no more than OWN_MARGIN times what the plant's own model leaves on the same
    held-out data against the same kind of floor, where that is above 1.1 (a fixed
    carriage's θ: `own_over_floor`)."""
    if worst(r) <= 1.1:
        return True
    final, own = r.get('tested_over_floor') or {}, r.get('own_over_floor') or {}
    return bool(own) and set(final) <= set(own) and all(
        v <= max(1.1, OWN_MARGIN * own[o]) for o, v in final.items())


def _own(rs: list[dict]) -> str:
    """The plant's own model's mean `own_worst` over a group, or – where there is none."""
    own = [own_worst(r) for r in rs]
    return f'{np.nanmean(own):6.2f}' if any(np.isfinite(own)) else f'{"–":>6s}'


def _row(rs: list[dict]) -> str:
    """n, detected, confusable, wrong, R/F (`worst`), the plant's own model's R/F
    (`own_worst`), verdict counts of one group."""
    if not rs:
        return f'{"—":>43s}'
    n = len(rs)
    verdicts = ''.join(v[0] for v in sorted(r['verdict'] for r in rs))
    rf = np.nanmean([worst(r) for r in rs])
    if not rs[0]['truth']:
        fa = sum(r['verdict'] != 'adequate' for r in rs)
        wrong = sum(len(r['found']) for r in rs)
        return (f'{n:2d} {"FA " + str(fa):>9s} {"":>5s} {wrong:5d} {rf:6.2f} {_own(rs)} '
                f'{verdicts:>5s}')
    det = np.mean([all(h in named(r) for h in r['truth']) for r in rs])
    conf = np.mean([all(h in named(r) or h in r['confusable'] for h in r['truth'])
                    for r in rs])
    wrong = sum(len(set(r['found']) - set(r['truth'])) for r in rs)
    return f'{n:2d} {det:9.2f} {conf:5.2f} {wrong:5d} {rf:6.2f} {_own(rs)} {verdicts:>5s}'


def table(results: list[dict]) -> str:
    """The side-by-side table: one row per case group, one block of columns per generator."""
    keys = list(dict.fromkeys(r['label'] for r in results))
    head = (f'{"n":>2s} {"detected":>9s} {"conf":>5s} {"wrong":>5s} {"R/F":>6s} {"own":>6s} '
            f'{"verd":>5s}')
    lines = [f'{"":44s} | {"concealed generator":^43s} | {"independent generator":^43s}',
             f'{"case group":44s} | {head} | {head}']
    for key in keys:
        cols = [_row([r for r in results if r['label'] == key and r['generator'] == g])
                for g in GENERATORS]
        lines.append(f'{key:44s} | {cols[0]:43s} | {cols[1]:43s}')
    return '\n'.join(lines)


def goals(results: list[dict]) -> str:
    """The issue's goals, per generator."""
    from rths_nodes.diagnosis.mechanisms import LIBRARY
    lines = []
    for g in GENERATORS:
        rs = [r for r in results if r['generator'] == g]
        if not rs:
            continue
        nulls = [r for r in rs if not r['truth']]
        strong = [r for r in rs if r['truth'] and '-near-' not in r['case']
                  and not r.get('separating')]
        separating = [r for r in rs if r.get('separating')]
        inlib = [r for r in strong if all(h in LIBRARY for h in r['truth'])]
        outlib = [r for r in strong if not all(h in LIBRARY for h in r['truth'])]
        n_named = sum(all(h in named(r) for h in r['truth']) for r in inlib)
        at_floor = sum(worst(r) <= 1.1 for r in inlib)
        at_own = sum(at_floor_or_own(r) for r in inlib)
        unexpl = sum(r['verdict'] == 'unexplained' for r in outlib)
        fa = sum(r['verdict'] != 'adequate' for r in nulls)
        lines.append(f'{g:12s} nulls: {fa}/{len(nulls)} false alarms (goal 0); strong effects '
                     f'in the library named: {n_named}/{len(inlib)} (goal all); final held-out '
                     f'residual/floor ≤ 1.1 on every output: {at_floor}/{len(inlib)} (or at '
                     f'the plant\'s own model\'s level: {at_own}/{len(inlib)}); effects '
                     f'outside the library called unexplained: {unexpl}/{len(outlib)}')
        if separating:
            alone = sum(set(r['found']) == set(r['truth']) and worst(r) <= 1.1
                        for r in separating)
            lines.append(f'{"":12s} separating experiments (ramp-in recorded, multisine to '
                         f'15 Hz): named alone and ≤ 1.1 on every output '
                         f'{alone}/{len(separating)}')
    return '\n'.join(lines)


def _result_line(r: dict) -> str:
    """One recording's result on one line."""
    return (f'{r["generator"]:11s} {r["case"]:44s} truth {r["truth"]} verdict {r["verdict"]} '
            f'found {r["found"]} confusable {r["confusable"]} R/F {r["rmse_over_floor"]:.2f} '
            f'(worst output {worst(r):.2f}; the plant\'s own model {own_worst(r):.2f}) '
            f'changes {r["parameter_changes"]} as parameter {r.get("as_parameter", [])} '
            f'{r["parameters"]} ({r["seconds"]:.0f} s)')


def job_list(args) -> list[Job]:
    """The recordings the command line asks for (see `main`'s options)."""
    if args.quick:
        todo = quick_cases(args.seeds, args.only)
    else:
        from rths_nodes.diagnosis.families import load_model
        family = load_model(os.path.join(ROOT, 'config', 'actuator.yaml'))
        todo = cases(family, mechanisms=args.only, pairs=PAIRS)
    gens = GENERATORS if args.generator == 'both' else (args.generator,)
    jobs = [Job(g, c, encoder_noise=args.encoder_noise if g == 'independent' else 0.0)
            for c in todo for g in gens]
    if 'independent' in gens and not args.only:
        jobs += [replace(j, encoder_noise=j.encoder_noise if j.ideal else args.encoder_noise)
                 for j in independent_only()]
    if args.carriage != 'both':
        jobs = [j for j in jobs if j.case.moving == (args.carriage == 'moving')]
    return jobs


def arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='the reduced set')
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--only', nargs='*',
                        help='mechanisms to include (the quick list: their strong cases only)')
    parser.add_argument('--seeds', nargs='+', type=int, default=[0], metavar='SEED',
                        help="the quick list's strong cases at each of these seeds (default 0)")
    parser.add_argument('--generator', choices=GENERATORS + ('both',), default='both')
    parser.add_argument('--carriage', choices=('fixed', 'moving', 'both'), default='both',
                        help="only the recordings of one carriage (a change that can act "
                             "only on a moving carriage is re-measured in half the time)")
    parser.add_argument('--out', help='also write the table and goals to this file')
    parser.add_argument('--encoder-noise', type=float, default=0.0, metavar='RAD',
                        help='independent plant: white noise on θ before quantisation')
    parser.add_argument('--json', help='write the per-recording results to this file')
    parser.add_argument('--merge', nargs='*', default=[], metavar='JSON',
                        help='add the results of earlier --json runs to the table')
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = arguments(argv)
    jobs = job_list(args)
    t0 = time.perf_counter()
    results = [None] * len(jobs)
    with tempfile.TemporaryDirectory() as tmp:
        with ProcessPoolExecutor(max(1, min(args.jobs, 2))) as pool:
            futures = {pool.submit(run_job, (j, tmp)): i for i, j in enumerate(jobs)}
            bar = tqdm(total=len(jobs), unit='recording', desc='diagnosed', file=sys.stderr)
            # each row as it comes, in any order: a quick list takes half an hour
            for future in as_completed(futures):
                r = results[futures[future]] = future.result()
                bar.write(_result_line(r), file=sys.stderr)
                bar.update()
            bar.close()
    wall = time.perf_counter() - t0
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(results, fh, indent=1, default=float)
    for name in args.merge:
        with open(name) as fh:
            merged = json.load(fh)
        for r in merged:
            print(_result_line(r), file=sys.stderr)
        results += merged
    text = f'{table(results)}\n\n{goals(results)}\n\n{len(results)} recordings, wall time ' \
           f'{wall / 60:.1f} min with --jobs {min(args.jobs, 2)}'
    print()
    print(text)
    if args.out:
        with open(args.out, 'w') as fh:
            fh.write(text + '\n')
    return 0 if all(math.isfinite(r['rmse_over_floor']) for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
