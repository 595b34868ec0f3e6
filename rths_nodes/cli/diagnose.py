"""`rths diagnose DATA… --model MODEL.yaml [--validate FILE…] --out DIR [--force]`.

Exit status: 0; 1 when a recording was cut short (its readable prefix was diagnosed, with one
warning naming it); 2 when an argument or an input file is bad (one line naming it; checked
before anything is read or written: the output folder must be new or empty unless --force).
"""
from __future__ import annotations

import logging
import sys

from rths_nodes.command_paths import check_output_folder, input_file
from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.mechanisms import LIBRARY
from rths_nodes.diagnosis.selection import MAX_TERMS
from rths_nodes.recording.reader import reports_cut_files

logger = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument('data', nargs='+', metavar='DATA',
                        help='recordings (bench CSV/MCAP for actuator; MAT/CSV for '
                             'mechanical_1dof); a path relative to the repository root is '
                             'found from any directory')
    parser.add_argument('--model', required=True, metavar='MODEL.yaml',
                        help='nominal model YAML (e.g. config/actuator.yaml)')
    parser.add_argument('--validate', nargs='+', default=None, metavar='FILE',
                        help='held-out recordings (default: hold out part of DATA)')
    parser.add_argument('--out', required=True, metavar='DIR',
                        help='output folder (new or empty unless --force)')
    parser.add_argument('--force', action='store_true',
                        help='write into an output folder that is not empty')
    parser.add_argument('--calibrate', nargs='*', default=None, metavar='PARAM',
                        help='nominal parameters always re-estimated (overrides the model '
                             'file); the others are re-estimated when the data determine them')
    parser.add_argument('--candidates', nargs='+', default=None, choices=list(LIBRARY),
                        metavar='MECHANISM',
                        help=f'restrict the library to these ({", ".join(LIBRARY)}; '
                             'default: all)')
    parser.add_argument('--max-terms', type=int, default=MAX_TERMS, metavar='N',
                        help=f'most mechanisms added to the model (default {MAX_TERMS})')
    parser.add_argument('--no-plots', action='store_true',
                        help='write report.md, report.json and model.yaml only, no figures '
                             '(default: figures too)')
    parser.add_argument('-v', '--verbose', action='store_true',
                        help='log every selection step (default: warnings only)')


@reports_cut_files
def run(args) -> int:
    from rths_nodes.diagnosis.report import write_report
    from rths_nodes.diagnosis.selection import diagnose
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format='%(levelname)s %(name)s: %(message)s')
    try:
        if args.max_terms < 0:
            raise ValueError(f'--max-terms {args.max_terms}: must be 0 or more')
        check_output_folder(args.out, args.force)
        model = str(input_file(args.model, '--model'))
        paths = [str(input_file(p, 'DATA')) for p in args.data]
        held_out = [str(input_file(p, '--validate')) for p in args.validate or ()]
        family = load_model(model)
        if args.calibrate is not None:
            for name in args.calibrate:
                if name not in family.nominal:
                    raise ValueError(f'--calibrate {name}: not a nominal parameter of '
                                     f'{args.model} ({", ".join(family.nominal)})')
            family.calibrate = list(args.calibrate)
        data = [family.load(p) for p in paths]
        validate = [family.load(p) for p in held_out] or None
    except (ValueError, OSError) as exc:   # RecordingError is a ValueError; names file/row/column
        print(f'rths diagnose: {exc}', file=sys.stderr)
        return 2
    result = diagnose(family, data, validate, max_terms=args.max_terms,
                      candidates=args.candidates)
    paths = write_report(result, args.out, plots=not args.no_plots)
    r = result['report']
    from rths_nodes.diagnosis.report import final_line
    print(f'verdict: {r["verdict"]}')
    for w in r['warnings']:
        print(f'  warning: {w}')
    for name, h in r['baseline'].get('held_at_model_value', {}).items():
        again = (f'; re-estimated again once {h["released_with"]} was in'
                 if h['released_with'] else '')
        print(f'  held at the model value: {name} {h["model_value"]:.4g} (the fit pushed it '
              f'to {h["pushed_to"]:.4g}, the edge of its range{again})')
    for c in r['parameter_changes']:
        print(f'  parameter_change: {c["text"]} {c["unit"]}')
    if r['parameter_changes'] and r['standard_errors']['conditional_on_model_form']:
        print(f'  standard errors conditional: {r["standard_errors"]["note"]}')
    for f in r['findings']:
        params = ', '.join(f'{k} = {v["value"]:.4g} {v["unit"]}'
                           for k, v in f['parameters'].items())
        print(f'  {f["mechanism"]}: {params}; held-out RMSE '
              f'{f["validation_rmse_before"][r["primary_output"]]:.4g} → '
              f'{f["validation_rmse_after"][r["primary_output"]]:.4g}')
    u = r['unexplained']
    if u and u['black_box']:
        shares = ', '.join(f'{o} {100 * b["held_out_share"]:.3g} %'
                           for o, b in u['black_box']['outputs'].items())
        closest = u['closest_mechanism']['mechanism'] if u['closest_mechanism'] else 'none'
        print(f'  unexplained: a black-box term explains {shares} of the held-out residual; '
              f'closest library mechanism: {closest}')
    print(f'report: {paths["markdown"]}, {paths["json"]}; model: {paths["model"]}')
    print(final_line(r))
    return 0
