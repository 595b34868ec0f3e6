"""The radiation model's disk cache: a second process gets the fitted model from disk, the
same to the bit; a damaged file is fitted again; other settings are other files."""
import pickle

import numpy as np
import pytest

from rths_nodes import body
from rths_nodes.config import load_config
from rths_nodes.hydro import fit_cache


@pytest.fixture
def database():
    params = load_config().node('wec_body')
    return (load_config().resolve_path(params['hydro_database']),
            params['radiation_kernel_length'], params['radiation_fit_tolerance'])


def _fresh_process_model(path, length, tolerance, dt=0.002):
    body._FITS.clear()                   # as a new process: nothing fitted in memory
    return body.radiation_model(path, 'state_space', dt, length, tolerance)


def test_a_new_process_reads_the_fit_from_disk_bit_for_bit(tmp_path, monkeypatch, database):
    monkeypatch.setenv(fit_cache.CACHE_ENV, str(tmp_path))
    calls = []
    fit = body.radiation.fit_state_space
    monkeypatch.setattr(body.radiation, 'fit_state_space',
                        lambda *a, **k: calls.append(1) or fit(*a, **k))
    db, first = _fresh_process_model(*database)
    files = list((tmp_path / 'radiation').iterdir())
    assert len(calls) == 1 and len(files) == 1
    db_again, again = _fresh_process_model(*database)
    assert len(calls) == 1                                 # from disk, not fitted
    for name in ('a', 'b', 'c'):
        assert np.array_equal(getattr(first, name), getattr(again, name))
    assert np.array_equal(db.added_mass_inf, db_again.added_mass_inf)
    _fresh_process_model(*database, dt=0.001)              # other settings: another file
    assert len(calls) == 2 and len(list((tmp_path / 'radiation').iterdir())) == 2

    files[0].write_bytes(b'cut sh')                        # damaged: fitted again, rewritten
    _, mended = _fresh_process_model(*database)
    assert len(calls) == 3 and np.array_equal(mended.a, first.a)
    assert pickle.loads(files[0].read_bytes())[1][1].order == first.order


def test_the_cache_can_be_turned_off(tmp_path, monkeypatch, database):
    monkeypatch.setenv(fit_cache.CACHE_ENV, 'off')
    monkeypatch.setenv('HOME', str(tmp_path))
    monkeypatch.delenv('XDG_CACHE_HOME', raising=False)
    _fresh_process_model(*database)
    assert fit_cache.cache_dir() is None and not any(tmp_path.iterdir())
