"""rths inspect: counts, rates, duration, missing or repeated steps, figures, export."""
import csv

import numpy as np
import pytest

from rths_nodes import cli
from rths_nodes import topics as t
from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.recording.reader import read_messages, read_metadata
from rths_nodes.recording.writer import RunWriter
from rths_nodes.replay.export import column_names, export
from rths_nodes.replay.plots import PLOTS
from rths_nodes.replay.stats import inspect

STEPS = 250


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp('inspect') / 'run.mcap'
    Engine(load_config(overrides={'clock': {'duration': STEPS * 0.002}}), path).run()
    return path


def rewrite(src, dst, drop=(), repeat=()):
    """Copy a recording, dropping and repeating the messages of chosen (topic, step)s."""
    metadata = {k: v for k, v in read_metadata(src).items() if k != 'rths_run_end'}
    writer = RunWriter(dst, metadata)
    for topic, time_ns, payload in read_messages(src):
        step = time_ns // 2_000_000
        if (topic, step) in drop:
            continue
        writer.write(topic, time_ns, payload)
        if (topic, step) in repeat:
            writer.write(topic, time_ns, payload)
    writer.close()
    return dst


def test_counts_rates_duration(run):
    report = inspect(run)
    by = {s.topic: s for s in report.topics}
    assert report.steps == STEPS and (report.first_step, report.last_step) == (0, STEPS - 1)
    assert report.duration == pytest.approx(STEPS * 0.002)
    assert by[t.STEP].count == STEPS and by[t.STEP].rate == pytest.approx(500.0)
    assert by[t.FAIRLEAD_STATE].count == STEPS // 5
    assert by[t.FAIRLEAD_STATE].rate == pytest.approx(100.0)
    assert by[t.FAIRLEAD_FORCE].count == STEPS // 5 + 1          # + the initial force
    assert report.messages == sum(s.count for s in report.topics)
    assert not any(s.missing or s.repeated for s in report.topics)
    assert report.end_reason.startswith('ended: completed')
    assert 'no missing or repeated steps' in report.text()


def test_missing_and_repeated_steps_are_reported(run, tmp_path, capsys):
    bad = rewrite(run, tmp_path / 'gaps.mcap',
                  drop={(t.BODY_STATE, 17), (t.BODY_STATE, 18), (t.FAIRLEAD_STATE, 40)},
                  repeat={(t.ACTUATOR_STATE, 99)})
    report = inspect(bad)
    by = {s.topic: s for s in report.topics}
    assert by[t.BODY_STATE].missing == [17, 18]
    assert by[t.FAIRLEAD_STATE].missing == [40]
    assert by[t.ACTUATOR_STATE].repeated == [99]
    assert by[t.STEP].missing == [] and by[t.STEP].repeated == []
    assert cli.main(['inspect', str(bad)]) == 1
    out = capsys.readouterr().out
    assert 'MISSING  target/body_state: 2 steps (17-18)' in out
    assert 'REPEATED target/actuator_state: 1 steps (99)' in out


def test_figures_png_and_html(run, tmp_path):
    assert cli.main(['inspect', str(run), '--plots', str(tmp_path / 'png'),
                     '--html', str(tmp_path / 'run.html')]) == 0
    for name in PLOTS:
        data = (tmp_path / 'png' / f'{name}.png').read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000
    page = (tmp_path / 'run.html').read_text()
    assert page.count('<img ') == len(PLOTS) and 'data:image/png;base64,' in page
    assert 'target/body_state' in page                     # the summary table is on the page


def test_csv_export_one_row_per_step_with_units(run, tmp_path):
    out = tmp_path / 'run.csv'
    assert cli.main(['inspect', str(run), '--export', str(out), '--topics',
                     t.ACTUATOR_STATE, t.FAIRLEAD_FORCE, t.BODY_STATE]) == 0
    with open(out) as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], rows[1:]
    assert header[:2] == ['step [-]', 't [s]']
    assert all(name.endswith(']') and ' [' in name for name in header)
    assert 'target/actuator_state.f_out [N]' in header
    assert 'target/body_state.position.heave [m]' in header
    assert 'host/fairlead_force.tension [N full]' in header
    # one row per control step 0..STEPS-1: the last answer, whose target step the run never
    # reached, has no row of its own
    assert [int(r[0]) for r in body] == list(range(STEPS))
    state = [header.index(n) for n in header if n.startswith('target/')]
    assert all(r[i] for r in body for i in state)         # every per-step cell is filled
    f_out = header.index('target/actuator_state.f_out [N]')
    recorded = [m for m in read_messages(run, [t.ACTUATOR_STATE])]
    from rclpy.serialization import deserialize_message
    cls = t.message_class(t.TOPICS[t.ACTUATOR_STATE].type_name)
    values = [deserialize_message(p, cls).f_out for _, _, p in recorded]
    assert [float(r[f_out]) for r in body[:STEPS]] == values        # exact round trip
    tension = header.index('host/fairlead_force.tension [N full]')
    filled = [int(r[0]) for r in body if r[tension]]
    assert filled == list(range(0, STEPS, 5))                       # one answer per exchange


def test_parquet_export(run, tmp_path):
    pq = pytest.importorskip('pyarrow.parquet')
    out = tmp_path / 'run.parquet'
    columns = export(run, out, [t.BODY_WRENCH])
    table = pq.read_table(out)
    assert table.column_names == ['step [-]', 't [s]'] + column_names(t.BODY_WRENCH)
    assert table.num_rows == STEPS
    np.testing.assert_array_equal(table.column('target/body_wrench.wrench.fz [N]').to_numpy(),
                                  columns['target/body_wrench.wrench.fz [N]'])
    assert table.schema.metadata[b'rths_dt_con_ns'] == b'2000000'


def test_export_refuses_non_data_topics(run, tmp_path, capsys):
    assert cli.main(['inspect', str(run), '--export', str(tmp_path / 'x.csv'), '--topics',
                     t.STEP_DONE]) == 2
    assert 'not a per-step data topic' in capsys.readouterr().err
    assert cli.main(['inspect', str(run), '--export', str(tmp_path / 'x.txt')]) == 2


def test_bench_io_reads_a_run_recording(run):
    """The sysid/diagnosis reader takes a run's MCAP directly (target/actuator_state)."""
    from rths_nodes.bench_io import read_bench_recording
    rec = read_bench_recording(run)
    assert len(rec) == STEPS
    assert rec.dt == pytest.approx(0.002)
