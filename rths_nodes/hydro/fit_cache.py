"""Radiation models kept on disk between processes, keyed by content.

Reading a BEM database (xarray, netCDF) and fitting its radiation memory costs about a second
(0.9 s + 0.3 s for the cylinder on these machines), paid by every process that builds a
body: each node start, each study worker's first point, each test process.  The result
depends only on the database's bytes, the fit's settings and the code that reads and fits,
so it is stored once under a name made of all of them: the database file's SHA-256, the
settings, the SHA-256 of hydro/database.py and hydro/radiation.py, and the numpy and scipy
versions.  A cached model is the pickled object the fit returned, so a run gives the same
bytes with or without the cache (tested).

The directory is $RTHS_CACHE_DIR, else $XDG_CACHE_HOME/rths_nodes, else ~/.cache/rths_nodes;
RTHS_CACHE_DIR=off turns the cache off.  A file that cannot be read is ignored (the model is
fitted again and the file rewritten); one that cannot be written costs nothing but the time.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from pathlib import Path

CACHE_ENV = 'RTHS_CACHE_DIR'
_CODE = ('database.py', 'radiation.py')
_digest: str | None = None


def cache_dir() -> Path | None:
    """Where cached models go, or None when the cache is off."""
    given = os.environ.get(CACHE_ENV)
    if given == 'off':
        return None
    if given:
        return Path(given)
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'rths_nodes'


def _code_digest() -> str:
    """SHA-256 of the code that reads and fits, and of the numerics it runs on."""
    global _digest
    if _digest is None:
        import numpy
        import scipy
        h = hashlib.sha256(f'{numpy.__version__} {scipy.__version__}'.encode())
        for name in _CODE:
            h.update((Path(__file__).parent / name).read_bytes())
        _digest = h.hexdigest()
    return _digest


def _path(key: tuple) -> Path | None:
    directory = cache_dir()
    if directory is None:
        return None
    name = hashlib.sha256(repr((key, _code_digest())).encode()).hexdigest()
    return directory / 'radiation' / f'{name}.pickle'


def load(key: tuple):
    """The model stored under `key`, or None."""
    path = _path(key)
    if path is None or not path.is_file():
        return None
    try:
        with open(path, 'rb') as stream:
            stored_key, model = pickle.load(stream)
    except Exception:              # cut short, from another version, not ours: fit again
        return None
    return model if stored_key == key else None


def store(key: tuple, model) -> None:
    """Keep `model` under `key` (written whole or not at all)."""
    path = _path(key)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as stream:
            pickle.dump((key, model), stream, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(stream.name, path)
    except OSError:
        pass
