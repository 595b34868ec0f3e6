"""Invalid configurations are refused before anything starts, naming the key."""
import subprocess
from pathlib import Path

import pytest
import yaml

from rths_nodes.config import CONFIG_DIR, ConfigError, load_config

ROOT = Path(__file__).resolve().parent.parent


def write_variant(tmp_path, edit):
    data = yaml.safe_load((CONFIG_DIR / 'default.yaml').read_text())
    edit(data)
    path = tmp_path / 'variant.yaml'
    path.write_text(yaml.safe_dump(data))
    # relative file names in the default config resolve against config/
    for name in ('cylinder_excitation.csv', 'tether.moordyn.txt'):
        (tmp_path / name).write_bytes((CONFIG_DIR / name).read_bytes())
    return path


def params(data, node):
    return data[node]['ros__parameters']


@pytest.mark.parametrize('edit, message', [
    (lambda d: params(d, 'actuator')['motor'].update(inertai=1.0),
     'unknown key actuator.motor.inertai'),
    (lambda d: params(d, 'actuator')['motor'].pop('inertia'), 'missing key actuator.motor.inertia'),
    (lambda d: params(d, 'actuator')['motor'].update(inertia=-0.04),
     'actuator.motor.inertia = -0.04 must be > 0'),
    (lambda d: params(d, 'wec_body').update(mass='heavy'), 'wec_body.mass'),
    (lambda d: params(d, '/**').update(host_latency_steps=-1), 'host_latency_steps'),
    (lambda d: params(d, 'wec_body').update(mass=300.0), 'no net buoyancy'),
    (lambda d: params(d, '/**').update(mode='fast'), "/**.mode = 'fast'"),
    (lambda d: params(d, 'mooring').update(input_file='missing.txt'), 'mooring.input_file'),
    (lambda d: params(d, 'wec_body').update(added_mass=[1.0, 2.0]), 'wec_body.added_mass'),
    (lambda d: d.pop('recorder'), "missing section 'recorder'"),
])
def test_bad_configuration_names_the_key(tmp_path, edit, message):
    path = write_variant(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_config([path])
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_layered_files_override_key_by_key(tmp_path):
    extra = tmp_path / 'actuator.yaml'
    extra.write_text('actuator:\n  ros__parameters:\n    motor:\n      inertia: 0.05\n')
    config = load_config([CONFIG_DIR / 'default.yaml', extra])
    assert config.node('actuator')['motor.inertia'] == 0.05
    assert config.node('actuator')['motor.pulley_radius'] == 0.1143


def test_the_identified_actuator_file_layers_unchanged():
    config = load_config([CONFIG_DIR / 'default.yaml', CONFIG_DIR / 'actuator.yaml'])
    assert config.node('actuator')['motor.cable_stiffness'] == 369282.43


def test_the_launcher_refuses_before_any_node_starts(tmp_path):
    path = write_variant(tmp_path, lambda d: params(d, 'actuator')['limits'].update(
        torque_limit=0.0))
    out = tmp_path / 'run.mcap'
    proc = subprocess.run(['bash', str(ROOT / 'scripts' / 'rths_launch.sh'), '--config',
                           str(path), '--duration', '1', '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert 'actuator.limits.torque_limit' in proc.stderr
    assert not out.exists()
    assert not any(p.suffix == '.log' for p in tmp_path.rglob('*'))
