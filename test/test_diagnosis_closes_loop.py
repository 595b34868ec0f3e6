"""The diagnosis closes the loop (issue #10, point 6): the rig's actuator has friction its
nominal model lacks (Stribeck, concealed from the controller); the bench protocol is run on
that actuator, `rths diagnose` finds the missing physics, its feedforward.yaml gives the
controller the improved model, and force tracking in the hybrid run improves measurably.
The diagnosis is asked about friction laws only (`--candidates`), as a lab that suspects its
winch's friction would, to keep the test short.

Measured (20 s, default case, Stribeck τ_s 1.5 N m, v_s 0.3 rad/s in the plant; bench of two
realisations of two multisine periods at 500 Hz with the carriage driven; three periods found
the same τ_s and v_s to 0.1 % in 185 s of diagnosis against 111 s): force J2 8.83 %
with a nominal plant; 17.70 % with the concealed friction and the nominal model in the
feed-forward; 10.99 % with the diagnosed model (τ_s 1.502 N m, v_s 0.300 rad/s, and b, τ_c
and the inertia back at the plant's values within 0.6 %), the same as with the true model.
On a fixed-carriage bench the drum only creeps, below v_s: Stribeck is named with v_s
0.023 rad/s, which that bench cannot determine, and J2 falls only to 15.86 %."""
import subprocess
import sys

import yaml
from conftest import ROOT

from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.run_metrics import accuracy

CONCEALED = {'stribeck_friction': {'tau_s': 1.5, 'v_s': 0.3}}
# the tanh law (regularised_friction) left out: its stiff law takes 25 substeps per sample,
# 40 of this test's 124 s; test_truth_plant names it on a plant that has it
FRICTION_LAWS = ('stribeck_friction', 'quadratic_friction')
PLANT_KEYS = {f'mechanisms.{m}.{k}': v for m, p in CONCEALED.items() for k, v in p.items()}


def rths(*args):
    done = subprocess.run([sys.executable, '-m', 'rths_nodes.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def force_j2(tmp_path, name, layers=()):
    run = tmp_path / f'{name}.mcap'
    config = load_config([ROOT / 'config' / 'default.yaml', *layers],
                         overrides={'clock': {'duration': 20.0},
                                    'actuator': {**PLANT_KEYS,
                                                 'controller.feedforward_model': 'given'}})
    Engine(config, run, tmp_path / f'md_{name}').run()
    return accuracy(run)['force_tracking']['true']['j2_nrms_percent']


def test_a_diagnosed_model_in_the_feedforward_improves_force_tracking(tmp_path):
    plant = yaml.safe_load((ROOT / 'config' / 'actuator.yaml').read_text())
    plant['actuator']['ros__parameters']['mechanisms'] = CONCEALED
    (tmp_path / 'plant.yaml').write_text(yaml.safe_dump(plant))
    # the carriage driven as the line drives the drum in the rig (25 mm at 0.5 Hz turns the
    # drum at up to 0.69 rad/s; the rig's reaches 1 rad/s): with the carriage fixed the drum
    # only creeps, and the breakaway speed v_s is not determined
    rths('sysid', 'bench', '--model', tmp_path / 'plant.yaml', '--protocol', 'multisine',
         '--realizations', 2, '--periods', 2, '--sample-rate', 500, '--z-amplitude', 0.025,
         '--out', tmp_path / 'bench')
    said = rths('diagnose', *sorted((tmp_path / 'bench').glob('multisine_r*.csv')),
                '--model', ROOT / 'config' / 'actuator.yaml', '--out', tmp_path / 'diag',
                '--candidates', *FRICTION_LAWS, '--no-plots')
    assert 'stribeck_friction' in said, said
    feedforward = tmp_path / 'diag' / 'feedforward.yaml'
    given = yaml.safe_load(feedforward.read_text())['actuator']['ros__parameters']
    assert given['controller'] == {'model_feedforward': True, 'feedforward_model': 'given'}
    found = given['feedforward']['mechanisms']['stribeck_friction']
    assert abs(found['tau_s'] / CONCEALED['stribeck_friction']['tau_s'] - 1) < 0.05, found
    assert abs(found['v_s'] / CONCEALED['stribeck_friction']['v_s'] - 1) < 0.1, found
    before = force_j2(tmp_path, 'before')
    after = force_j2(tmp_path, 'after', [feedforward])
    assert after < 0.85 * before, (before, after)
