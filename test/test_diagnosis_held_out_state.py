"""A held-out slice of one recording is predicted with the model's internal states carried
into it (`ModelFamily.predict`), not from a fresh start at the cut.

The case: the concealed generator's strong Maxwell arm (k_2 80 kN/m, τ_v 0.5 s) on the fixed
carriage.  Its arm stretch e_v is a state the outputs do not show; started afresh at the cut
(relaxed, e_v = e), its transient over the first second of the held-out period put θ at 4×
its noise floor there, and the diagnosis called a correctly identified model `unexplained`
(θ 2.1× floor over the period)."""
import numpy as np
import pytest

from conftest import ROOT
from rths_nodes.diagnosis import selection
from rths_nodes.diagnosis.concealed import MAGNITUDES, NOISE, Case, write_case
from rths_nodes.diagnosis.families import load_model

STRONG = {'cable_viscoelastic': MAGNITUDES['cable_viscoelastic'][1]}


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    family = load_model(str(ROOT / 'config' / 'actuator.yaml'))
    path = write_case(Case('maxwell-fixed', STRONG), str(tmp_path_factory.mktemp('maxwell')))
    return family, family.load(path)


def test_a_slice_is_predicted_as_the_whole_recording_cut(recording):
    family, whole = recording
    split = selection.split_data(family, [whole], None)
    held_out = split.validation[0]
    start = len(whole) - len(held_out)
    assert held_out.preceded_by[1] == start > 0
    assert split.estimation[0].preceded_by is None            # it starts at the record's start
    cut = family.predict(held_out, family.nominal, STRONG).outputs
    full = family.predict(whole, family.nominal, STRONG).outputs
    for name in whole.measured:
        np.testing.assert_array_equal(cut[name], full[name][start:])


def test_the_true_model_meets_the_held_out_data_at_the_noise_floor_from_the_cut_on(recording):
    family, whole = recording
    held_out = selection.split_data(family, [whole], None).validation[0]
    first = int(1.0 / held_out.dt)                           # the first second after the cut
    carried = family.predict(held_out, family.nominal, STRONG).outputs['theta']
    fresh = family.simulate(held_out, family.nominal, STRONG).outputs['theta']

    def rms_over_noise(model):
        return float(np.sqrt(np.mean((held_out.measured['theta'][:first] - model[:first]) ** 2))
                     / NOISE['theta'])
    assert rms_over_noise(carried) < 1.15
    assert rms_over_noise(fresh) > 2.0           # what a fresh start at the cut gave
