"""`rths inspect --plots`: the run's figures, as PNG files or one self-contained HTML page.

    body_motion        heave and surge [mm], pitch [deg] of the body (lab scale)
    wave_elevation     undisturbed free surface at the body axis [mm] (lab scale)
    tether_tension     load-cell tension [N] (lab) and MoorDyn fairlead tension [kN] (full)
    force_tracking     commanded f_tot against applied (load-cell) force [N], and their error
    step_timing        histograms of what the recording holds about timing (see below)

Timing: a recording holds no per-step wall-clock time.  What it does hold is each message's
header stamp (simulated time, so the spacing of `rths/step` stamps is Δt_con unless steps
are missing or repeated), each force command's host-answer age (step − latest_target_step,
the latency the predictor bridged, in control steps), and the clock's 'timing' event (total
wall time, overruns), printed on the figure.  That is what the histogram shows; nothing more.
"""
from __future__ import annotations

import base64
import html
import io
import logging
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .. import topics as t
from .export import check_output, table
from .recording import Recording
from .stats import InspectReport

log = logging.getLogger(__name__)

PLOTS = ('body_motion', 'wave_elevation', 'tether_tension', 'force_tracking', 'step_timing')


def _col(columns, topic, name):
    for key, values in columns.items():
        if key.startswith(f'{topic}.{name} ['):
            return values
    return None


def _series(x, y):
    ok = ~np.isnan(y)
    return x[ok], y[ok]


def body_motion(columns, report) -> Figure:
    fig = Figure(figsize=(9, 6))
    axes = fig.subplots(3, 1, sharex=True)
    x = columns['t [s]']
    for ax, (dof, scale, unit) in zip(axes, (('heave', 1e3, 'mm'), ('surge', 1e3, 'mm'),
                                             ('pitch', 180 / np.pi, 'deg'))):
        for name, style in (('position', '-'), ('measured_position', '--')):
            y = _col(columns, t.BODY_STATE, f'{name}.{dof}')
            if y is not None:
                ax.plot(*_series(x, y * scale), style, lw=0.8,
                        label='true' if name == 'position' else 'measured (tracked, filtered)')
        ax.set_ylabel(f'{dof} [{unit}]')
        ax.grid(alpha=0.3)
    axes[0].legend(loc='upper right', fontsize=8)
    axes[0].set_title('Body motion (lab scale)')
    axes[-1].set_xlabel('lab time t [s]')
    return fig


def wave_elevation(columns, report) -> Figure:
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    y = _col(columns, t.BODY_STATE, 'wave_elevation')
    if y is not None:
        ax.plot(*_series(columns['t [s]'], y * 1e3), lw=0.8)
    ax.set(xlabel='lab time t [s]', ylabel='elevation [mm]',
           title='Wave elevation at the body axis (lab scale)')
    ax.grid(alpha=0.3)
    return fig


def tether_tension(columns, report) -> Figure:
    fig = Figure(figsize=(9, 5.5))
    lab_ax, full_ax = fig.subplots(2, 1, sharex=True)
    x = columns['t [s]']
    f_out = _col(columns, t.ACTUATOR_STATE, 'f_out')
    if f_out is not None:
        lab_ax.plot(*_series(x, f_out), lw=0.8, label='load cell f_out')
    lab_ax.set(ylabel='tension [N, lab]', title='Tether tension: lab (actuator) and full scale '
               '(MoorDyn)')
    tension = _col(columns, t.FAIRLEAD_FORCE, 'tension')
    if tension is not None:
        full_ax.plot(*_series(x, tension / 1e3), '.-', ms=2, lw=0.6,
                     label='fairlead tension (at its target step)')
    full_ax.set(xlabel='lab time t [s] (full-scale time = sqrt(scale) * t)',
                ylabel='tension [kN, full]')
    for ax in (lab_ax, full_ax):
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    return fig


def force_tracking(columns, report) -> Figure:
    fig = Figure(figsize=(9, 5.5))
    ax, err_ax = fig.subplots(2, 1, sharex=True, gridspec_kw={'height_ratios': (2, 1)})
    x = columns['t [s]']
    cmd = _col(columns, t.FORCE_COMMAND, 'f_tot')
    if cmd is None:
        cmd = _col(columns, t.ACTUATOR_STATE, 'f_command')
    f_out = _col(columns, t.ACTUATOR_STATE, 'f_out')
    if cmd is not None:
        ax.plot(*_series(x, cmd), lw=0.8, label='commanded f_tot')
    if f_out is not None:
        ax.plot(*_series(x, f_out), lw=0.8, alpha=0.8, label='applied (load cell f_out)')
    error = _col(columns, t.ACTUATOR_STATE, 'tracking_error')
    if error is not None:
        err_ax.plot(*_series(x, error), lw=0.6, color='C3')
    ax.set(ylabel='force [N, lab]', title='Commanded against applied force')
    err_ax.set(xlabel='lab time t [s]', ylabel='f_command - f_out [N]')
    ax.legend(loc='upper right', fontsize=8)
    for a in (ax, err_ax):
        a.grid(alpha=0.3)
    return fig


def step_timing(columns, report, stamps_ns=None) -> Figure:
    fig = Figure(figsize=(9, 4))
    spacing_ax, age_ax = fig.subplots(1, 2)
    if stamps_ns is not None and len(stamps_ns) > 1:
        spacing = np.diff(np.sort(np.asarray(stamps_ns))) / 1e6
        spacing_ax.hist(spacing, bins=min(50, max(5, len(np.unique(spacing)))), color='C0')
    spacing_ax.set(xlabel='spacing of rths/step stamps [ms, simulated]', ylabel='steps',
                   title='Step spacing (simulated time)')
    latest = _col(columns, t.FORCE_COMMAND, 'latest_target_step')
    if latest is not None:
        ok = ~np.isnan(latest)
        age = latest[ok] - columns['step [-]'][ok]
        edges = np.arange(age.min() - 0.5, age.max() + 1.5) if age.size else 10
        age_ax.hist(age, bins=edges, color='C1')
    age_ax.set(xlabel='latest_target_step - step [control steps]', ylabel='commands',
               title='Lead of the newest host target')
    note = 'no wall-clock timing recorded (engine run)'
    if report is not None and report.wall_time:
        per_step = report.wall_time / max(report.steps, 1) * 1e3
        note = (f'wall time {report.wall_time:.2f} s for {report.steps} steps: mean '
                f'{per_step:.3f} ms/step (Δt_con {report.dt_con * 1e3:g} ms); per-step wall '
                'time is not recorded')
    timing = [e for e in (report.events if report else []) if e.startswith('timing')]
    if timing:
        note += '\n' + timing[0]
    fig.text(0.01, 0.01, note, fontsize=7, va='bottom')
    fig.subplots_adjust(bottom=0.28, wspace=0.3)
    return fig


PLOT_TOPICS = (t.BODY_STATE, t.FAIRLEAD_FORCE, t.FORCE_COMMAND, t.ACTUATOR_STATE, t.STEP)


def figures(source: str | Path | Recording, report: InspectReport | None = None,
            which: tuple[str, ...] = PLOTS) -> dict[str, Figure]:
    """The figures `which` of a recording (a path or an open Recording)."""
    rec = source if isinstance(source, Recording) else Recording(source)
    unknown = [w for w in which if w not in PLOTS]
    if unknown:
        raise ValueError(f'unknown plot {unknown[0]!r}; choose from {", ".join(PLOTS)}')
    recorded = [n for n in PLOT_TOPICS if n in rec.topic_types()]
    rec.load(recorded)
    columns = table(rec, [n for n in recorded if n != t.STEP])
    stamps = rec.contents.topics[t.STEP].log_time if t.STEP in recorded else []
    made = {}
    for name in which:
        fn = globals()[name]
        made[name] = fn(columns, report, stamps) if name == 'step_timing' \
            else fn(columns, report)
    return made


def _png(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=110, bbox_inches='tight')
    return buffer.getvalue()


def write_pngs(figs: dict[str, Figure], directory: str | Path, source: Path) -> list[Path]:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in figs.items():
        out = directory / f'{name}.png'
        check_output(out, source)
        out.write_bytes(_png(fig))
        written.append(out)
    return written


def write_html(figs: dict[str, Figure], path: str | Path, report: InspectReport | None,
               source: Path) -> Path:
    """One self-contained page: the inspect summary and every figure (inline PNG)."""
    path = Path(path)
    check_output(path, source)
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = ['<!DOCTYPE html><html><head><meta charset="utf-8">',
             f'<title>rths run {html.escape(source.name)}</title></head><body>',
             f'<h1>{html.escape(str(source))}</h1>']
    if report is not None:
        parts.append(f'<pre>{html.escape(report.text())}</pre>')
    for name, fig in figs.items():
        data = base64.b64encode(_png(fig)).decode()
        parts.append(f'<h2>{name.replace("_", " ")}</h2>'
                     f'<img alt="{name}" src="data:image/png;base64,{data}">')
    parts.append('</body></html>')
    path.write_text('\n'.join(parts))
    return path
