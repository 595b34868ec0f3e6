"""The accuracy of a hybrid run, from its recording (and a reference solution's).

Force tracking, per control step: the commanded line force f_tot (`target/force_command`)
against the force the actuator applied, measured (load cell, `target/actuator_state` f_out)
and true (the magnitude of the line force on the body, `target/body_wrench`, the step's
mean).  Against a reference (`rths reference`): heave, surge and pitch of the body
(`target/body_state`) and the full-scale fairlead tension (`host/fairlead_force`, at the
time each answer targets), the reference interpolated onto the run's times.  Every figure
comes from rths_nodes.metrics; every value carries its unit in its name.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics
from . import topics as t
from .recording.reader import read_recording

RESPONSES = {'heave': (2, 'm'), 'surge': (0, 'm'), 'pitch': (4, 'rad')}   # body_state index


@dataclass
class Series:
    """One signal of a recording: times [s] and values [unit]."""

    t: np.ndarray
    x: np.ndarray
    unit: str

    def at(self, times: np.ndarray) -> np.ndarray:
        return np.interp(times, self.t, self.x)


def _columns(contents, topic: str) -> dict:
    data = contents.topics.get(topic)
    if data is None or not len(data):
        raise ValueError(f'{contents.path}: no {topic} messages recorded')
    return data.columns()


def recorded_series(path: str | Path) -> dict[str, Series]:
    """The signals the metrics compare, from one recording (a run or a reference)."""
    contents = read_recording(path, [t.BODY_STATE, t.FORCE_COMMAND, t.ACTUATOR_STATE,
                                     t.BODY_WRENCH, t.FAIRLEAD_FORCE])
    dt = contents.dt_con_ns * 1e-9
    out = {}
    body = _columns(contents, t.BODY_STATE)
    tb = body['step'] * dt
    for name, (index, unit) in RESPONSES.items():
        out[name] = Series(tb, body['position'][:, index], unit)
    host = _columns(contents, t.FAIRLEAD_FORCE)
    order = np.argsort(host['target_step'], kind='stable')
    out['tension_full'] = Series(host['target_step'][order] * dt, host['tension'][order], 'N')
    wrench = _columns(contents, t.BODY_WRENCH)
    out['f_true'] = Series(wrench['step'] * dt, np.linalg.norm(wrench['wrench'][:, :3], axis=1),
                           'N')
    if t.FORCE_COMMAND in contents.topics and len(contents.topics[t.FORCE_COMMAND]):
        cmd = _columns(contents, t.FORCE_COMMAND)
        state = _columns(contents, t.ACTUATOR_STATE)
        out['f_command'] = Series(cmd['step'] * dt, cmd['f_tot'], 'N')
        out['f_measured'] = Series(state['step'] * dt, state['f_out'], 'N')
    out['dt'] = dt
    return out


def _tracking(ref: Series, y: Series, dt: float) -> dict:
    n = min(ref.x.size, y.x.size)
    return metrics.tracking(ref.x[:n], y.x[:n], dt, max_delay=0.5).as_dict()


def force_tracking(run: dict) -> dict:
    """J1–J3 and TI of the applied force (measured and true) against the command."""
    if 'f_command' not in run:
        raise ValueError('the recording has no force commands (a reference solution?): '
                         'force tracking needs a run of the rig')
    return {'measured': _tracking(run['f_command'], run['f_measured'], run['dt']),
            'true': _tracking(run['f_command'], run['f_true'], run['dt'])}


def against_reference(run: dict, ref: dict) -> dict:
    """Each response and the tension of the run against the reference at the run's times
    (within the time both cover)."""
    out = {}
    for name in (*RESPONSES, 'tension_full'):
        y, r = run[name], ref[name]
        keep = (y.t >= r.t[0]) & (y.t <= r.t[-1])
        times, yv = y.t[keep], y.x[keep]
        rv = r.at(times)
        spacing = float(np.median(np.diff(times)))
        figures = metrics.tracking(rv, yv, spacing, max_delay=2.0).as_dict()
        figures.update({
            f'significant_run_{y.unit}': metrics.significant_response(yv),
            f'significant_reference_{y.unit}': metrics.significant_response(rv),
            f'max_run_{y.unit}': float(np.max(yv)),
            f'max_reference_{y.unit}': float(np.max(rv)),
            f'min_run_{y.unit}': float(np.min(yv)),
            f'min_reference_{y.unit}': float(np.min(rv)),
        })
        figures['significant_difference_percent'] = 100.0 * (
            figures[f'significant_run_{y.unit}'] / figures[f'significant_reference_{y.unit}']
            - 1.0) if figures[f'significant_reference_{y.unit}'] > 0 else float('nan')
        out[name] = figures
    return out


def host_timing(path: str | Path) -> dict:
    """How the host kept up: steps commanded before the answer the schedule says they use
    had arrived (from every force command's latest_target_step), the late steps the rate
    transition counted and its late_host policy, and the clock's real-time overruns."""
    contents = read_recording(path, [t.FORCE_COMMAND, t.EVENT], warn=False)
    meta = contents.metadata.get('rths_run', {})
    every, latency = int(meta.get('exchange_every', 5)), int(meta.get('host_latency_steps', 2))
    cmd = _columns(contents, t.FORCE_COMMAND)
    k = cmd['step']
    scheduled = np.where(k >= latency, ((k - latency) // every + 1) * every, 0)
    out = {'mode': meta.get('mode', ''),
           'commands_without_their_answer': int(np.sum(cmd['latest_target_step'] < scheduled)),
           'commands': int(k.size)}
    events = contents.topics[t.EVENT].decoded() if t.EVENT in contents.topics else []
    for event in events:
        if event.kind != 'timing':
            continue
        fields = dict(item.split('=', 1) for item in event.reason.split() if '=' in item)
        if event.node == 'rate_transition' and 'host_late_steps' in fields:
            out['host_late_steps'] = int(fields['host_late_steps'])
            out['late_host'] = fields.get('late_host', '')
        elif 'overruns' in fields:
            out['overruns'] = int(fields['overruns'])
    return out


def accuracy(run_path: str | Path, reference_path: str | Path | None = None) -> dict:
    """Every figure of `rths metrics`, as one JSON-able dict."""
    run = recorded_series(run_path)
    report = {'recording': str(run_path), 'dt_s': run['dt'],
              'force_tracking': force_tracking(run), 'host': host_timing(run_path)}
    if reference_path is not None:
        report['reference'] = str(reference_path)
        report['against_reference'] = against_reference(run, recorded_series(reference_path))
    return report


def plot_accuracy(run_path, reference_path, directory: str | Path) -> list[Path]:
    """PNG figures: the synchronisation subspace (applied against commanded force), the
    force histories and the tracking error's spectrum; with a reference, the responses and
    the tension against it."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    run = recorded_series(run_path)
    written = []
    cmd, meas, true = run['f_command'], run['f_measured'], run['f_true']
    n = min(cmd.x.size, meas.x.size, true.x.size)
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(cmd.x[:n], meas.x[:n], ',', alpha=0.4, label='measured (load cell)')
    ax.plot(cmd.x[:n], true.x[:n], lw=0.6, label='true (line on the body)')
    lims = [min(cmd.x.min(), true.x.min()), max(cmd.x.max(), true.x.max())]
    ax.plot(lims, lims, 'k--', lw=0.8, label='perfect tracking')
    ax.set(xlabel='commanded force [N]', ylabel='applied force [N]',
           title='synchronisation subspace')
    ax.legend(loc='upper left', fontsize=8)
    written.append(_save(fig, directory / 'synchronisation_subspace.png'))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6))
    a1.plot(cmd.t[:n], cmd.x[:n], lw=0.8, label='commanded')
    a1.plot(true.t[:n], true.x[:n], lw=0.8, label='true')
    a1.set(ylabel='line force [N]')
    a1.legend(fontsize=8)
    for label, series in (('measured', meas), ('true', true)):
        f, psd = metrics.spectrum(series.x[:n] - cmd.x[:n], run['dt'])
        a2.semilogy(f, psd, lw=0.8, label=f'{label} − commanded')
    a2.set(xlabel='frequency [Hz]', ylabel='error PSD [N²/Hz]')
    a2.legend(fontsize=8)
    written.append(_save(fig, directory / 'force_tracking.png'))
    if reference_path is not None:
        ref = recorded_series(reference_path)
        names = (*RESPONSES, 'tension_full')
        fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.2 * len(names)), sharex=True)
        for ax, name in zip(axes, names):
            ax.plot(ref[name].t, ref[name].x, lw=0.8, label='reference')
            ax.plot(run[name].t, run[name].x, lw=0.8, label='hybrid run')
            ax.set(ylabel=f'{name} [{run[name].unit}]')
        axes[0].legend(fontsize=8)
        axes[-1].set(xlabel='lab time [s]')
        written.append(_save(fig, directory / 'against_reference.png'))
    return written


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path
