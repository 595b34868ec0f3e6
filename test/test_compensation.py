"""The compensation of the motion tracker's delay (controller.velocity_lead in the actuator,
rate_transition.motion_lead towards the host) and a stiffer force loop (config/
compensated.yaml) bring the hybrid run close to the reference solution (docs/
fidelity_study.md measures the whole table)."""
import pytest

from conftest import ROOT, config_with
from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.reference import ReferenceSolution
from rths_nodes.run_metrics import accuracy


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    base = tmp_path_factory.mktemp('compensation')
    ReferenceSolution(config_with(clock={'duration': 20.0}), base / 'ref.mcap', 1,
                      base / 'md').run()
    return base


def against_reference(base, name, actuator=None, layers=()):
    run = base / f'{name}.mcap'
    config = load_config([ROOT / 'config' / 'default.yaml', *layers],
                         overrides={'clock': {'duration': 20.0}, 'actuator': actuator or {}})
    Engine(config, run, base / name).run()
    return accuracy(run, base / 'ref.mcap')


def test_the_compensated_loop_tracks_the_reference_much_closer(reference):
    plain = against_reference(reference, 'plain', {})
    compensated = against_reference(reference, 'compensated',
                                    {'controller.feedback_gain': 8.0,
                                     'controller.velocity_lead': 0.010})
    heave = [r['against_reference']['heave']['j2_nrms_percent'] for r in (plain, compensated)]
    tension = [r['against_reference']['tension_full']['j2_nrms_percent']
               for r in (plain, compensated)]
    force = [r['force_tracking']['true']['j2_nrms_percent'] for r in (plain, compensated)]
    assert heave[0] > 10 and heave[1] < 4          # measured 15.5 -> 2.5 %
    assert tension[0] > 12 and tension[1] < 7      # 17.0 -> 5.2 %
    assert force[1] < 0.6 * force[0]               # 8.7 -> 4.3 %


def test_the_lab_settings_reach_the_accuracy_targets(reference):
    """config/compensated.yaml against the reference: tension J2 <= 2 % and force J2 <= 3 %
    with the load cell's 0.27 N noise; J1 within 2 ms (measured 1.96 %, 2.92 %, -0.02 ms;
    heave 0.56 %)."""
    lab = against_reference(reference, 'lab', layers=[ROOT / 'config' / 'compensated.yaml'])
    force = lab['force_tracking']['true']
    ref = lab['against_reference']
    assert ref['tension_full']['j2_nrms_percent'] <= 2.0
    assert ref['heave']['j2_nrms_percent'] <= 1.0
    assert force['j2_nrms_percent'] <= 3.0 and abs(force['j1_delay_ms']) <= 2.0
