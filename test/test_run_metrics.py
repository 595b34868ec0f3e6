"""`rths metrics` on recordings: force tracking of a run, and a run against a reference."""
import json

import numpy as np
import pytest

from conftest import config_with
from rths_nodes.cli import main
from rths_nodes.engine import Engine
from rths_nodes.reference import ReferenceSolution
from rths_nodes.run_metrics import accuracy, recorded_series


@pytest.fixture(scope='module')
def recordings(tmp_path_factory):
    base = tmp_path_factory.mktemp('metrics')
    config = config_with(clock={'duration': 4.0})
    Engine(config, base / 'run.mcap', base / 'md').run()
    ReferenceSolution(config, base / 'ref.mcap', 1, base / 'mdr').run()
    return base / 'run.mcap', base / 'ref.mcap'


def test_a_run_against_itself_is_perfect(recordings):
    run, _ = recordings
    report = accuracy(run, run)
    for figures in report['against_reference'].values():
        assert figures['j2_nrms_percent'] == pytest.approx(0.0, abs=1e-9)
        assert figures['j1_delay_ms'] == pytest.approx(0.0, abs=1e-6)
        assert figures['significant_difference_percent'] == pytest.approx(0.0, abs=1e-9)


def test_force_tracking_figures_match_the_recorded_signals(recordings):
    run, _ = recordings
    series = recorded_series(run)
    cmd, meas = series['f_command'].x, series['f_measured'].x
    expected = 100 * np.sqrt(np.mean((meas - cmd) ** 2)) / np.std(cmd)
    report = accuracy(run)
    assert report['force_tracking']['measured']['j2_nrms_percent'] == \
        pytest.approx(expected, rel=1e-9)
    assert report['force_tracking']['true']['samples'] == 2000


def test_rths_metrics_prints_json_and_writes_plots(recordings, tmp_path, capsys):
    run, ref = recordings
    plots = tmp_path / 'figs'
    assert main(['metrics', str(run), '--reference', str(ref), '--json',
                 '--plots', str(plots)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report['against_reference']) == {'heave', 'surge', 'pitch', 'tension_full'}
    assert 'significant_run_m' in report['against_reference']['heave']
    assert sorted(p.name for p in plots.iterdir()) == [
        'against_reference.png', 'force_tracking.png', 'synchronisation_subspace.png']


def test_rths_metrics_refuses_a_reference_as_the_run(recordings, capsys):
    _, ref = recordings
    assert main(['metrics', str(ref)]) == 2
    assert 'no force commands' in capsys.readouterr().err
