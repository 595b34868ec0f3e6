"""Bench-recording format: round trips and one refusal test per kind of bad file."""
import numpy as np
import pytest

from rths_nodes.bench_io import (BenchRecording, RecordingError, read_bench_recording,
                                 write_bench_recording_csv, write_bench_recording_mcap)


def make_recording(n=200, dt=0.002, with_optional=True):
    t = np.arange(n) * dt
    tau = 25.0 + np.sin(2 * np.pi * t)
    f = tau / 0.1143 + 0.1 * np.cos(t)
    theta = f / 369282.43 / 0.1143 if with_optional else None
    z = 1e-3 * np.sin(t) if with_optional else None
    return BenchRecording('mem', t, tau, f, theta, z)


def write_csv(path, header, rows):
    path.write_text(','.join(header) + '\n' + ''.join(','.join(r) + '\n' for r in rows))
    return path


def good_rows(n=20, dt=0.001):
    return [[f'{i * dt:.6f}', '25.0', f'{25 / 0.1143:.4f}'] for i in range(n)]


def test_csv_round_trip(tmp_path):
    rec = make_recording()
    write_bench_recording_csv(rec, tmp_path / 'a.csv')
    back = read_bench_recording(tmp_path / 'a.csv')
    assert back.path == str(tmp_path / 'a.csv')
    assert back.dt == pytest.approx(0.002)
    for name in ('t', 'tau_in', 'f_out', 'theta', 'z'):
        np.testing.assert_allclose(getattr(back, name), getattr(rec, name), rtol=1e-11, atol=1e-15)


def test_csv_optional_columns_absent_and_extra_ignored(tmp_path):
    rows = [r + ['7'] for r in good_rows()]
    path = write_csv(tmp_path / 'b.csv', ['f_out', 't', 'tau_in', 'extra'],
                     [[r[2], r[0], r[1], r[3]] for r in rows])
    rec = read_bench_recording(path)
    assert rec.theta is None and rec.z is None
    assert rec.tau_in[0] == 25.0 and rec.dt == pytest.approx(0.001)


def test_mcap_round_trip_on_control_grid(tmp_path):
    rec = make_recording()
    write_bench_recording_mcap(rec, tmp_path / 'a.mcap')
    back = read_bench_recording(tmp_path / 'a.mcap')
    np.testing.assert_allclose(back.t, rec.t, atol=1e-12)
    np.testing.assert_array_equal(back.f_out, rec.f_out)
    np.testing.assert_array_equal(back.theta, rec.theta)
    np.testing.assert_array_equal(back.z, rec.z)


def test_mcap_off_grid_uses_stamps(tmp_path):
    rec = make_recording(dt=0.001)
    write_bench_recording_mcap(rec, tmp_path / 'k.mcap')
    back = read_bench_recording(tmp_path / 'k.mcap')
    assert back.dt == pytest.approx(0.001)
    np.testing.assert_array_equal(back.tau_in, rec.tau_in)


def check_error(path, row, column, fragment, **kw):
    with pytest.raises(RecordingError) as info:
        read_bench_recording(path, **kw)
    err = info.value
    assert str(path) in str(err)
    assert err.row == row
    assert err.column == column
    if row is not None:
        assert f'row {row}' in str(err)
    if column is not None:
        assert repr(column) in str(err)
    assert fragment in str(err)


def test_missing_column(tmp_path):
    path = write_csv(tmp_path / 'm.csv', ['t', 'tau_in'], [r[:2] for r in good_rows()])
    check_error(path, 1, 'f_out', 'missing column')


@pytest.mark.parametrize('value', ['nan', 'inf', '-inf', 'NaN'])
def test_not_finite(tmp_path, value):
    rows = good_rows()
    rows[4][2] = value
    path = write_csv(tmp_path / 'n.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 6, 'f_out', 'not finite')   # data row 5 = file row 6


def test_not_a_number(tmp_path):
    rows = good_rows()
    rows[2][1] = '25,0x'
    path = tmp_path / 'x.csv'
    path.write_text('t,tau_in,f_out\n' + ''.join(';'.join(r) + '\n' for r in rows))
    with pytest.raises(RecordingError):
        read_bench_recording(path)
    rows = good_rows()
    rows[2][1] = 'abc'
    path = write_csv(tmp_path / 'y.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 4, 'tau_in', 'not a number')


def test_time_not_increasing(tmp_path):
    rows = good_rows()
    rows[7][0] = rows[6][0]
    path = write_csv(tmp_path / 'r.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 9, 't', 'strictly increasing')


def test_time_not_uniform(tmp_path):
    rows = good_rows()
    for r in rows[10:]:
        r[0] = f'{float(r[0]) + 0.0005:.6f}'
    path = write_csv(tmp_path / 'u.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 12, 't', 'not uniformly sampled')


def test_time_in_milliseconds(tmp_path):
    rows = [[str(i), '25.0', '218.7'] for i in range(20)]
    path = write_csv(tmp_path / 'ms.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 3, 't', 'ms or µs')


@pytest.mark.parametrize('column, index, value, message', [
    ('tau_in', 1, '25000', 'wrong unit'),       # torque in mN m
    ('f_out', 2, '0.2187', 'not in N'),         # force in kN
])
def test_a_column_in_the_wrong_unit_is_named(tmp_path, column, index, value, message):
    rows = good_rows()
    for r in rows:
        r[index] = value
    path = write_csv(tmp_path / 'unit.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 2, column, message)


def test_z_in_millimetres(tmp_path):
    rows = [r + ['0.0'] for r in good_rows()]
    rows[3][3] = '350.0'
    path = write_csv(tmp_path / 'mm.csv', ['t', 'tau_in', 'f_out', 'z'], rows)
    check_error(path, 5, 'z', 'wrong unit')


def test_too_short(tmp_path):
    path = write_csv(tmp_path / 's.csv', ['t', 'tau_in', 'f_out'], good_rows(20))
    check_error(path, 21, 't', 'at least 5', min_duration=5.0)
    assert read_bench_recording(path, min_duration=0.02).duration == pytest.approx(0.02)


def test_ragged_row_and_empty_file(tmp_path):
    rows = good_rows()
    rows[5] = rows[5][:2]
    path = write_csv(tmp_path / 'g.csv', ['t', 'tau_in', 'f_out'], rows)
    check_error(path, 7, None, 'fields')
    empty = tmp_path / 'e.csv'
    empty.write_text('')
    check_error(empty, 1, None, 'empty')
    check_error(tmp_path / 'nothere.csv', None, None, 'no such file')


def test_mcap_gap_and_bad_file(tmp_path):
    rec = make_recording()
    keep = np.r_[0:50, 51:200]
    gap = BenchRecording('mem', rec.t[keep], rec.tau_in[keep], rec.f_out[keep],
                         rec.theta[keep], rec.z[keep])
    write_bench_recording_mcap(gap, tmp_path / 'gap.mcap')
    check_error(tmp_path / 'gap.mcap', 51, 't', 'not uniformly sampled')
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file')
    check_error(tmp_path / 'junk.mcap', None, None, 'MCAP')
    nan = make_recording()
    nan.f_out[9] = np.nan
    write_bench_recording_mcap(nan, tmp_path / 'nan.mcap')
    check_error(tmp_path / 'nan.mcap', 10, 'f_out', 'not finite')
