"""Recorded topics as one table, one row per control step, units in the column names; to CSV
or Parquet.

Column names are `topic.field[.component] [unit]`, e.g. `target/body_state.position.heave [m]`;
topics under `host/` are full scale (DESIGN §3), marked `[m full]`, `[N full]`.  The first two
columns are `step [-]` and `t [s]` (lab time t = k·Δt_con).  Topics published every N steps
leave the other rows empty (NaN).  `host/fairlead_force` is placed on the row of its
`target_step`, the control step at which that force is the host's target (the force at the
end of its integration step); its initial force is row 0.
"""
from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Iterable

import numpy as np
from rclpy.serialization import deserialize_message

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


def _values(topic: str, msg) -> list[float]:
    out = []
    for name, (components, _) in FIELDS[topic].items():
        value = getattr(msg, name)
        out += [float(value)] if components is None else [float(v) for v in value]
    return out


def table(rec: Recording, topics: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """{column: values} with one row per control step 0..last (NaN where a topic has none)."""
    topics = list(topics) if topics is not None else \
        [n for n in EXPORTABLE if n in rec.topic_types()]
    for topic in topics:
        if topic not in FIELDS:
            raise RecordingError(f'{rec.path}: topic {topic!r} is not a per-step data topic; '
                                 f'exportable: {", ".join(EXPORTABLE)}')
        rec.channel(topic)
    types = {n: rec.message_type(n) for n in topics}
    rows: dict[str, dict[int, list[float]]] = {n: {} for n in topics}
    repeated: dict[str, int] = {n: 0 for n in topics}
    for m in rec.messages(topics):
        msg = deserialize_message(m.data, types[m.topic])
        row = int(msg.target_step) if m.topic == t.FAIRLEAD_FORCE else m.step
        if row in rows[m.topic]:
            repeated[m.topic] += 1
        rows[m.topic][row] = _values(m.topic, msg)
    for topic, count in repeated.items():
        if count:
            log.warning('%s: %s has %d repeated rows; the last message of each is kept',
                        rec.path, topic, count)
    last = max((max(r) for r in rows.values() if r), default=-1)
    steps = np.arange(last + 1)
    out = {STEP_COLUMN: steps, TIME_COLUMN: steps * (rec.dt_con_ns / 1e9)}
    for topic in topics:
        names = column_names(topic)
        block = np.full((last + 1, len(names)), np.nan)
        for row, values in rows[topic].items():
            block[row] = values
        for i, name in enumerate(names):
            out[name] = block[:, i]
    return out


def _refuse_overwrite(rec: Recording, out: Path) -> None:
    if out.exists() and out.resolve() == rec.path.resolve():
        raise ValueError(f'{out} is the recording being read; refusing to write into it')


def write_csv(columns: dict[str, np.ndarray], path: str | Path) -> None:
    """CSV with a header row of the column names; empty cells where a value is NaN."""
    names = list(columns)
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(names)
        data = np.column_stack([columns[n].astype(float) for n in names])
        integer = [n in (STEP_COLUMN,) or n.endswith('[-]') for n in names]
        for row in data:
            writer.writerow(['' if np.isnan(v) else (str(int(v)) if whole else repr(float(v)))
                             for v, whole in zip(row, integer)])


def write_parquet(columns: dict[str, np.ndarray], path: str | Path,
                  metadata: dict[str, str] | None = None) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ValueError('Parquet export needs pyarrow (pip install pyarrow==26.0.1); '
                         'CSV needs nothing') from None
    arrays = {n: pa.array(v, from_pandas=True) for n, v in columns.items()}
    arrays[STEP_COLUMN] = pa.array(columns[STEP_COLUMN].astype(np.int64))
    tbl = pa.table(arrays)
    if metadata:
        tbl = tbl.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    pq.write_table(tbl, path)


def export(path: str | Path, out: str | Path, topics: Iterable[str] | None = None,
           fmt: str | None = None) -> dict[str, np.ndarray]:
    """Write chosen topics of a recording to `out` (.csv or .parquet, or `fmt`)."""
    rec = Recording(path)
    out = Path(out)
    _refuse_overwrite(rec, out)
    fmt = (fmt or out.suffix.lstrip('.')).lower()
    if fmt not in ('csv', 'parquet'):
        raise ValueError(f'{out}: unknown export format {fmt!r} (use .csv or .parquet)')
    columns = table(rec, topics)
    if fmt == 'csv':
        write_csv(columns, out)
    else:
        write_parquet(columns, out, {'rths_source': str(rec.path),
                                     'rths_dt_con_ns': str(rec.dt_con_ns)})
    log.debug('wrote %d rows x %d columns to %s', len(columns[STEP_COLUMN]), len(columns), out)
    return columns
