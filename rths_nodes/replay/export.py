"""Recorded topics as one table, one row per control step, units in the column names; to CSV
or Parquet.

Column names are `topic.field[.component] [unit]`, e.g. `target/body_state.position.heave [m]`;
topics under `host/` are full scale (DESIGN §3), marked `[m full]`, `[N full]`.  The first two
columns are `step [-]` and `t [s]` (lab time t = k·Δt_con).  There is one row per control
step k = 0 … last of the run; topics published every N steps leave the other rows empty
(NaN).  `host/fairlead_force` is placed on the row of its `target_step`, the control step at
which that force is the host's target (the force at the end of its integration step); its
initial force is row 0, and the last answers, whose target step the run never reached, have
no row.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Iterable

import numpy as np
from .. import topics as t
from .recording import Recording, RecordingError

log = logging.getLogger(__name__)

SIX_DOF = ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')
XYZ = ('x', 'y', 'z')
_POSE = ('m',) * 3 + ('rad',) * 3
_RATE = ('m/s',) * 3 + ('rad/s',) * 3

# field -> (component names or None for a scalar, unit or a unit per component)
FIELDS: dict[str, dict[str, tuple]] = {
    t.BODY_STATE: {
        'position': (SIX_DOF, _POSE), 'velocity': (SIX_DOF, _RATE),
        'measured_position': (SIX_DOF, _POSE), 'measured_velocity': (SIX_DOF, _RATE),
        'fairlead_position': (XYZ, 'm'), 'fairlead_velocity': (XYZ, 'm/s'),
        'measured_fairlead_position': (XYZ, 'm'), 'measured_fairlead_velocity': (XYZ, 'm/s'),
        'wave_elevation': (None, 'm'),
    },
    t.FAIRLEAD_STATE: {
        'exchange': (None, '-'), 'position': (XYZ, 'm full'), 'velocity': (XYZ, 'm/s full'),
    },
    t.FAIRLEAD_FORCE: {
        'exchange': (None, '-'), 'target_step': (None, '-'), 'force': (XYZ, 'N full'),
        'tension': (None, 'N full'),
    },
    t.FORCE_COMMAND: {
        'force': (XYZ, 'N'), 'f_tot': (None, 'N'), 'latest_target_step': (None, '-'),
        'phase': (None, '-'),
    },
    t.ACTUATOR_STATE: {
        'f_command': (None, 'N'), 'tau_in': (None, 'N m'), 'theta': (None, 'rad'),
        'theta_dot': (None, 'rad/s'), 'f_out': (None, 'N'), 'z': (None, 'm'),
        'tracking_error': (None, 'N'),
    },
    t.BODY_WRENCH: {
        'wrench': (('fx', 'fy', 'fz', 'mx', 'my', 'mz'), ('N',) * 3 + ('N m',) * 3),
    },
}
EXPORTABLE = tuple(FIELDS)
STEP_COLUMN, TIME_COLUMN = 'step [-]', 't [s]'


def column_names(topic: str) -> list[str]:
    names = []
    for name, (components, unit) in FIELDS[topic].items():
        if components is None:
            names.append(f'{topic}.{name} [{unit}]')
            continue
        units = unit if isinstance(unit, tuple) else (unit,) * len(components)
        names += [f'{topic}.{name}.{c} [{u}]' for c, u in zip(components, units)]
    return names


def _block(columns: dict[str, np.ndarray], topic: str) -> np.ndarray:
    """(messages, len(column_names(topic))) values of one topic's decoded columns."""
    parts = []
    for name in FIELDS[topic]:
        values = np.asarray(columns[name], dtype=float)
        parts.append(values.reshape(len(values), -1))
    return np.hstack(parts)


def check_output(out: Path, source: Path, directory: bool = False,
                 overwrite: bool = True) -> Path:
    """Refuse an output path that cannot be written, before anything is read or written:
    the recording itself, a directory where a file is meant (or the reverse), an existing
    file unless `overwrite`, or a path whose nearest existing ancestor is not a writable
    directory (missing directories are made when writing)."""
    out = Path(out)
    kind = 'directory' if directory else 'file'
    if out.exists():
        if out.resolve() == Path(source).resolve():
            raise ValueError(f'{out} is the recording being read; refusing to write into it')
        if out.is_dir() != directory:
            raise ValueError(f'{out}: is {"not " if directory else ""}a directory; need a '
                             f'{kind} to write to')
        if not directory and not overwrite:
            raise ValueError(f'{out}: exists; pass --force to overwrite it')
        if not os.access(out, os.W_OK):
            raise ValueError(f'{out}: not writable (permission denied)')
        return out
    ancestor = out.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f'{out}: cannot make this {kind}: {ancestor} is not a directory')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f'{out}: cannot make this {kind}: {ancestor} is not writable')
    return out


def check_export(rec: Recording, out: str | Path, topics: Iterable[str] | None = None,
                 fmt: str | None = None, overwrite: bool = True
                 ) -> tuple[Path, str, list[str]]:
    """(output path, format, topics) after checking, before any message is read: the format
    (.csv or .parquet), that `out` can be written (check_output) and that every topic is
    recorded and exportable."""
    out = check_output(Path(out), rec.path, overwrite=overwrite)
    fmt = (fmt or out.suffix.lstrip('.')).lower()
    if fmt not in ('csv', 'parquet'):
        raise ValueError(f'{out}: unknown export format {fmt!r} (use .csv or .parquet)')
    _arrow()
    return out, fmt, export_topics(rec, topics)


def export_topics(rec: Recording, topics: Iterable[str] | None = None) -> list[str]:
    """The topics to export (default: every recorded data topic), each checked: recorded,
    exportable, and decodable with the installed message type."""
    names = list(topics) if topics is not None else \
        [n for n in EXPORTABLE if n in rec.topic_types()]
    for topic in names:
        if topic not in FIELDS:
            raise RecordingError(f'{rec.path}: topic {topic!r} is not a per-step data topic; '
                                 f'exportable: {", ".join(EXPORTABLE)}')
        rec.message_type(topic)
    return names


def table(rec: Recording, topics: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """{column: values} with one row per control step 0..last (NaN where a topic has none).

    The rows are the run's control steps: 0 to the last step its per-step topics reached
    (a host answer whose target step lies beyond that is left out)."""
    topics = export_topics(rec, topics)
    rec.load(topics)
    blocks, rows = {}, {}
    for topic in topics:
        columns = rec.columns(topic)
        if not columns:
            continue
        key = 'target_step' if topic == t.FAIRLEAD_FORCE else 'step'
        rows[topic] = columns[key].astype(np.int64)
        blocks[topic] = _block(columns, topic)
        repeated = len(rows[topic]) - len(np.unique(rows[topic]))
        if repeated:
            log.warning('%s: %s has %d repeated rows; the last message of each is kept',
                        rec.path, topic, repeated)
    last = rec.account.last_step() if rec.account.checked_topics() else \
        max((int(r.max()) for r in rows.values()), default=-1)
    steps = np.arange(last + 1)
    out = {STEP_COLUMN: steps, TIME_COLUMN: steps * (rec.dt_con_ns / 1e9)}
    for topic in topics:
        names = column_names(topic)
        block = np.full((last + 1, len(names)), np.nan)
        if topic in rows:
            # the last message of a repeated row wins: the first of each in reversed order
            at = rows[topic][::-1]
            _, first = np.unique(at, return_index=True)
            keep = first[at[first] <= last]
            block[at[keep]] = blocks[topic][::-1][keep]
        for i, name in enumerate(names):
            out[name] = block[:, i]
    return out


def _integer(name: str) -> bool:
    """Counts and indices ([-] columns) are written as whole numbers."""
    return name.endswith('[-]')


def _arrow():
    try:
        import pyarrow
        import pyarrow.csv
        import pyarrow.parquet
    except ImportError:
        raise ValueError('export needs pyarrow (pip install pyarrow==26.0.1)') from None
    return pyarrow


def _arrow_table(columns: dict[str, np.ndarray], metadata: dict[str, str] | None = None):
    pa = _arrow()
    arrays = {}
    for name, values in columns.items():
        values = np.asarray(values, dtype=float)
        missing = np.isnan(values)
        if _integer(name):
            arrays[name] = pa.array(np.where(missing, 0, values).astype(np.int64),
                                    mask=missing if missing.any() else None)
        else:
            arrays[name] = pa.array(values, mask=missing if missing.any() else None)
    tbl = pa.table(arrays)
    if metadata:
        tbl = tbl.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    return tbl


def write_csv(columns: dict[str, np.ndarray], path: str | Path) -> None:
    """CSV with a header row of the column names; empty cells where a value is missing,
    floats with the shortest digits that read back bit for bit, [-] columns as integers."""
    pa = _arrow()
    pa.csv.write_csv(_arrow_table(columns), str(path),
                     pa.csv.WriteOptions(quoting_style='needed'))


def write_parquet(columns: dict[str, np.ndarray], path: str | Path,
                  metadata: dict[str, str] | None = None) -> None:
    _arrow().parquet.write_table(_arrow_table(columns, metadata), str(path))


def export(source: str | Path | Recording, out: str | Path,
           topics: Iterable[str] | None = None, fmt: str | None = None
           ) -> dict[str, np.ndarray]:
    """Write chosen topics of a recording (a path or an open Recording) to `out` (.csv or
    .parquet, or `fmt`); every argument is checked before the messages are read."""
    rec = source if isinstance(source, Recording) else Recording(source)
    out, fmt, topics = check_export(rec, out, topics, fmt)
    columns = table(rec, topics)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == 'csv':
        write_csv(columns, out)
    else:
        write_parquet(columns, out, {'rths_source': str(rec.path),
                                     'rths_dt_con_ns': str(rec.dt_con_ns)})
    log.debug('wrote %d rows x %d columns to %s', len(columns[STEP_COLUMN]), len(columns), out)
    return columns
