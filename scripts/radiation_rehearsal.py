#!/usr/bin/env python3
"""Constant radiation coefficients against Cummins' memory in the whole loop (issue 11, point
6): one engine run per sea and radiation model, the body's heave and pitch and the tether
tension in one table, and a plot of the three against time.

    .venv/bin/python scripts/radiation_rehearsal.py [--duration 120] [--plot runs/radiation.png]

Rows: the default sea (Hs 1 m, Tp 8 s full scale) and Hs 2 m, each with `radiation:
constant` (today's default: A, B at 3.88 rad/s and the line wrench moved to O with G fixed),
`constant` with G moved with the body (the wrench transfer the memory models use), and
`state_space` (add `--convolution` for the reference convolution too). Statistics after the
first 20 s, over the time each run lasted (a run may end on the actuator's interlock: the
`end` column says). About 3 s of wall time per 120 s row (30 s for a convolution row).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rths_nodes.config import load_config  # noqa: E402
from rths_nodes.engine import Engine  # noqa: E402

SETTLE = 20.0                                  # [s] lab
# `constant` through the general kernel (G moved with the body), its drag negligible
ROTATED_G = {'viscous.drag_coefficient': [1e-12, 0, 0, 0, 0, 0],
             'viscous.characteristic_area': [1e-12, 0, 0, 0, 0, 0]}


def run(config_files, hs_full: float, variant: str, duration: float) -> dict:
    """One engine run; returns its time series and statistics."""
    body = {'radiation': 'constant' if variant.startswith('constant') else variant,
            'waves.significant_height': hs_full / 12.0}
    if variant == 'constant, G rotated':
        body.update(ROTATED_G)
    config = load_config(config_files, overrides={'clock': {'duration': duration},
                                                  'wec_body': body})
    engine = Engine(config, None, tempfile.mkdtemp(prefix='rths_radiation_'), trace=True)
    result = engine.run()
    positions, tension = engine.trace.position, engine.trace.f_out
    froude = config.froude()
    dt = config.schedule().dt_con
    x, f = np.array(positions), np.array(tension) * froude.factor('force') / 1e3
    t = np.arange(len(x)) * dt
    keep = t >= SETTLE
    return {'t': t, 'x': x, 'tension': f, 'end': result.end_reason, 'lasted': len(x) * dt,
            'rtf': len(x) * dt / result.wall_time,
            'heave_std': 1e3 * x[keep, 2].std(), 'pitch_max': np.degrees(np.abs(x[keep, 4]).max()),
            'pitch_std': np.degrees(x[keep, 4].std()), 'tension_min': f[keep].min(),
            'tension_max': f[keep].max()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', action='append', help='parameter files (default: config/'
                        'default.yaml), later ones override earlier ones')
    parser.add_argument('--duration', type=float, default=120.0, help='lab time per run [s]')
    parser.add_argument('--convolution', action='store_true', help='add convolution rows')
    parser.add_argument('--plot', help='write a plot of heave, pitch and tension here (PNG)')
    args = parser.parse_args(argv)
    if args.duration <= SETTLE:
        parser.error(f'--duration must exceed the {SETTLE:g} s settling time')
    variants = ['constant', 'constant, G rotated', 'state_space']
    if args.convolution:
        variants.append('convolution')
    rows = {}
    print('| sea | radiation | end | heave std [mm] | pitch max / std [deg] | '
          'tension [kN, full] | engine RTF |')
    print('|---|---|---|---|---|---|---|')
    for hs in (1.0, 2.0):
        for variant in variants:
            r = rows[hs, variant] = run(args.config, hs, variant, args.duration)
            end = 'completed' if r['end'] == 'completed' else \
                f"{r['end'].split(':')[0]} at {r['lasted']:.1f} s"
            print(f"| Hs {hs:g} m | {variant} | {end} | {r['heave_std']:.2f} | "
                  f"{r['pitch_max']:.1f} / {r['pitch_std']:.1f} | "
                  f"{r['tension_min']:.0f}-{r['tension_max']:.0f} | {r['rtf']:.1f}x |",
                  flush=True)
    if args.plot:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
        for col, hs in enumerate((1.0, 2.0)):
            for variant in variants:
                r = rows[hs, variant]
                axes[0, col].plot(r['t'], 1e3 * r['x'][:, 2], lw=0.7, label=variant)
                axes[1, col].plot(r['t'], np.degrees(r['x'][:, 4]), lw=0.7, label=variant)
                axes[2, col].plot(r['t'], r['tension'], lw=0.7, label=variant)
            axes[0, col].set_title(f'Hs {hs:g} m (full scale)')
            axes[2, col].set_xlabel('lab time [s]')
        for row, label in enumerate(('heave [mm, lab]', 'pitch [deg]', 'tension [kN, full]')):
            axes[row, 0].set_ylabel(label)
        axes[0, 0].legend(fontsize=8)
        fig.tight_layout()
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=110)
        print(f'plot: {args.plot}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
