"""Bench recordings of the actuator: the file format shared by system identification and
diagnosis.

A recording is a CSV file with one header row and one row per sample, columns found by name:

    t       time [s], strictly increasing and uniformly sampled
    tau_in  command torque at the motor [N m]
    f_out   load-cell force in the line [N]
    theta   motor encoder angle [rad]                      (optional)
    z       test-bed carriage displacement, Eq. 3 [m]      (optional)

Extra columns are ignored.  MCAP files (by extension `.mcap`) are read as well: the messages of
topic `target/actuator_state` (any namespace prefix) of type `rths_interfaces/msg/ActuatorState`,
t = step · Δt_con.  A recording of the rig itself also carries what its actuator ran within each
control step: the torque of every controller substep (`tau_substeps`, `substeps` of them) and
the rate z_rate at which z moved over the step; a model replays such a recording exactly with
`substep_inputs` (each sample is the state at the end of its step).

Row convention in error messages: rows are counted like the lines of the file, so the header is
row 1 and the first sample is row 2 (what an editor or `sed -n 2p` shows).  In an MCAP file
"row" is the 1-based index of the message on the topic (row 1 = first message).

A bad file is refused with `RecordingError`, whose message names the file, the row and the
column: a missing column, a value that is not a number, NaN or inf, time that is not strictly
increasing or not uniformly sampled, values plainly in the wrong unit (see `PLAUSIBLE_RANGE`
and `check_units`), or a recording shorter than the requested duration.
"""
from __future__ import annotations

import csv
import logging
import math
import os
from dataclasses import dataclass

import numpy as np

logger = logging.getLogger(__name__)

REQUIRED_COLUMNS = ('t', 'tau_in', 'f_out')
OPTIONAL_COLUMNS = ('theta', 'z')
ACTUATOR_STATE_TOPIC = 'target/actuator_state'
ACTUATOR_STATE_TYPE = 'rths_interfaces/msg/ActuatorState'
DT_CON = 0.002  # control step Δt_con [s] (DESIGN §2): t = step · Δt_con in MCAP recordings

# Largest magnitude a value can plausibly have in the right unit.  Anything beyond is taken as
# a unit error (torque in mN m, force in mN or in grams-force, angle in encoder counts or
# degrees of many turns, displacement in mm).  The load cell is rated 4000 N; the motor's peak
# torque is a few hundred N m at most; the test-bed stroke is a few metres.
PLAUSIBLE_RANGE = {
    'tau_in': 1000.0,   # [N m]
    'f_out': 20000.0,   # [N], 5 × the load cell's rating
    'theta': 10000.0,   # [rad], ~1600 turns
    'z': 20.0,          # [m]
}
DT_RANGE = (1e-6, 0.1)        # plausible sample interval [s]: µs or ms time stamps fall outside
UNIFORM_TOLERANCE = 0.01      # allowed |Δt_i − Δt| / Δt for "uniformly sampled" [-]
NOMINAL_PULLEY_RADIUS = 0.1143  # r [m], for the static gain check f_out ≈ τ_in / r
GAIN_FACTOR = 20.0            # f_out·r/τ_in outside [1/20, 20] is a unit error, not physics


class RecordingError(ValueError):
    """A bench recording that cannot be used; the message names file, row and column.

    Attributes: path (file), row (1-based, header = row 1; None if the whole file),
    column (name; None if not one column), reason (the bare explanation).
    """

    def __init__(self, path: str, reason: str, row: int | None = None,
                 column: str | None = None):
        self.path = str(path)
        self.row = row
        self.column = column
        self.reason = reason
        where = [self.path]
        if row is not None:
            where.append(f'row {row}')
        if column is not None:
            where.append(f'column {column!r}')
        super().__init__(f'{", ".join(where)}: {reason}')


@dataclass
class BenchRecording:
    """One bench recording, every array of the same length n (float64).

    t [s], tau_in [N m], f_out [N], theta [rad] or None, z [m] or None.  Recordings of the
    rig add tau_sub, (n, S): the torque [N m] of each of the S controller substeps of the
    control step that ends at sample k, z_rate [m/s], the rate of z over that step, and
    theta_dot [rad/s], the motor speed at each sample (the state a replay starts from).
    """

    path: str
    t: np.ndarray
    tau_in: np.ndarray
    f_out: np.ndarray
    theta: np.ndarray | None = None
    z: np.ndarray | None = None
    tau_sub: np.ndarray | None = None
    z_rate: np.ndarray | None = None
    theta_dot: np.ndarray | None = None

    @property
    def dt(self) -> float:
        """Sample interval [s] (mean of the uniform spacing)."""
        if self.t.shape[0] < 2:
            raise ValueError(f'{self.path}: fewer than two samples, no sample interval')
        return float((self.t[-1] - self.t[0]) / (self.t.shape[0] - 1))

    @property
    def duration(self) -> float:
        """Length of the record, n · dt [s] (each sample holds over one interval)."""
        return self.t.shape[0] * self.dt

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The present columns by name, in file order."""
        out = {'t': self.t, 'tau_in': self.tau_in, 'f_out': self.f_out}
        if self.theta is not None:
            out['theta'] = self.theta
        if self.z is not None:
            out['z'] = self.z
        return out

    def slice(self, start: int, stop: int) -> BenchRecording:
        """Samples start … stop−1 as a new recording (same path)."""
        def cut(a):
            return None if a is None else a[start:stop].copy()
        return BenchRecording(self.path, self.t[start:stop].copy(), self.tau_in[start:stop].copy(),
                              self.f_out[start:stop].copy(), cut(self.theta), cut(self.z),
                              cut(self.tau_sub), cut(self.z_rate), cut(self.theta_dot))

    def substep_inputs(self):
        """The inputs at the controller's substep rate, for replaying a rig recording exactly.

        Returns (tau [N m], z [m], z_dot [m/s], h [s]) of length (n − 1)·S + 1: entry
        (k − 1)·S + i is substep i of the step that ends at sample k, held over h = dt / S
        (z where the actuator held it: z_k − z_rate_k·(dt − i·h)); the last entry only pads.
        A simulation started in the state of sample 0 with these inputs, one plant substep
        each, has the state of sample k at element k·S.  None when the recording has no
        substep torques."""
        if self.tau_sub is None:
            return None
        n, s = self.tau_sub.shape
        h = self.dt / s
        z = np.zeros(n) if self.z is None else self.z
        rate = np.zeros(n) if self.z_rate is None else self.z_rate
        back = self.dt - np.arange(s) * h                      # [s] before the step's end
        z_sub = z[1:, None] - rate[1:, None] * back[None, :]
        tau = np.append(self.tau_sub[1:].ravel(), self.tau_sub[-1, -1])
        z_fine = np.append(z_sub.ravel(), z[-1])
        z_dot = np.append(np.repeat(rate[1:], s), rate[-1])
        return tau, z_fine, z_dot, h


def read_bench_recording(path: str | os.PathLike, min_duration: float | None = None
                         ) -> BenchRecording:
    """Read and validate a bench recording (CSV or MCAP by extension).

    min_duration [s]: refuse a recording shorter than this.  Raises RecordingError.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if not os.path.isfile(path):
        raise RecordingError(path, 'no such file')
    if ext == '.mcap':
        columns, row_of = _read_mcap(path)
    elif ext == '.csv':
        columns, row_of = _read_csv(path)
    else:
        raise RecordingError(path, f'unknown recording type {ext!r} (expected .csv or .mcap)')
    rec = BenchRecording(path, columns['t'], columns['tau_in'], columns['f_out'],
                         columns.get('theta'), columns.get('z'), columns.get('tau_sub'),
                         columns.get('z_rate'), columns.get('theta_dot'))
    validate(rec, row_of=row_of, min_duration=min_duration)
    logger.debug('read %s: %d samples at dt = %g s', path, len(rec), rec.dt)
    return rec


def validate(rec: BenchRecording, row_of=None, min_duration: float | None = None) -> None:
    """Check a recording as `read_bench_recording` does; raise RecordingError if bad.

    row_of(i) maps sample index i (0-based) to the row number reported (default i + 2).
    """
    row_of = row_of or (lambda i: i + 2)
    path = rec.path
    cols = rec.columns()
    n = len(rec)
    for name, values in cols.items():
        if values.shape != (n,):
            raise RecordingError(path, f'has {values.shape[0]} samples, t has {n}', column=name)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise RecordingError(path, f'value {values[bad[0]]} is not finite',
                                 row_of(int(bad[0])), name)
    if n < 3:
        raise RecordingError(path, f'only {n} samples; at least 3 are needed', column='t')
    steps = np.diff(rec.t)
    back = np.flatnonzero(steps <= 0.0)
    if back.size:
        i = int(back[0]) + 1
        raise RecordingError(path, f'time {rec.t[i]!r} s is not after the previous sample\'s '
                             f'{rec.t[i - 1]!r} s (time must be strictly increasing)',
                             row_of(i), 't')
    dt = float(np.median(steps))
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise RecordingError(path, f'sample interval {dt:g} is not plausible in seconds '
                             f'(expected {DT_RANGE[0]:g}…{DT_RANGE[1]:g} s): is t in ms or µs?',
                             row_of(1), 't')
    off = np.flatnonzero(np.abs(steps - dt) > UNIFORM_TOLERANCE * dt)
    if off.size:
        i = int(off[0]) + 1
        raise RecordingError(path, f'not uniformly sampled: interval {steps[i - 1]:.6g} s '
                             f'before this sample, {dt:.6g} s elsewhere', row_of(i), 't')
    if rec.tau_sub is not None:
        if rec.tau_sub.ndim != 2 or rec.tau_sub.shape[0] != n or rec.z_rate is None \
                or rec.z_rate.shape != (n,):
            raise RecordingError(path, 'substep torques and z_rate need one row per sample',
                                 column='tau_substeps')
        for name, values in (('tau_substeps', rec.tau_sub), ('z_rate', rec.z_rate)):
            bad = np.flatnonzero(~np.isfinite(values).reshape(n, -1).all(axis=1))
            if bad.size:
                raise RecordingError(path, 'value is not finite', row_of(int(bad[0])), name)
        peak = float(np.max(np.abs(rec.tau_sub)))
        if peak > PLAUSIBLE_RANGE['tau_in']:
            raise RecordingError(path, f'|substep torque| {peak:.6g} exceeds the plausible '
                                 f'{PLAUSIBLE_RANGE["tau_in"]:g} N m: wrong unit?',
                                 column='tau_substeps')
    check_units(rec, row_of)
    if min_duration is not None and rec.duration < min_duration:
        raise RecordingError(path, f'recording lasts {rec.duration:.6g} s; the request needs '
                             f'at least {min_duration:.6g} s', row_of(n - 1), 't')


def check_units(rec: BenchRecording, row_of=None) -> None:
    """Refuse values plainly in the wrong unit: beyond `PLAUSIBLE_RANGE`, or a load-cell force
    that is not within a factor `GAIN_FACTOR` of the static τ_in/r where the torque is large."""
    row_of = row_of or (lambda i: i + 2)
    for name, values in rec.columns().items():
        limit = PLAUSIBLE_RANGE.get(name)
        if limit is None:
            continue
        i = int(np.argmax(np.abs(values)))
        if abs(values[i]) > limit:
            unit = {'tau_in': 'N m', 'f_out': 'N', 'theta': 'rad', 'z': 'm'}[name]
            raise RecordingError(rec.path, f'|value| {abs(values[i]):.6g} exceeds the plausible '
                                 f'{limit:g} {unit}: wrong unit?', row_of(i), name)
    tau = np.abs(rec.tau_in)
    peak = float(tau.max())
    if peak < 1.0:
        return  # too little torque for the gain check to mean anything
    loaded = np.flatnonzero(tau >= 0.5 * peak)
    gain = float(np.median(np.abs(rec.f_out[loaded]) / tau[loaded])) * NOMINAL_PULLEY_RADIUS
    if not 1.0 / GAIN_FACTOR <= gain <= GAIN_FACTOR:
        i = int(loaded[0])
        raise RecordingError(rec.path, f'load-cell force is {gain:.3g} × the static τ_in/r '
                             f'(r = {NOMINAL_PULLEY_RADIUS} m) where the torque is high: '
                             'f_out not in N (kN? mN?) or tau_in not in N m?', row_of(i), 'f_out')


def write_bench_recording_csv(rec: BenchRecording, path: str | os.PathLike) -> None:
    """Write a recording as CSV (header t,tau_in,f_out[,theta][,z]; 12 significant digits)."""
    cols = rec.columns()
    data = np.column_stack(list(cols.values()))
    np.savetxt(os.fspath(path), data, fmt='%.12g', delimiter=',', header=','.join(cols),
               comments='')


def write_bench_recording_mcap(rec: BenchRecording, path: str | os.PathLike,
                               theta_dot: np.ndarray | None = None,
                               f_command: np.ndarray | None = None,
                               topic: str = '/' + ACTUATOR_STATE_TOPIC) -> None:
    """Write a recording as MCAP: one `rths_interfaces/msg/ActuatorState` per sample.

    Header stamp, log and publish time = t; step = t / Δt_con when the samples lie on the
    control grid (t = k · Δt_con), else the sample index.  Missing theta or z
    are written as 0 (the message has no "absent"); theta_dot [rad/s] and f_command [N]
    (default τ_in / r) fill the remaining fields, and the substep torques and z_rate when
    the recording has them (else substeps = 0).  The schema is the installed .msg's
    (rths_nodes.recording.schema), as the run recorder writes it.

    Note: written with `mcap_ros2.writer` directly; the project's run recorder
    (rths_nodes/recording, DESIGN §7) did not exist when this was written.
    """
    from mcap_ros2.writer import Writer
    from rths_nodes.actuator import MAX_RECORDED_SUBSTEPS
    from rths_nodes.recording.schema import message_definition
    stamps = np.rint(rec.t * 1e9).astype(np.int64)
    if np.any(np.diff(stamps) <= 0) or stamps[0] < 0:
        raise ValueError(f'{rec.path}: time must be >= 0 and strictly increasing in ns')
    steps = np.rint(rec.t / DT_CON).astype(np.int64)
    if np.any(np.abs(steps * DT_CON - rec.t) > 1e-6 * DT_CON) or np.any(np.diff(steps) <= 0):
        steps = np.arange(len(rec), dtype=np.int64)   # not on the control grid: sample count
    n = len(rec)
    zeros = np.zeros(n)
    theta = zeros if rec.theta is None else rec.theta
    z = zeros if rec.z is None else rec.z
    theta_dot = zeros if theta_dot is None else theta_dot
    f_command = rec.tau_in / NOMINAL_PULLEY_RADIUS if f_command is None else f_command
    count = 0 if rec.tau_sub is None else rec.tau_sub.shape[1]
    if count > MAX_RECORDED_SUBSTEPS:
        raise ValueError(f'{rec.path}: {count} substep torques; a message holds at most '
                         f'{MAX_RECORDED_SUBSTEPS}')
    taus = np.zeros((n, MAX_RECORDED_SUBSTEPS))
    if count:
        taus[:, :count] = rec.tau_sub
    z_rate = zeros if rec.z_rate is None else rec.z_rate
    with open(os.fspath(path), 'wb') as fh:
        writer = Writer(fh)
        schema = writer.register_msgdef(ACTUATOR_STATE_TYPE,
                                        message_definition(ACTUATOR_STATE_TYPE))
        for i in range(n):
            stamp = int(stamps[i])
            msg = {'header': {'stamp': {'sec': stamp // 1_000_000_000,
                                        'nanosec': stamp % 1_000_000_000}, 'frame_id': ''},
                   'step': int(steps[i]), 'f_command': float(f_command[i]),
                   'tau_in': float(rec.tau_in[i]), 'theta': float(theta[i]),
                   'theta_dot': float(theta_dot[i]), 'f_out': float(rec.f_out[i]),
                   'z': float(z[i]), 'tracking_error': float(f_command[i] - rec.f_out[i]),
                   'z_rate': float(z_rate[i]), 'tau_substeps': taus[i].tolist(),
                   'substeps': count}
            writer.write_message(topic, schema, msg, log_time=stamp, publish_time=stamp,
                                 sequence=i)
        writer.finish()


def _read_csv(path: str):
    try:
        with open(path, newline='', encoding='utf-8') as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(path, f'cannot be read: {exc}') from exc
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise RecordingError(path, 'empty file (expected a header row)', 1)
    header = [cell.strip() for cell in rows[0]]
    for name in header:
        if header.count(name) > 1:
            raise RecordingError(path, 'column appears twice in the header', 1, name)
    for name in REQUIRED_COLUMNS:
        if name not in header:
            raise RecordingError(path, f'missing column (header has {", ".join(header)})',
                                 1, name)
    wanted = [c for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in header]
    index = {c: header.index(c) for c in wanted}
    body = [(k + 1, r) for k, r in enumerate(rows[1:], start=1) if any(c.strip() for c in r)]
    if not body:
        raise RecordingError(path, 'header but no data rows', 2)
    out = {c: np.empty(len(body)) for c in wanted}
    file_rows = np.empty(len(body), dtype=np.int64)
    for j, (row, cells) in enumerate(body):
        file_rows[j] = row
        if len(cells) != len(header):
            raise RecordingError(path, f'{len(cells)} fields, the header has {len(header)}', row)
        for c in wanted:
            text = cells[index[c]].strip()
            try:
                value = float(text)
            except ValueError:
                raise RecordingError(path, f'{text!r} is not a number', row, c) from None
            if not math.isfinite(value):
                raise RecordingError(path, f'value {text!r} is not finite', row, c)
            out[c][j] = value
    return out, lambda i: int(file_rows[i])


def _read_mcap(path: str):
    from rths_nodes.recording.reader import read_ros2_messages   # a cut file: its prefix
    fields = ('stamp', 'step', 'tau_in', 'f_out', 'theta', 'z', 'theta_dot')
    values = {f: [] for f in fields}
    substeps, tau_sub, z_rate = [], [], []
    try:
        for msg in read_ros2_messages(path):
            channel, schema = msg.channel, msg.schema
            topic = channel.topic.lstrip('/')
            if topic != ACTUATOR_STATE_TOPIC and not topic.endswith('/' + ACTUATOR_STATE_TOPIC):
                continue
            if schema is None or schema.name != ACTUATOR_STATE_TYPE:
                got = None if schema is None else schema.name
                raise RecordingError(path, f'topic {channel.topic} has type {got}, expected '
                                     f'{ACTUATOR_STATE_TYPE}')
            m = msg.ros_msg
            values['stamp'].append(m.header.stamp.sec * 1_000_000_000
                                   + m.header.stamp.nanosec)
            for f in fields[1:]:
                values[f].append(getattr(m, f))
            count = int(getattr(m, 'substeps', 0))   # older recordings: no such field
            substeps.append(count)
            tau_sub.append(list(m.tau_substeps[:count]) if count else [])
            z_rate.append(float(getattr(m, 'z_rate', 0.0)))
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001  (mcap raises many types for a corrupt file)
        raise RecordingError(path, f'not a readable MCAP file: {exc}') from exc
    if not values['step']:
        raise RecordingError(path, f'no {ACTUATOR_STATE_TOPIC} messages')
    stamp = np.asarray(values['stamp'], dtype=np.int64)
    step = np.asarray(values['step'], dtype=np.int64)
    # Time from the header stamp (simulated time); from step · Δt_con if nothing is stamped.
    key, column, scale = (stamp, 'header.stamp', 1e-9) if np.any(stamp != 0) else \
        (step, 'step', DT_CON)
    order = np.argsort(key, kind='stable')
    dup = np.flatnonzero(np.diff(key[order]) == 0)
    if dup.size:
        raise RecordingError(path, f'time {key[order][dup[0]] * scale:.9g} s recorded twice',
                             int(order[dup[0] + 1]) + 1, column)
    out = {'t': key[order] * scale}
    for f in ('tau_in', 'f_out', 'theta', 'z'):
        out[f] = np.asarray(values[f], dtype=np.float64)[order]
    counts = set(substeps)
    if len(counts) > 1:
        raise RecordingError(path, f'substeps changes within the recording ({sorted(counts)})',
                             column='substeps')
    if counts != {0}:
        out['tau_sub'] = np.asarray(tau_sub, dtype=np.float64)[order]
        out['z_rate'] = np.asarray(z_rate, dtype=np.float64)[order]
        out['theta_dot'] = np.asarray(values['theta_dot'], dtype=np.float64)[order]
    return out, lambda i: int(order[i]) + 1
