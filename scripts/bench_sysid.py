#!/usr/bin/env python3
"""Benchmark: grey-box fit time for 3 phase realizations × 3 periods at 1 kHz.

Virtual bench with Table 1 as the truth and 0.27 N load-cell noise; the prior is far off
(b ×2.2, τ_c ×0.37, k_cable = the static ramp stiffness, k_motor ×3) so the grid search and the
±20 % rounds do real work.  Prints the fit time (target < 30 s on 2 cores), the recovered
parameters and the error on an independent held-out realization.

    python scripts/bench_sysid.py [--seed N] [--grid-points 7]
"""
import argparse
import time
from dataclasses import replace

import numpy as np

from rths_nodes.motor_model import MotorCableParams, simulate
from rths_nodes.sysid.bench import MultisineDesign, multisine_recordings
from rths_nodes.sysid.greybox import FitOptions, fit_greybox, metrics


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--grid-points', type=int, default=7)
    args = parser.parse_args()
    truth = MotorCableParams()
    prior = replace(truth, viscous_damping=45.0, coulomb_friction=0.15, cable_stiffness=2.5e4,
                    motor_stiffness=3.0)
    rng = np.random.default_rng(args.seed)
    fit_recs = multisine_recordings(truth, 1000.0, rng, MultisineDesign())
    held_out = multisine_recordings(truth, 1000.0, rng, MultisineDesign(realizations=1),
                                    path='held_out')[0]
    n = sum(len(r) for r in fit_recs)
    # compile (or load the numba cache) outside the timing
    simulate(fit_recs[0].tau_in[:10], np.zeros(10), 1e-3, 2, truth.as_array(), 0.0, 0.0)
    t0 = time.perf_counter()
    result = fit_greybox(fit_recs, prior, FitOptions(grid_points=args.grid_points))
    elapsed = time.perf_counter() - t0
    print(f'fit of {len(fit_recs)} realizations x 3 periods at 1 kHz ({n} samples, '
          f'{result.grid_size}-point grid, {len(result.rounds)} NLS rounds, '
          f'{result.evaluations} simulations): {elapsed:.2f} s')
    for name in result.free:
        est, true = getattr(result.params, name), getattr(truth, name)
        print(f'  {name:<18} {est:12.6g}  ± {result.se_corrected[name]:.3g}   truth {true:.6g}'
              f'   error {100 * (est / true - 1):+.2f} %')
    print(f'  held at prior (not identifiable): {", ".join(result.held) or "none"}')
    m = metrics(result.params, held_out)
    print(f'held-out realization: RMSE {m["rmse"]:.4f} N, normalized L2 '
          f'{m["normalized_l2_percent"]:.4f} %, NRMSE fit {m["nrmse_fit_percent"]:.2f} %')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
