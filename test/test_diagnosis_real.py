"""Proof on real recordings (data/, see data/README.md): EMPS and HSM150."""
from __future__ import annotations

import os

import numpy as np
import pytest

from rths_nodes.data_files import DATA_DIR
from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.selection import diagnose

DATA = str(DATA_DIR)
MODELS = os.path.join(os.path.dirname(__file__), '..', 'rths_nodes', 'diagnosis', 'models')
EMPS = os.path.join(DATA, 'emps')
HSM = os.path.join(DATA, 'hsm150_servo')


def test_emps_finds_coulomb_friction():
    family = load_model(os.path.join(MODELS, 'emps.yaml'))
    assert family.nominal['coulomb'] is None          # left out of the nominal
    result = diagnose(family, [family.load(os.path.join(EMPS, 'DATA_EMPS.mat'))],
                      [family.load(os.path.join(EMPS, 'DATA_EMPS_PULSES.mat'))])
    r = result['report']
    # Coulomb friction is found and improves the held-out fit, but the residual stays above
    # the floor: the honest verdict is `unexplained`, with the black-box share reported
    assert r['verdict'] == 'unexplained'
    assert r['unexplained']['black_box']['outputs']['force']['held_out_share'] >= 0.0
    print(f'\nEMPS final held-out residual / floor {r["final"]["residual_over_floor"]}')
    first = r['findings'][0]
    assert first['mechanism'] == 'coulomb_friction'
    fc = first['parameters']['coefficient']['value']
    print(f'\nEMPS: F_c = {fc:.2f} N (published 20.4 N); held-out RMSE '
          f'{first["validation_rmse_before"]["force"]:.2f} → '
          f'{first["validation_rmse_after"]["force"]:.2f} N')
    assert abs(fc - 20.4) <= 0.25 * 20.4
    assert first['validation_rmse_after']['force'] < 0.8 * first['validation_rmse_before']['force']
    assert r['final']['validation_rmse']['force'] < r['baseline']['validation_rmse']['force']


def _steady(v: np.ndarray, dt: float, seconds: float = 2.0) -> float:
    return float(np.mean(v[-int(seconds / dt):]))


@pytest.mark.parametrize('fit_on, check_on', [('idf_pos_0.06_1.mat', 'idf_pos_0.065_1.mat'),
                                              ('idf_pos_0.065_1.mat', 'idf_pos_0.06_1.mat')])
def test_hsm150_steady_speed_on_unseen_run(fit_on, check_on):
    family = load_model(os.path.join(MODELS, 'hsm150.yaml'))
    train = family.load(os.path.join(HSM, fit_on))
    unseen = family.load(os.path.join(HSM, check_on))
    measured = _steady(unseen.measured['velocity'], unseen.dt)
    catalog = _steady(family.predict(unseen, family.nominal, {}).outputs['velocity'], unseen.dt)
    assert catalog > 2.5 * measured                      # the catalog model is far off
    result = diagnose(family, [train], [unseen])
    r = result['report']
    assert r['verdict'] == 'unexplained'        # modelled, but not down to the floor
    assert r['findings'] and r['unexplained']['black_box'] is not None
    # a torque step is no periodic excitation: the floor is not a spread between "periods"
    # (held torque repeats at every lag: 624 periods of 16 samples gave a floor 37x the smooth
    # fit's and a residual "0.77x" it), and the residual is far above the floor
    for floor in r['noise_floor'].values():
        assert 'repeated periods' not in floor['method'], floor
    assert r['final']['residual_over_floor']['velocity'] > 10
    found = {f['mechanism'] for f in r['findings']}
    assert found & {'coulomb_friction', 'offset', 'viscous_friction'}
    final = r['final_model']
    sim = _steady(family.predict(unseen, final['nominal'], final['mechanisms'])
                  .outputs['velocity'], unseen.dt)
    err = abs(sim - measured) / measured
    print(f'\nHSM150 fit on {fit_on}, unseen {check_on}: measured {measured:.1f} rad/s, '
          f'catalog {catalog:.1f}, diagnosed {sim:.1f} ({100 * err:.1f} %), found {sorted(found)}')
    assert err < 0.20
    # one torque sign only: Coulomb friction and an offset cannot be told apart; say so
    names = {f['mechanism'] for f in r['findings']} | {
        c['mechanism'] for f in r['findings'] for c in f['confusable_with']}
    assert {'coulomb_friction', 'offset'} <= names
