"""`rths sysid bench | ramp | fit` end to end on a small virtual bench."""
import json

import pytest
import yaml

from rths_nodes.cli import main
from rths_nodes.command_paths import PROJECT_ROOT as ROOT
from rths_nodes.sysid.report import load_actuator_yaml


@pytest.fixture(scope='module')
def bench_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('bench')
    assert main(['sysid', 'bench', '--out', str(out), '--f0', '0.1', '--realizations', '2',
                 '--periods', '2', '--sample-rate', '500', '--ramp-duration', '30',
                 '--format', 'both', '--seed', '3']) == 0
    return out


def test_bench_writes_csv_and_mcap(bench_dir):
    names = sorted(p.name for p in bench_dir.iterdir())
    assert names == ['multisine_r1.csv', 'multisine_r1.mcap', 'multisine_r2.csv',
                     'multisine_r2.mcap', 'ramp.csv', 'ramp.mcap']


def test_ramp_command(bench_dir, tmp_path, capsys):
    assert main(['sysid', 'ramp', str(bench_dir / 'ramp.csv'), '--out', str(tmp_path)]) == 0
    assert 'k = 250' in capsys.readouterr().out
    report = json.loads((tmp_path / 'ramp_report.json').read_text())
    assert report['ramp_fits'][0]['k'] == pytest.approx(2.501e4, rel=0.01)
    assert (tmp_path / 'ramp_force_deformation.png').stat().st_size > 10000


def test_fit_command_outputs(bench_dir, tmp_path, capsys):
    out = tmp_path / 'fit'
    rc = main(['sysid', 'fit', str(bench_dir / 'multisine_r1.mcap'),
               str(bench_dir / 'multisine_r2.csv'), '--model', 'config/actuator.yaml',
               '--ramp', str(bench_dir / 'ramp.csv'), '--out', str(out), '--grid-points', '3',
               '--no-progress'])
    assert rc == 0
    text = capsys.readouterr().out
    assert 'Cable effective stiffness k_cable' in text and 'validation' in text
    ident = yaml.safe_load((out / 'actuator_identified.yaml').read_text())
    nominal = yaml.safe_load(open('config/actuator.yaml').read())
    assert set(ident) == set(nominal) == {'actuator'}
    assert set(ident['actuator']) == {'ros__parameters'}
    assert set(ident['actuator']['ros__parameters']) == set(nominal['actuator']['ros__parameters'])
    assert set(ident['actuator']['ros__parameters']['motor']) == set(
        nominal['actuator']['ros__parameters']['motor'])
    params = load_actuator_yaml(str(out / 'actuator_identified.yaml'))
    assert params.coulomb_friction == pytest.approx(0.401, rel=0.05)
    report = json.loads((out / 'sysid_report.json').read_text())
    assert report['validation_metrics'][0]['rmse'] < 1.55
    stiff = report['stiffness_dynamic_vs_static']
    assert stiff['ratio'] == pytest.approx(369282.43 / 2.501e4, rel=0.05)
    assert stiff['se_ratio'] > 0
    assert 'motor_stiffness' in report['identifiability']['flagged']
    assert (out / 'fit_trajectory.png').stat().st_size > 10000
    assert (out / 'ramp_force_deformation.png').exists()
    # the identified file layers over the run configuration unchanged and runs the actuator
    from rths_nodes.actuator import Actuator
    from rths_nodes.config import CONFIG_DIR, load_config
    config = load_config([CONFIG_DIR / 'default.yaml', out / 'actuator_identified.yaml'])
    assert config.node('actuator')['motor.coulomb_friction'] == params.coulomb_friction
    Actuator.from_config(config).step(0, 230.0, [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])


def test_fit_refuses_bad_file(tmp_path, capsys):
    bad = tmp_path / 'bad.csv'
    bad.write_text('t,tau_in\n0,1\n0.001,1\n0.002,1\n')
    assert main(['sysid', 'fit', str(bad), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert 'bad.csv' in err and "column 'f_out'" in err and 'row 1' in err
    assert not (tmp_path / 'o').exists()


def test_fit_refuses_too_short(bench_dir, tmp_path, capsys):
    short = tmp_path / 'short.csv'
    lines = (bench_dir / 'multisine_r1.csv').read_text().splitlines()[:400]
    short.write_text('\n'.join(lines) + '\n')
    assert main(['sysid', 'fit', str(short), '--out', str(tmp_path / 'o')]) == 2
    assert 'short.csv' in capsys.readouterr().err


def test_the_readmes_model_path_works_from_another_directory(bench_dir, tmp_path, capsys,
                                                             monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(['sysid', 'ramp', str(bench_dir / 'ramp.csv'),
                 '--model', 'config/actuator.yaml']) == 0
    assert main(['sysid', 'ramp', str(bench_dir / 'ramp.csv'), '--model', 'nowhere.yaml']) == 2
    assert capsys.readouterr().err.strip().endswith('--model nowhere.yaml: no such file (nor '
                                                    f'in {ROOT})')


def test_an_output_folder_in_use_is_refused_unless_forced(bench_dir, tmp_path, capsys):
    (tmp_path / 'keep.txt').write_text('mine')
    args = ['sysid', 'ramp', str(bench_dir / 'ramp.csv'), '--out', str(tmp_path)]
    assert main(args) == 2
    assert 'exists and is not empty; pass --force' in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['keep.txt']
    assert main(args + ['--force']) == 0
    assert (tmp_path / 'keep.txt').read_text() == 'mine'


def test_a_cut_rig_recording_is_read_to_its_prefix_with_the_shared_warning(tmp_path, capsys):
    run = tmp_path / 'run.mcap'
    assert main(['run', '--duration', '2', '--out', str(run)]) == 0
    data = run.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    capsys.readouterr()
    with pytest.warns(UserWarning, match='recording ends early'):
        from rths_nodes.bench_io import read_bench_recording
        rec = read_bench_recording(str(cut))
    assert 0.5 < rec.duration < 1.5        # the readable prefix of a 2 s run
