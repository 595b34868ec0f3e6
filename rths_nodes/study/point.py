"""One study point: one engine run, turned into one row of the study's table.

A task (make_task) carries everything the run reads, by value: the merged configuration
(written on the worker as one parameter file) and the contents of every file it names (the
MoorDyn input, regenerated for the point's line, and the excitation table).  run_point
writes them into a temporary folder of whichever machine runs it, runs the engine without
a recording (unless asked), and computes every figure from the engine's own outputs as they
are produced (the cores' outputs, the values the messages carry), not by reading a
recording back.

Figures (full scale where marked; lab time starts after analysis.discard):
  tension_*_full    fairlead tension |F| of every host answer, at the time it targets [N]
  slack_events      episodes of tension below slack_fraction × the design pretension [-]
  snap_events       slack episodes whose re-tensioning peaks above snap_factor × it [-]
  heave/surge_*     body motion at the waterline origin (equilibrium), σ and max |x| [m]
  pitch_*           [rad] (angles are the same at both scales)
  force_*           force tracking of the applied line force against the command, J1 [ms],
                    J2 and J3 [%], measured (load cell) and true (line on the body); the
                    figures of `rths metrics` (rths_nodes.run_metrics.force_tracking)
  cost and margin   wall time of the engine per control step after step 0 (which holds
                    MoorDyn's initialisation; the kernels are compiled before the run),
                    mean and 99th percentile [µs],
                    real-time margin = Δt_con / mean step cost [-], MoorDyn per exchange
                    [µs], the engine's wall time and the point's (set-up, engine, figures)
                    [s]: the only figures that differ between two runs of the same point.
A run that does not complete (MoorDyn fault, interlock safe stop) or cannot start (a bad
value) gives a row with `error` set and no figures (None: null in the table).
"""
from __future__ import annotations

import math
import tempfile
import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import run_metrics
from ..config import FILE_KEYS, RunConfig, load_config

if TYPE_CHECKING:
    from ..engine import EngineTrace

STATS = ('mean', 'std', 'max', 'min')
METRICS = (
    *(f'tension_{s}_full [N]' for s in STATS), 'slack_events [-]', 'snap_events [-]',
    'heave_std_full [m]', 'heave_max_full [m]', 'surge_std_full [m]', 'surge_max_full [m]',
    'pitch_std [rad]', 'pitch_max [rad]',
    *(f'force_{j}_{kind} [{u}]' for kind in ('true', 'measured')
      for j, u in (('j1', 'ms'), ('j2', '%'), ('j3', '%'))),
    'design_pretension_full [N]', 'line_length_full [m]', 'steps [-]', 'lab_time [s]',
)
TIMING = ('step_cost_mean [us]', 'step_cost_p99 [us]', 'realtime_margin [-]',
          'moordyn_per_exchange [us]', 'engine_wall [s]', 'point_wall [s]')
POINT_YAML = 'point.yaml'


def make_task(config, files: dict[str, bytes], analysis: dict, record: bool) -> dict:
    """What a worker needs to run one point (plain data: picklable, no paths into this
    machine): the configuration with every file key pointing at a file of the task."""
    from .plan import point_key
    sections = {node: dict(flat) for node, flat in config.sections.items()}
    names = {}
    for node, keys in FILE_KEYS.items():
        for key in keys:
            names[f'{node}.{key}'] = Path(sections[node][key]).name
            sections[node][key] = names[f'{node}.{key}']
    from .tether import design_pretension_full
    return {'key': point_key(sections, files, analysis), 'sections': sections,
            'files': {names[k]: data for k, data in files.items()},
            'analysis': dict(analysis), 'record': bool(record),
            'pretension_full': design_pretension_full(config)}


def _slack_snap(tension: np.ndarray, slack_below: float, snap_above: float) -> tuple[int, int]:
    """Slack episodes (tension < slack_below [N]) and those followed, before the next one, by
    a peak above snap_above [N]."""
    slack = tension < slack_below
    if not slack.any():
        return 0, 0
    starts = np.flatnonzero(slack & ~np.concatenate([[False], slack[:-1]]))
    ends = np.append(starts[1:], tension.size)
    snaps = sum(bool(np.any(tension[s:e][~slack[s:e]] > snap_above))
                for s, e in zip(starts, ends))
    return int(starts.size), int(snaps)


def figures(trace: EngineTrace, config, analysis: dict, pretension: float) -> dict:
    """Every figure of METRICS from a completed run's trace."""
    sch = config.schedule()
    dt = sch.dt_con_ns * 1e-9
    first = int(math.ceil(analysis['discard'] / dt - 1e-9))
    froude = config.froude()
    position = trace.position[first:]
    if position.shape[0] < 3:
        raise ValueError(f'analysis.discard = {analysis["discard"]} s leaves '
                         f'{position.shape[0]} of {len(trace.position)} steps to analyse')
    row = {}
    answers = sorted(trace.answers, key=lambda a: a.target_step)
    tension = np.array([a.tension for a in answers if a.target_step >= first])
    for stat in STATS:
        row[f'tension_{stat}_full [N]'] = float(getattr(np, stat)(tension))
    row['slack_events [-]'], row['snap_events [-]'] = _slack_snap(
        tension, analysis['slack_fraction'] * pretension, analysis['snap_factor'] * pretension)
    for name, (index, unit) in run_metrics.RESPONSES.items():
        x = position[:, index]
        if unit == 'm':
            x = np.asarray(froude.to_full(x, 'length'))
        tag = '_full' if unit == 'm' else ''
        row[f'{name}_std{tag} [{unit}]'] = float(np.std(x))
        row[f'{name}_max{tag} [{unit}]'] = float(np.max(np.abs(x)))
    f_command = trace.f_command
    t = np.arange(len(f_command))[first:] * dt
    run = {'dt': dt,
           'f_command': run_metrics.Series(t, f_command[first:], 'N'),
           'f_measured': run_metrics.Series(t, trace.f_out[first:], 'N'),
           'f_true': run_metrics.Series(
               t, np.linalg.norm(trace.line_force[first:], axis=1), 'N')}
    for kind, tracking in run_metrics.force_tracking(run).items():
        row[f'force_j1_{kind} [ms]'] = tracking['j1_delay_ms']
        row[f'force_j2_{kind} [%]'] = tracking['j2_nrms_percent']
        row[f'force_j3_{kind} [%]'] = tracking['j3_peak_percent']
    return row


def _line_length(directory: Path, config) -> float:
    from ..moordyn_file import read_moordyn_input
    md = read_moordyn_input(config.resolve_path(config.sections['mooring']['input_file']))
    return float(sum(line['length'] for line in md.lines.values()))


def run_point(task: dict) -> dict:
    """Run one point: {'row': figures (METRICS + TIMING + key, error), 'mcap': the
    recording's bytes when the task asks for one, else None}.  Never raises: whatever stops
    the point is its row's error."""
    start = time.perf_counter()
    row = {'key': task['key'], **dict.fromkeys(METRICS + TIMING), 'error': ''}
    mcap = None
    try:
        from ..engine import Engine
        from ..kernels import warm_up
        with tempfile.TemporaryDirectory(prefix='rths_study_') as directory:
            directory = Path(directory)
            for name, data in task['files'].items():
                (directory / name).write_bytes(data)
            (directory / POINT_YAML).write_text(RunConfig(task['sections'], []).to_yaml())
            config = load_config([directory / POINT_YAML])
            for node in ('wec_body', 'actuator'):   # compiled (or loaded) before the run
                warm_up(config, node)
            path = directory / 'run.mcap' if task['record'] else None
            engine = Engine(config, path, directory / 'moordyn', trace=True)
            result = engine.run()
            row['steps [-]'] = result.steps
            row['engine_wall [s]'] = result.wall_time
            row['lab_time [s]'] = result.steps * config.schedule().dt_con_ns * 1e-9
            row['design_pretension_full [N]'] = task['pretension_full']
            row['line_length_full [m]'] = _line_length(directory, config)
            if result.steps > 1:       # step 0 holds MoorDyn's initialisation
                costs = np.array(result.step_times[1:]) * 1e6
                row['step_cost_mean [us]'] = float(costs.mean())
                row['step_cost_p99 [us]'] = float(np.percentile(costs, 99))
                dt_us = config.schedule().dt_con_ns * 1e-3
                row['realtime_margin [-]'] = float(dt_us / costs.mean())
            if result.exchanges:
                row['moordyn_per_exchange [us]'] = 1e6 * result.mooring_time / result.exchanges
            if result.end_reason != 'completed':
                row['error'] = result.end_reason
            else:
                row.update(figures(engine.trace, config, task['analysis'], task['pretension_full']))
            if path is not None and path.is_file():
                mcap = path.read_bytes()
    except Exception as exc:           # the point fails, the study goes on
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row['error'] = (f'{type(exc).__name__}: {" ".join(str(exc).split())} '
                        f'({Path(last.filename).name}:{last.lineno})')
    row['point_wall [s]'] = time.perf_counter() - start
    return {'row': row, 'mcap': mcap}
