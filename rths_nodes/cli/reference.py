"""`rths reference`: the monolithic solution a hybrid run stands for, recorded like a run."""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from .launch import add_run_arguments, checked_run_config
from ..mooring import MooringError
from ..reference import ReferenceSolution


def add_arguments(parser) -> None:
    add_run_arguments(parser)
    for action in parser._actions:
        if action.dest == 'out':
            action.required = False
            action.help = 'MCAP file to write (default: runs/reference_<date>_<time>.mcap)'
    parser.add_argument('--refine', type=int, default=1, metavar='R',
                        help='body and MoorDyn step = dt_con / R (2 or 4 show convergence)')


def run(args) -> int:
    if args.out is None:
        args.out = time.strftime('runs/reference_%Y%m%d_%H%M%S.mcap')
    if args.refine < 1:
        print(f'rths reference: --refine must be a positive integer, got {args.refine}',
              file=sys.stderr)
        return 2
    config = checked_run_config(args, 'rths reference')
    if config is None:
        return 2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='rths_moordyn_') as workdir:
        try:
            solution = ReferenceSolution(config, out, args.refine, workdir)
        except (ValueError, MooringError) as exc:
            print(f'rths reference: refusing to start: {exc}', file=sys.stderr)
            return 2
        result = solution.run()
    print(f'reference:           {result.end_reason}\n'
          f'steps:               {result.steps} of {result.dt * 1e3:g} ms (lab)\n'
          f'wall time:           {result.wall_time:.2f} s\n'
          f'body heave:          std {result.heave.std() * 1e3:.2f} mm (lab)\n'
          f'tether tension full: mean {result.tension.mean() / 1e3:.1f} kN, '
          f'max {result.tension.max() / 1e3:.1f} kN, min {result.tension.min() / 1e3:.1f} kN\n'
          f'recording:           {out}')
    return 0 if result.end_reason == 'completed' else 1
