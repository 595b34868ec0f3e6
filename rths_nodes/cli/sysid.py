"""`rths sysid`: actuator system identification from bench tests.

    rths sysid bench --out DIR [...]                 make virtual-bench recordings
    rths sysid ramp FILE... [--out DIR]              static stiffness from torque ramps
    rths sysid fit FILE... --model config/actuator.yaml --out DIR [--ramp FILE] [...]
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from dataclasses import replace

import numpy as np

from rths_nodes.bench_io import (RecordingError, read_bench_recording,
                                 write_bench_recording_csv, write_bench_recording_mcap)
from rths_nodes.command_paths import check_output_folder, input_file
from rths_nodes.config import CONFIG_DIR
from rths_nodes.recording.reader import reports_cut_files

logger = logging.getLogger(__name__)

DEFAULT_MODEL = str(CONFIG_DIR / 'actuator.yaml')   # Table 1, wherever rths runs from
_ALIASES = {'I': 'inertia', 'b': 'viscous_damping', 'tau_c': 'coulomb_friction',
            'k_cable': 'cable_stiffness', 'k_motor': 'motor_stiffness', 'r': 'pulley_radius'}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('-v', '--verbose', action='store_true', help='log every step')
    sub = parser.add_subparsers(dest='action', metavar='ACTION', required=True)

    b = sub.add_parser('bench', help='make virtual-bench recordings (Eq. 3 plant)')
    b.add_argument('--out', required=True, help='output folder (new or empty)')
    b.add_argument('--protocol', choices=('ramp', 'multisine', 'all'), default='all')
    b.add_argument('--model', default=DEFAULT_MODEL,
                   help='true plant: actuator YAML, with its mechanisms if it has any')
    b.add_argument('--sample-rate', type=float, default=1000.0, help='[Hz]')
    b.add_argument('--noise', type=float, default=0.27, help='load-cell noise std [N]')
    b.add_argument('--encoder-counts', type=int, default=2 ** 20,
                   help='encoder counts per revolution (0: no quantization)')
    b.add_argument('--encoder-offset', type=float, default=0.0, help='encoder zero [rad]')
    b.add_argument('--no-theta', action='store_true', help='do not record the encoder')
    b.add_argument('--seed', type=int, default=0, help='seed of the noise and the phases')
    b.add_argument('--substeps', type=int, default=10, help='plant substeps per sample')
    b.add_argument('--format', choices=('csv', 'mcap', 'both'), default='csv',
                   help='file format of the recordings')
    b.add_argument('--static-stiffness', type=float, default=2.501e4,
                   help='quasi-static line stiffness in the ramp test [N/m]')
    b.add_argument('--toe-length', type=float, default=4e-3, help='toe of the line [m]')
    b.add_argument('--ramp-torque', type=float, default=30.0, help='[N m]')
    b.add_argument('--ramp-duration', type=float, default=60.0, help='[s]')
    b.add_argument('--f-min', type=float, default=0.2, help='multisine band [Hz]')
    b.add_argument('--f-max', type=float, default=1.25, help='[Hz]')
    b.add_argument('--f0', type=float, default=0.05, help='frequency resolution = 1/period [Hz]')
    b.add_argument('--tau-min', type=float, default=24.0, help='multisine torque range [N m]')
    b.add_argument('--tau-max', type=float, default=28.0, help='[N m]')
    b.add_argument('--realizations', type=int, default=3,
                   help='multisine phase realizations (one file each)')
    b.add_argument('--periods', type=int, default=3, help='periods per realization')
    b.add_argument('--phases', choices=('random', 'schroeder'), default='random',
                   help='multisine phases')
    b.add_argument('--z-amplitude', type=float, default=0.0,
                   help='drive the carriage: z = A sin(2π f t) [m] (0: fixed)')
    b.add_argument('--z-frequency', type=float, default=0.5, help='carriage frequency [Hz]')
    b.add_argument('--force', action='store_true', help='write into a folder that is not empty')

    r = sub.add_parser('ramp', help='static stiffness from torque-ramp recordings')
    r.add_argument('files', nargs='+', metavar='FILE', help='ramp recordings (CSV or MCAP)')
    r.add_argument('--model', default=DEFAULT_MODEL, help='actuator YAML (for r)')
    r.add_argument('--pulley-radius', type=float, help='r [m] (overrides --model)')
    r.add_argument('--out', help='folder for the plot and JSON (default: print only)')
    r.add_argument('--min-duration', type=float, default=5.0,
                   help='shortest recording accepted [s]')
    r.add_argument('--force', action='store_true', help='write into a folder that is not empty')

    f = sub.add_parser('fit', help='grey-box fit of Eq. 3 to multisine recordings')
    f.add_argument('files', nargs='+', metavar='FILE',
                   help='multisine recordings (CSV, or MCAP of a bench or a rig run)')
    f.add_argument('--model', default=DEFAULT_MODEL, help='prior model (actuator YAML)')
    f.add_argument('--out', required=True, help='output folder (new or empty)')
    f.add_argument('--force', action='store_true', help='write into a folder that is not empty')
    f.add_argument('--validate', nargs='+', default=None, metavar='FILE',
                   help='held-out recordings (default: the last FILE if there are several)')
    f.add_argument('--ramp', metavar='FILE',
                   help='ramp recording for the static-vs-dynamic stiffness')
    f.add_argument('--free', nargs='+', default=None, metavar='P',
                   help='parameters to estimate (names or I b tau_c k_cable k_motor r); '
                        'default b tau_c k_cable k_motor')
    f.add_argument('--free-inertia', action='store_true', help='estimate I too')
    f.add_argument('--substeps', type=int, default=2,
                   help='model substeps per sample of a bench recording')
    f.add_argument('--warmup', type=float, default=1.0, help='left out of the cost [s]')
    f.add_argument('--grid-points', type=int, default=7,
                   help='grid-search points per free parameter')
    f.add_argument('--grid-span', type=float, default=10.0,
                   help='grid from prior/span to prior*span (log spaced) [-]')
    f.add_argument('--bounds', type=float, default=0.2, help='NLS bounds ± fraction')
    f.add_argument('--max-rounds', type=int, default=None,
                   help='least-squares rounds, weights re-estimated between them (default: '
                        'enough to travel from any grid point)')
    f.add_argument('--no-theta', action='store_true', help='fit f_out only')
    f.add_argument('--keep-unidentifiable', action='store_true',
                   help='estimate parameters the data cannot identify instead of holding them')
    f.add_argument('--no-progress', action='store_true',
                   help='no progress bars (they are shown only on a terminal anyway)')


@reports_cut_files
def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format='%(levelname)s %(name)s: %(message)s')
    try:
        args.model = str(input_file(args.model, '--model'))
        if args.action != 'bench':
            args.files = [str(input_file(p, 'FILE')) for p in args.files]
        if args.out:
            check_output_folder(args.out, args.force)
        return {'bench': run_bench, 'ramp': run_ramp, 'fit': run_fit}[args.action](args)
    except (RecordingError, ValueError, OSError) as exc:   # bad input: named, nothing written
        print(f'rths sysid {args.action}: {exc}', file=sys.stderr)
        return 2


def run_bench(args) -> int:
    from rths_nodes.sysid.bench import (MultisineDesign, SensorOptions, multisine_recordings,
                                        ramp_recording)
    from rths_nodes.sysid.report import load_actuator_mechanisms, load_actuator_yaml
    params = load_actuator_yaml(args.model)
    mechanisms = load_actuator_mechanisms(args.model)
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    sensors = SensorOptions(args.noise, args.encoder_counts, args.encoder_offset,
                            not args.no_theta)
    recs = []
    if args.protocol in ('ramp', 'all'):
        recs.append(ramp_recording(params, args.sample_rate, rng, sensors, args.static_stiffness,
                                   args.toe_length, args.ramp_torque, args.ramp_duration,
                                   args.substeps, path=os.path.join(args.out, 'ramp'),
                                   mechanisms=mechanisms))
    if args.protocol in ('multisine', 'all'):
        design = MultisineDesign(args.f_min, args.f_max, args.f0, args.tau_min, args.tau_max,
                                 args.realizations, args.periods, args.phases)
        recs += multisine_recordings(params, args.sample_rate, rng, design, sensors,
                                     args.substeps, args.z_amplitude, args.z_frequency,
                                     path=os.path.join(args.out, 'multisine'),
                                     mechanisms=mechanisms)
    for rec in recs:
        if args.format in ('csv', 'both'):
            write_bench_recording_csv(rec, rec.path + '.csv')
            print(rec.path + '.csv')
        if args.format in ('mcap', 'both'):
            write_bench_recording_mcap(rec, rec.path + '.mcap')
            print(rec.path + '.mcap')
    return 0


def _pulley_radius(args) -> float:
    if getattr(args, 'pulley_radius', None):
        return args.pulley_radius
    from rths_nodes.sysid.report import load_actuator_yaml
    return load_actuator_yaml(args.model).pulley_radius


def run_ramp(args) -> int:
    from rths_nodes.sysid.ramp import fit_ramp
    from rths_nodes.sysid.report import plot_ramp, write_json
    r = _pulley_radius(args)
    results = []
    for path in args.files:
        rec = read_bench_recording(path, min_duration=args.min_duration)
        fit = fit_ramp(rec, r)
        results.append(fit.as_dict())
        print(f'{path}: k = {fit.k:.5g} ± {fit.se_k:.2g} N/m, x0 = {fit.x0 * 1e3:.5g} mm, '
              f'RMSE = {fit.rmse:.4g} N; toe ends at x = {fit.toe_end_x:.4g} m '
              f'(f = {fit.toe_end_force:.4g} N){"" if fit.toe_found else " [NO LINEAR REGION]"}')
        if args.out:
            os.makedirs(args.out, exist_ok=True)
            stem = os.path.splitext(os.path.basename(path))[0]
            plot_ramp(rec, fit, os.path.join(args.out, f'{stem}_force_deformation.png'))
    if args.out:
        write_json({'ramp_fits': results}, os.path.join(args.out, 'ramp_report.json'))
    return 0


def _free_names(args) -> tuple[str, ...]:
    from rths_nodes.sysid.greybox import DEFAULT_FREE, PARAMETERS
    names = list(DEFAULT_FREE) if args.free is None else [_ALIASES.get(n, n) for n in args.free]
    if args.free_inertia and 'inertia' not in names:
        names.append('inertia')
    bad = [n for n in names if n not in PARAMETERS]
    if bad:
        raise ValueError(f'unknown parameter(s) {bad}; use {list(PARAMETERS)} or '
                         f'{list(_ALIASES)}')
    return tuple(dict.fromkeys(names))


def discretisation_line(result) -> str:
    """How far the estimates would move with twice the substeps, in standard errors."""
    last = result.discretisation[-1]['shift_in_se']
    worst = max(last, key=lambda n: abs(last[n])) if last else None
    tried = ' → '.join(str(c['substeps']) for c in result.discretisation)
    from rths_nodes.sysid.greybox import SYMBOLS
    moved = f'{abs(last[worst]):.2g} SE ({SYMBOLS[worst]})' if worst else 'nothing to move'
    return (f'discretisation: {result.substeps} plant substeps per sample (tried {tried}); '
            f'doubling them would move the estimates by at most {moved}')


def run_fit(args) -> int:
    from rths_nodes.sysid.adequacy import assess_form, summary_lines
    from rths_nodes.sysid.greybox import FitOptions, fit_greybox, metrics, predict
    from rths_nodes.sysid.ramp import fit_ramp
    from rths_nodes.sysid import report as rp
    prior = rp.load_actuator_yaml(args.model)
    options = FitOptions(free=_free_names(args), substeps=args.substeps, warmup=args.warmup,
                         grid_points=args.grid_points, grid_span=args.grid_span,
                         bound_fraction=args.bounds,
                         **({} if args.max_rounds is None else {'max_rounds': args.max_rounds}),
                         keep_unidentifiable=args.keep_unidentifiable,
                         use_theta=False if args.no_theta else None,
                         progress=not args.no_progress and sys.stderr.isatty())
    need = args.warmup + 1.0
    files = list(args.files)
    val_files = args.validate
    if val_files is None:
        val_files = files[-1:] if len(files) > 1 else []
        files = files[:-1] if len(files) > 1 else files
    fit_recs = [read_bench_recording(p, min_duration=need) for p in files]
    val_recs = [read_bench_recording(p, min_duration=need) for p in val_files]
    ramp = None
    if args.ramp:
        ramp_rec = read_bench_recording(args.ramp, min_duration=5.0)
        ramp = fit_ramp(ramp_rec, prior.pulley_radius)
    os.makedirs(args.out, exist_ok=True)

    t0 = time.perf_counter()
    result = fit_greybox(fit_recs, prior, options)
    elapsed = time.perf_counter() - t0
    p = result.params
    options = replace(options, substeps=result.substeps)   # the substeps the estimates hold for
    fit_m = [metrics(p, r, options.substeps, options.warmup) for r in fit_recs]
    val_m = [metrics(p, r, options.substeps, options.warmup) for r in val_recs]
    form = assess_form(result, val_recs or fit_recs, options, held_out=bool(val_recs))
    rows = rp.parameter_table(result)
    stiff = rp.stiffness_comparison(p.cable_stiffness, result.se_corrected.get('cable_stiffness'),
                                    ramp)
    status = {}
    for n, e in result.identifiability['parameters'].items():
        if n in result.free:
            status[n] = f'estimated, SE {result.se_corrected[n]:.3g} ({e["status"]})'
        elif n in result.held:
            status[n] = 'NOT IDENTIFIABLE from these data: held at the prior value'
        else:
            status[n] = 'fixed (not estimated)'
    yaml_path = os.path.join(args.out, 'actuator_identified.yaml')
    rp.write_actuator_yaml(p, yaml_path, status, source=', '.join(files))
    plots = []
    shown = (val_recs or fit_recs)[0]
    f_pred, _ = predict(p, shown, options.substeps)
    traj = os.path.join(args.out, 'fit_trajectory.png')
    period = min(20.0, shown.duration)
    rp.plot_trajectory(shown, f_pred, p.pulley_radius, traj, window=(options.warmup,
                                                                     options.warmup + period))
    plots.append(traj)
    if ramp is not None:
        ramp_png = os.path.join(args.out, 'ramp_force_deformation.png')
        rp.plot_ramp(ramp_rec, ramp, ramp_png)
        plots.append(ramp_png)
    names = list(result.free)
    report = {
        'fit_files': files, 'validation_files': val_files, 'model_prior': args.model,
        'options': {k: getattr(options, k) for k in options.__dataclass_fields__},
        'parameter_table': rows,
        'estimates': {n: {'value': getattr(p, n), 'se': result.se[n],
                          'se_corrected': result.se_corrected[n],
                          'prior': getattr(prior, n), 'grid_guess': result.grid_best.get(n)}
                      for n in names},
        'correlation': {'parameters': names, 'matrix': result.correlation},
        'autocorrelation_inflation': result.inflation,
        'identifiability': result.identifiability,
        'grid_search': {'points': result.grid_size, 'best': result.grid_best,
                        'cost': result.grid_cost},
        'nls_rounds': result.rounds, 'converged': result.converged,
        'discretisation': {'substeps': result.substeps, 'checks': result.discretisation},
        'held_sensitivity_in_se': result.held_sensitivity,
        'noise': {'sigma_f_out': result.sigma_f, 'sigma_theta': result.sigma_theta,
                  'theta_fitted': result.use_theta},
        'fit_metrics': fit_m, 'validation_metrics': val_m, 'model_form': form,
        'stiffness_dynamic_vs_static': stiff,
        'ramp_fit': None if ramp is None else ramp.as_dict(),
        'outputs': {'config': yaml_path, 'plots': plots},
        'fit_seconds': elapsed, 'model_evaluations': result.evaluations,
    }
    json_path = os.path.join(args.out, 'sysid_report.json')
    rp.write_json(report, json_path)
    print(rp.format_table(rows))
    for m in val_m or fit_m:
        print(f'{"validation" if val_m else "fit"} {m["path"]}: RMSE {m["rmse"]:.4g} N, '
              f'normalized L2 {m["normalized_l2_percent"]:.4g} %, '
              f'fit {m["nrmse_fit_percent"]:.4g} %')
    for line in summary_lines(form):
        print(line)
    print(discretisation_line(result))
    if result.identifiability['flagged']:
        print('not identifiable from these data: ' + ', '.join(result.identifiability['flagged'])
              + ' (experiments that would identify them: see the report)')
    if 'ratio' in stiff:
        print(f'dynamic/static stiffness: {stiff["k_dynamic"]:.4g} / {stiff["k_static"]:.4g} N/m '
              f'= {stiff["ratio"]:.4g} ± {stiff["se_ratio"]:.2g}')
    print(f'wrote {yaml_path}, {json_path}, {", ".join(plots)} ({elapsed:.1f} s fit)')
    return 0
