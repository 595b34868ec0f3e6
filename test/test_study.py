"""`rths study`: study files and their points, the tether regenerated for a water depth
(against MoorPy), one engine run per point, on a two-worker LocalCluster against serial runs
of the same points, resume, failing points, and refused study files."""
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from rths_nodes.cli import main
from rths_nodes.config import CONFIG_DIR, load_config
from rths_nodes.moordyn_file import read_moordyn_input
from rths_nodes.study import plan, point, runner, tether

TETHER = CONFIG_DIR / 'tether.moordyn.txt'


def write_study(path, **sections):
    path.write_text(yaml.safe_dump(sections, sort_keys=False))
    return path


def test_a_grid_is_every_combination_in_the_files_order_once_per_seed(tmp_path):
    study = plan.load_study(write_study(
        tmp_path / 's.yaml', seeds=[4, 5],
        grid={'sea.hs': [1, 2.5], 'rate_transition.predictor_order': [1, 2, 3]}))
    assert study.keys == ['sea.hs', 'rate_transition.predictor_order', 'seed']
    assert len(study.assignments) == 12
    assert study.assignments[:3] == [
        {'sea.hs': 1.0, 'rate_transition.predictor_order': 1, 'seed': 4},
        {'sea.hs': 1.0, 'rate_transition.predictor_order': 1, 'seed': 5},
        {'sea.hs': 1.0, 'rate_transition.predictor_order': 2, 'seed': 4}]
    assert study.assignments[-1] == {'sea.hs': 2.5, 'rate_transition.predictor_order': 3,
                                     'seed': 5}


def test_a_full_scale_sea_state_is_froude_scaled_into_the_lab_configuration(tmp_path):
    study = plan.load_study(write_study(tmp_path / 's.yaml',
                                        points=[{'sea.hs': 2.4, 'sea.tp': 12.0 ** 0.5 * 3}]))
    config, files = plan.point_config(study, study.assignments[0])
    waves = config.sections['wec_body']
    assert waves['waves.significant_height'] == pytest.approx(0.2, rel=1e-12)
    assert waves['waves.peak_period'] == pytest.approx(3.0, rel=1e-12)
    assert files['mooring.input_file'] == TETHER.read_bytes()      # no line key: the file as is


def test_a_list_gives_its_points_as_written(tmp_path):
    study = plan.load_study(write_study(
        tmp_path / 's.yaml',
        points=[{'host_latency_steps': 0}, {'seed': 3, 'sea.spectrum': 'regular'}]))
    assert study.assignments == [{'host_latency_steps': 0},
                                 {'seed': 3, 'sea.spectrum': 'regular'}]
    assert study.keys == ['host_latency_steps', 'seed', 'sea.spectrum']


def test_a_latin_hypercube_is_seeded_stratified_and_keeps_integer_keys_integer(tmp_path):
    spec = {'samples': 10, 'seed': 7, 'ranges': {'sea.hs': [0.5, 2.5],
                                                 'rate_transition.predictor_order': [1, 3]}}
    first = plan.load_study(write_study(tmp_path / 'a.yaml', lhs=spec)).assignments
    again = plan.load_study(write_study(tmp_path / 'b.yaml', lhs=spec)).assignments
    other = plan.load_study(write_study(tmp_path / 'c.yaml', lhs={**spec, 'seed': 8})).assignments
    assert first == again and first != other
    hs = np.array([p['sea.hs'] for p in first])
    assert sorted(np.floor((hs - 0.5) / 0.2).astype(int)) == list(range(10))   # one per stratum
    orders = [p['rate_transition.predictor_order'] for p in first]
    assert all(isinstance(o, int) and 1 <= o <= 3 for o in orders) and len(set(orders)) == 3


def test_a_point_key_is_the_hash_of_what_it_runs_not_of_how_it_is_written(tmp_path):
    a = plan.prepare(plan.load_study(write_study(tmp_path / 'a.yaml',
                                                 grid={'seed': [1, 2]})))
    b = plan.prepare(plan.load_study(write_study(tmp_path / 'b.yaml',
                                                 points=[{'seed': 2}, {'/**.seed': 1}])))
    assert [p.key for p in a] == [b[1].key, b[0].key]
    assert a[0].key != a[1].key
    c = plan.prepare(plan.load_study(write_study(tmp_path / 'c.yaml', grid={'seed': [1]},
                                                 analysis={'discard': 1.0})))
    assert c[0].key != a[0].key                  # the analysis is part of a point's result


@pytest.mark.parametrize('depth, ea, mass', [(200.0, None, None), (120.0, 1.0e7, None),
                                              (450.0, 4.0e7, 20.0)])
def test_the_regenerated_line_holds_the_design_pretension_in_moorpy(tmp_path, depth, ea, mass):
    moorpy = pytest.importorskip('moorpy')
    pretension = tether.design_pretension_full(load_config())
    text, line = tether.regenerate(TETHER.read_text(), pretension, depth, ea, mass)
    path = tmp_path / 'line.txt'
    path.write_text(text)
    md = read_moordyn_input(path)
    assert md.options['WtrDpth'] == depth
    assert md.points[1]['position'][2] == -depth
    assert md.lines[1]['length'] == pytest.approx(line['unstretched_length'], abs=1e-8)
    if depth == 200.0:        # the template's own depth: the template's length
        assert line['unstretched_length'] == pytest.approx(
            read_moordyn_input(TETHER).lines[1]['length'], rel=1e-7)
    system = moorpy.System(file=str(path))
    system.initialize()
    system.solveEquilibrium()
    assert system.lineList[0].TB == pytest.approx(pretension, rel=0.02)
    assert system.lineList[0].EA == (ea or 2.0e7)


def test_a_line_that_cannot_hold_the_pretension_is_refused():
    with pytest.raises(ValueError, match='more than|cannot hold'):
        tether.regenerate(TETHER.read_text(), 4.0e5, 200.0, None, 5000.0)


BAD_STUDIES = [
    ({'grid': {'wec_body.waves.hs': [1.0]}}, "unknown key 'wec_body.waves.hs'"),
    ({'grid': {'sea.hs': [1.0], 'actuator.controller.feedback_gian': [2.0]}},
     'did you mean actuator.controller.feedback_gain?'),
    ({'grid': {'sea.hs': []}}, 'sea.hs must be a non-empty list'),
    ({'grid': {'sea.hs': ['big']}}, 'sea.hs'),
    ({'grid': {'rate_transition.predictor_order': [4]}}, 'rate_transition.predictor_order'),
    ({'grid': {'sea.gamma': [0.5]}}, 'sea.gamma = 0.5 must be >= 1'),
    ({'points': [{'seed': -1}]}, 'seed = -1 must be >= 0'),
    ({'grid': {'seed': [1]}, 'points': [{'seed': 1}]}, 'exactly one of grid, points, lhs'),
    ({'lhs': {'samples': 4, 'seed': 1, 'ranges': {'sea.hs': [2.0, 1.0]}}},
     'lhs.ranges.sea.hs'),
    ({'lhs': {'samples': 4, 'ranges': {'sea.hs': [1.0, 2.0]}}}, 'lhs.seed'),
    ({'grid': {'seed': [1]}, 'analysis': {'discard': -1}}, 'analysis.discard'),
    ({'grid': {'seed': [1]}, 'fixed': {'clock.duration': 0.0}}, 'clock.duration'),
    ({'grid': {'seed': [1]}, 'fixed': {'sea.hs': 1.0, 'wec_body.waves.significant_height': 0.1}},
     'sea.hs'),
    ({'grid': {'sea.hs': [1.0]}, 'plots': {'heatmaps': [{'metric': 'tension', 'x': 'sea.hs',
                                                        'y': 'seed'}]}}, "unknown metric"),
    ({'grid': {'sea.hs': [1.0]}, 'plots': {'seeds': [{'metric': 'tension_max_full'}]}},
     'needs the seed varied'),
    ({'grid': {'seed': [1]}, 'runs': 3}, "unknown key 'runs'"),
]


@pytest.mark.parametrize('content, names', BAD_STUDIES)
def test_a_bad_study_file_is_refused_in_one_line_naming_the_key(tmp_path, capsys, content,
                                                                names):
    study = write_study(tmp_path / 'bad.yaml', **content)
    out = tmp_path / 'out'
    assert main(['study', str(study), '--out', str(out), '--workers', '0']) == 2
    err = capsys.readouterr().err
    assert err.startswith('rths study: ') and err.count('\n') == 1 and names in err, err
    assert not out.exists()


def test_bad_options_and_outputs_are_refused_before_anything_runs(tmp_path, capsys):
    study = write_study(tmp_path / 's.yaml', grid={'seed': [1]})
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'other.txt').write_text('x')
    for argv, names in ((['--out', str(tmp_path / 'full')], 'not empty'),
                        (['--out', str(tmp_path / 'o'), '--workers', '-1'], '--workers'),
                        (['--out', str(tmp_path / 'o'), '--workers', '2', '--scheduler',
                          'tcp://127.0.0.1:1'], '--scheduler'),
                        (['--out', str(tmp_path / 'o'), '--scheduler', 'tcp://127.0.0.1:1',
                          '--timeout', '1'], 'cannot connect')):
        assert main(['study', str(study), *argv]) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and names in err, err
    assert not (tmp_path / 'o').exists()
    assert main(['study', str(tmp_path / 'none.yaml'), '--out', str(tmp_path / 'o')]) == 2
    assert 'no such file' in capsys.readouterr().err


SHORT = {'clock.duration': 1.0}     # 500 control steps per point


def test_the_table_on_two_dask_workers_equals_serial_runs_of_the_same_points(tmp_path):
    study = write_study(tmp_path / 's.yaml', fixed=SHORT,
                        grid={'sea.hs': [1.0, 2.0], 'line.water_depth': [150.0, 250.0]},
                        plots={'heatmaps': [{'metric': 'tension_std_full', 'x': 'sea.hs',
                                             'y': 'line.water_depth'}]})
    assert main(['study', str(study), '--out', str(tmp_path / 'dask'), '--workers', '2']) == 0
    table = pq.read_table(tmp_path / 'dask' / runner.TABLE)
    points = plan.prepare(plan.load_study(study))
    serial = [point.run_point(p.task)['row'] for p in points]
    rows = table.to_pylist()
    assert [r['point [-]'] for r in rows] == [0, 1, 2, 3]
    assert [r['sea.hs [m]'] for r in rows] == [1.0, 1.0, 2.0, 2.0]
    assert [r['line.water_depth [m]'] for r in rows] == [150.0, 250.0, 150.0, 250.0]
    for row, alone in zip(rows, serial):
        assert row['error'] == '' and row['steps [-]'] == 500
        for name in point.METRICS:
            assert row[name] == alone[name], name          # identical, not close
    lengths = [r['line_length_full [m]'] for r in rows]
    assert 95.0 < lengths[1] - lengths[0] < 100.0     # the line regenerated per depth
    assert rows[2]['tension_std_full [N]'] > rows[0]['tension_std_full [N]']   # Hs 2 m > 1 m
    assert all(r['realtime_margin [-]'] > 1.0 for r in rows)
    assert (tmp_path / 'dask' / 'plots' /
            'heatmap_tension_std_full_sea_hs_line_water_depth.png').stat().st_size > 1000
    assert 'data:image/png;base64,' in (tmp_path / 'dask' / 'report.html').read_text()


def test_a_point_computes_the_figures_rths_metrics_reads_from_its_recording(tmp_path):
    from rths_nodes.run_metrics import accuracy
    study = write_study(tmp_path / 's.yaml', fixed=SHORT, points=[{'seed': 2}])
    assert main(['study', str(study), '--out', str(tmp_path / 'o'), '--workers', '0',
                 '--keep-recordings']) == 0
    recording, = (tmp_path / 'o' / runner.RECORDINGS_DIR).glob('*.mcap')
    row, = pq.read_table(tmp_path / 'o' / runner.TABLE).to_pylist()
    report = accuracy(recording)['force_tracking']
    for kind in ('true', 'measured'):
        assert row[f'force_j1_{kind} [ms]'] == report[kind]['j1_delay_ms']
        assert row[f'force_j2_{kind} [%]'] == report[kind]['j2_nrms_percent']
        assert row[f'force_j3_{kind} [%]'] == report[kind]['j3_peak_percent']
    from rths_nodes.run_metrics import recorded_series
    tension = recorded_series(recording)['tension_full'].x
    assert row['tension_max_full [N]'] == tension.max()
    assert row['tension_mean_full [N]'] == tension.mean()


def test_a_restarted_study_runs_only_the_points_not_yet_done(tmp_path, monkeypatch, capsys):
    ran = []
    real = runner.run_point

    def counting(task):
        ran.append(task['key'])
        return real(task)
    monkeypatch.setattr(runner, 'run_point', counting)
    study = write_study(tmp_path / 's.yaml', fixed={'clock.duration': 0.4},
                        grid={'seed': [1, 2]})
    out = tmp_path / 'o'
    assert main(['study', str(study), '--out', str(out), '--workers', '0']) == 0
    assert len(ran) == 2
    stored = sorted((out / runner.POINTS_DIR).glob('*.json'))
    before = pq.read_table(out / runner.TABLE).drop_columns(list(point.TIMING))
    assert main(['study', str(study), '--out', str(out), '--workers', '0']) == 0
    assert len(ran) == 2 and '0 points to run in this process, 2 already done' in \
        capsys.readouterr().err
    assert pq.read_table(out / runner.TABLE).drop_columns(list(point.TIMING)).equals(before)
    write_study(tmp_path / 's.yaml', fixed={'clock.duration': 0.4}, grid={'seed': [1, 2, 3]})
    stored[0].write_text('{"key": ')         # a row cut short by a kill: run again
    assert main(['study', str(study), '--out', str(out), '--workers', '0']) == 0
    assert len(ran) == 4 and ran[3] == plan.prepare(plan.load_study(study))[2].key
    assert pq.read_table(out / runner.TABLE).num_rows == 3
    assert main(['study', str(study), '--out', str(out), '--workers', '0', '--force']) == 0
    assert len(ran) == 7


def test_a_failing_point_is_recorded_with_its_error_and_the_others_run(tmp_path):
    study = write_study(tmp_path / 's.yaml', fixed={'clock.duration': 0.4}, points=[
        {'seed': 1},
        {'mooring.fail_on_tension': 1000.0},           # MoorDyn's answer trips the check
        {'line.mass': 5000.0},                         # a line too heavy to hold pretension
        {'actuator.limits.tracking_error': 0.01, 'actuator.limits.tracking_error_steps': 1},
        {'seed': 2}])
    out = tmp_path / 'o'
    assert main(['study', str(study), '--out', str(out), '--workers', '0']) == 1
    rows = pq.read_table(out / runner.TABLE).to_pylist()
    errors = [r['error'] for r in rows]
    assert errors[0] == errors[4] == ''
    assert 'fail_on_tension' in errors[1] and errors[1].startswith('fault:')
    assert 'pretension' in errors[2]
    assert errors[3].startswith('safe_stop:')
    for r in rows[1:4]:
        assert r['tension_max_full [N]'] is None and r['heave_std_full [m]'] is None
    assert all(math.isfinite(rows[i]['tension_max_full [N]']) for i in (0, 4))
    stored = {json.loads(p.read_text())['key'] for p in (out / runner.POINTS_DIR).glob('*.json')}
    assert len(stored) == 5                     # failures are results: not run again


def test_a_study_runs_on_an_existing_cluster_given_its_scheduler_address(tmp_path, capsys):
    from distributed import LocalCluster
    study = write_study(tmp_path / 's.yaml', fixed={'clock.duration': 0.4},
                        grid={'seed': [1, 2]})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        assert main(['study', str(study), '--out', str(tmp_path / 'o'), '--scheduler',
                     cluster.scheduler_address]) == 0
    assert f'2 points to run on 1 worker at {cluster.scheduler_address}' in \
        capsys.readouterr().err
    rows = pq.read_table(tmp_path / 'o' / runner.TABLE).to_pylist()
    assert [r['seed [-]'] for r in rows] == [1, 2] and not any(r['error'] for r in rows)


def test_points_go_to_the_cluster_in_batches_that_still_balance_the_workers():
    assert runner.batch_size(64, 2) == 4             # 16 tasks: 8 per worker
    assert runner.batch_size(4, 2) == 1
    assert runner.batch_size(10_000, 64) == 16       # capped: progress still moves
    assert runner.batch_size(0, 2) == 1
