"""Proof on a third real recording (data/silverbox, see data/README.md): the Silverbox, an
electronic mass-spring-damper with a hardening spring k(y) = a + b·y² (Wigren & Schoukens),
resonance near 69 Hz at 610 Hz sampling.  The nominal model is linear; the documented
nonlinearity must be found and improve the held-out fit."""
from __future__ import annotations

import os

import numpy as np

from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.selection import diagnose
from rths_nodes.validation.real_sets import (SILVERBOX_FS, silverbox_blocks, silverbox_signals,
                                             write_silverbox)

MODELS = os.path.join(os.path.dirname(__file__), '..', 'rths_nodes', 'diagnosis', 'models')


def test_silverbox_blocks_found_in_the_data():
    """Ten multisine periods of 8 192 samples, each after a rest stretch, follow the arrow."""
    v1, v2 = silverbox_signals()
    assert v1.size == v2.size == 131072
    blocks = silverbox_blocks(v1)
    assert len(blocks) == 10
    assert blocks[0][0] > 40000 and all(8192 <= b - a < 8700 for a, b in blocks)
    for a, _ in blocks:       # each starts at the end of a rest: the ringing has nearly decayed
        assert abs(v1[a] - np.median(v1[-2000:])) < 0.003
        assert abs(v2[a] - np.median(v2[-2000:])) < 0.1 * np.std(v2[a:a + 8192])


def test_silverbox_hardening_spring_found(tmp_path):
    family = load_model(os.path.join(MODELS, 'silverbox.yaml'))
    est, val = (family.load(p) for p in write_silverbox(str(tmp_path), (0, 1), samples=4000))
    assert abs(est.dt - 1 / SILVERBOX_FS) < 1e-12
    r = diagnose(family, [est], [val])['report']
    found = [f['mechanism'] for f in r['findings']]
    before = r['baseline']['validation_rmse']['position']
    after = r['final']['validation_rmse']['position']
    floor = r['noise_floor_primary']
    print(f'\nSilverbox: verdict {r["verdict"]}, found {found}; held-out RMSE {1e3 * before:.2f} '
          f'→ {1e3 * after:.2f} mV (floor {1e3 * floor:.3f} mV)')
    assert 'stiffness_hardening' in found                   # the documented nonlinearity
    k3 = next(f for f in r['findings'] if f['mechanism'] == 'stiffness_hardening')
    assert k3['parameters']['k3']['value'] > 0               # hardening, not softening
    assert after < 0.5 * before
    # the residual stays well above the floor: the report must not call the model adequate
    assert after > 3 * floor and r['verdict'] != 'adequate'
