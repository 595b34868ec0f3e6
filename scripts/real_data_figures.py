#!/usr/bin/env python3
"""Before/after held-out figures of `rths diagnose` on every public real recording in data/.

  EMPS       estimation DATA_EMPS.mat, held out DATA_EMPS_PULSES.mat (models/emps.yaml)
  HSM150     estimation idf_pos_0.06_1.mat, held out idf_pos_0.065_1.mat (models/hsm150.yaml)
  Silverbox  estimation multisine period 0, held out period 1 of SNLS80mV.mat
             (models/silverbox.yaml; `rths_nodes.validation.real_sets`)

Per set: the verdict, the findings, the held-out RMSE of the primary output with the nominal
model as given, after the diagnosis' calibration of the nominal (baseline) and after the
mechanisms it added (final), and the final over the noise floor.  Prints a Markdown table.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from rths_nodes.data_files import data_file  # noqa: E402
from rths_nodes.diagnosis.families import load_model  # noqa: E402
from rths_nodes.diagnosis.selection import diagnose  # noqa: E402
from rths_nodes.validation.real_sets import write_silverbox  # noqa: E402

MODELS = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'rths_nodes',
                      'diagnosis', 'models')


def sets(tmp: str, silverbox_samples: int | None):
    yield ('EMPS', 'emps.yaml', [data_file('emps', 'DATA_EMPS.mat')],
           [data_file('emps', 'DATA_EMPS_PULSES.mat')])
    yield ('HSM150', 'hsm150.yaml', [data_file('hsm150_servo', 'idf_pos_0.06_1.mat')],
           [data_file('hsm150_servo', 'idf_pos_0.065_1.mat')])
    est, val = write_silverbox(tmp, (0, 1), silverbox_samples)
    yield 'Silverbox', 'silverbox.yaml', [est], [val]


def figures(name, model, est, val) -> dict:
    family = load_model(os.path.join(MODELS, model))
    t0 = time.perf_counter()
    r = diagnose(family, [family.load(str(p)) for p in est],
                 [family.load(str(p)) for p in val])['report']
    out = family.primary
    b = r['baseline']
    return {'set': name, 'output': out, 'unit': r['units'].get(out, ''),
            'verdict': r['verdict'], 'found': [f['mechanism'] for f in r['findings']],
            'held': [k for k, h in b['held_at_model_value'].items() if not h['released_with']],
            'as_given': b['validation_rmse_nominal_as_given'][out],
            'calibrated': b['validation_rmse'][out],
            'final': r['final']['validation_rmse'][out], 'floor': r['noise_floor_primary'],
            'seconds': time.perf_counter() - t0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--silverbox-samples', type=int, default=None,
                        help='cut each Silverbox period to this many samples (default whole)')
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, model, est, val in sets(tmp, args.silverbox_samples):
            rows.append(figures(name, model, est, val))
    print('| real set | output | verdict | findings | held-out RMSE: nominal as given → '
          'calibrated → final | final ÷ floor | time |')
    print('|---|---|---|---|---|---|---|')
    for x in rows:
        print(f'| {x["set"]} | {x["output"]} [{x["unit"]}] | {x["verdict"]} | '
              f'{", ".join(x["found"]) or "—"}'
              f'{"; held at the model value: " + ", ".join(x["held"]) if x["held"] else ""} | '
              f'{x["as_given"]:.4g} → {x["calibrated"]:.4g} '
              f'→ {x["final"]:.4g} | {x["final"] / x["floor"]:.2f} (floor {x["floor"]:.3g}) | '
              f'{x["seconds"]:.0f} s |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
