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
    assert tension[0] > 12 and tension[1] < 7      # 17.1 -> 5.2 %
    assert force[1] < 0.6 * force[0]               # 8.8 -> 4.3 %


def test_the_lab_settings_reach_the_accuracy_targets(reference):
    """config/compensated.yaml against the reference, issue 10's targets: force J2 <= 3 %
    with the load cell's 0.27 N noise and <= 2 % without it, J1 within 2 ms, tension J2 <= 2 %
    (measured 2.55 %, 1.92 %, 0.01 ms, 1.64 %); heave within 1 % (0.65 %)."""
    layers = [ROOT / 'config' / 'compensated.yaml']
    lab = against_reference(reference, 'lab', layers=layers)
    force = lab['force_tracking']['true']
    ref = lab['against_reference']
    assert ref['tension_full']['j2_nrms_percent'] <= 2.0
    assert ref['heave']['j2_nrms_percent'] <= 1.0
    assert force['j2_nrms_percent'] <= 3.0 and abs(force['j1_delay_ms']) <= 2.0
    quiet = against_reference(reference, 'lab_quiet', {'load_cell_noise': 0.0}, layers)
    assert quiet['force_tracking']['true']['j2_nrms_percent'] <= 2.0


def test_the_floor_pulley_is_what_keeps_surge_pitch_and_tension_off(reference):
    """The winch pulls towards a pulley on the flume floor, 4 m below the fairlead, while the
    simulated line is 16.7 m long at lab scale: the rig's lateral line stiffness is T0/4 m
    instead of T0/16.7 m.  A pulley as deep as the line is long takes surge and pitch J2
    from 19.9 / 5.2 % to 1.9 / 2.1 % and the tension from 1.64 to 1.57 %."""
    layers = [ROOT / 'config' / 'compensated.yaml']
    flume = against_reference(reference, 'flume', layers=layers)['against_reference']
    deep = against_reference(reference, 'deep', {'pulley_position': [0.0, 0.0, -17.3]},
                             layers)['against_reference']
    for response in ('surge', 'pitch'):
        assert deep[response]['j2_nrms_percent'] < 0.6 * flume[response]['j2_nrms_percent']
    assert deep['tension_full']['j2_nrms_percent'] < flume['tension_full']['j2_nrms_percent']
