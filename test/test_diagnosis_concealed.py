"""Proof on concealed effects: the diagnosis runs blind on truth-plant bench recordings.

Reduced set (strong magnitudes, one seed per mechanism, four nulls, one two-effect case) so the
suite stays short; the FULL SWEEP (near-limit magnitudes, three seeds, both carriages, pairs)
is scripts/concealed_effects_table.py.
"""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'scripts'))

from concealed_effects_table import quick_cases, run_case, table  # noqa: E402

CASES = {c.name: c for c in quick_cases()}
_RESULTS: dict[str, dict] = {}


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    directory = str(tmp_path_factory.mktemp('concealed'))
    yield lambda name: _RESULTS.setdefault(name, run_case((CASES[name], directory)))
    if _RESULTS:
        print('\n' + table(list(_RESULTS.values())))


@pytest.mark.parametrize('name', [n for n in CASES if n.startswith('null')])
def test_null_cases_are_adequate(results, name):
    r = results(name)
    assert r['verdict'] == 'adequate', r
    assert r['found'] == []
    assert 0.9 < r['rmse_over_floor'] < 1.1


@pytest.mark.parametrize('name', [n for n in CASES if not n.startswith('null')])
def test_hidden_effect_is_found_and_modelled(results, name):
    r = results(name)
    hidden = CASES[name].hidden
    assert r['verdict'] == 'missing_physics'
    for mech, truth in hidden.items():
        assert mech in r['found'], r
        for key, value in truth.items():
            got = r['parameters'][mech][key]
            if (mech, key) == ('stribeck_friction', 'v_s'):
                # weakly identifiable: only the few samples near reversals carry it
                assert value / 2 <= got <= 2 * value, (mech, key, got, value)
                continue
            # well-above-limit effects: parameters recovered within 40 %
            assert abs(got - value) <= 0.4 * abs(value), (mech, key, got, value)
    assert set(r['found']) == set(hidden), r   # no extra term
    assert r['rmse_over_floor'] < 1.5


def test_multi_file_held_out_accepts_cable_damping(tmp_path):
    """Two estimation recordings and one held-out recording (three phase realisations): the
    held-out test must confirm what the estimation data show (a t-test over blocks did not:
    a few blocks dominate the improvement)."""
    from rths_nodes.diagnosis.concealed import Case, MAGNITUDES, write_case
    from rths_nodes.diagnosis.families import load_model
    from rths_nodes.diagnosis.selection import diagnose
    family = load_model(os.path.join(os.path.dirname(__file__), '..', 'config', 'actuator.yaml'))
    hidden = {'cable_damping': MAGNITUDES['cable_damping'][1]}
    data = [family.load(write_case(Case(f'realisation{i}', hidden, False, 10 + i),
                                   str(tmp_path))) for i in range(3)]
    r = diagnose(family, data[:2], data[2:])['report']
    assert [f['mechanism'] for f in r['findings']] == ['cable_damping']
    f = r['findings'][0]
    assert f['evidence']['held_out_p'] < 0.01
    assert abs(f['parameters']['coefficient']['value'] - 20000.0) < 0.1 * 20000.0
    assert r['final']['validation_rmse']['f_out'] < 1.2 * r['noise_floor_primary']
