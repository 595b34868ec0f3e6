"""The actuator's compensation of the motion tracker's delay (controller.velocity_lead) and a
stiffer force loop bring the hybrid run closer to the reference solution (docs/
fidelity_study.md measures the whole table)."""
import pytest

from conftest import config_with
from rths_nodes.engine import Engine
from rths_nodes.reference import ReferenceSolution
from rths_nodes.run_metrics import accuracy


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    base = tmp_path_factory.mktemp('compensation')
    ReferenceSolution(config_with(clock={'duration': 20.0}), base / 'ref.mcap', 1,
                      base / 'md').run()
    return base


def against_reference(base, name, actuator):
    run = base / f'{name}.mcap'
    Engine(config_with(clock={'duration': 20.0}, actuator=actuator), run, base / name).run()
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
