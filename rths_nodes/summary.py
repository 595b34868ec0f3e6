"""The run summary printed after every run, computed from the MCAP file alone."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from . import topics as t
from .froude import FroudeScaling
from .recording.reader import read_recording, run_end


@dataclass
class RunSummary:
    path: Path
    steps: int
    simulated_time: float           # [s, lab]
    wall_time: float | None         # [s]
    heave_min: float                # [m, lab]
    heave_max: float
    tension_lab: tuple[float, float, float]    # mean, max, min [N]
    tension_full: tuple[float, float, float]   # [N]
    tracking_rms: float             # RMS of f_command − f_out [N]
    tracking_max: float
    end_reason: str
    events: list[str]

    @property
    def real_time_factor(self) -> float | None:
        if not self.wall_time:
            return None
        return self.simulated_time / self.wall_time

    def text(self) -> str:
        rtf = self.real_time_factor
        lab, full = self.tension_lab, self.tension_full
        lines = [
            f'run:                 {self.end_reason}',
            f'steps:               {self.steps}',
            f'simulated time:      {self.simulated_time:.3f} s (lab)',
            'wall time:           ' + (f'{self.wall_time:.2f} s' if self.wall_time else 'n/a'),
            'real-time factor:    ' + (f'{rtf:.2f}x' if rtf else 'n/a'),
            f'body heave range:    {self.heave_min * 1000:+.1f} .. {self.heave_max * 1000:+.1f} mm'
            ' (lab)',
            f'tether tension lab:  mean {lab[0]:.2f} N, max {lab[1]:.2f} N, min {lab[2]:.2f} N',
            f'tether tension full: mean {full[0] / 1e3:.1f} kN, max {full[1] / 1e3:.1f} kN, '
            f'min {full[2] / 1e3:.1f} kN',
            f'force tracking:      RMS error {self.tracking_rms:.3f} N, '
            f'max {self.tracking_max:.3f} N',
        ]
        shown = self.events[:8]
        lines += [f'event:               {e}' for e in shown]
        if len(self.events) > len(shown):
            lines.append(f'event:               ... and {len(self.events) - len(shown)} more '
                         '(rths inspect lists them all)')
        lines.append(f'recording:           {self.path}')
        return '\n'.join(lines)


def summarize(path: str | Path, froude: FroudeScaling | None = None,
              wall_time: float | None = None, dt_con: float | None = None) -> RunSummary:
    """Summary of a run from its recording; f_out is the load cell's (lab) tension.

    A cut file is summarised from its readable prefix (with the shared warning)."""
    contents = read_recording(path, [t.BODY_STATE, t.ACTUATOR_STATE, t.EVENT])
    if froude is None or dt_con is None:
        run = contents.metadata.get('rths_config')
        config = yaml.safe_load(run['yaml'])['/**']['ros__parameters'] if run else {}
        froude = froude or FroudeScaling(config.get('scale', 12.0), config.get('rho_full', 1025.0),
                                         config.get('rho_lab', 1000.0))
        dt_con = dt_con or config.get('dt_con_ns', 2_000_000) * 1e-9
    actuator = contents.topics.get(t.ACTUATOR_STATE)
    if actuator is None or not len(actuator):
        raise ValueError(f'{path}: no actuator states recorded')
    for topic in (t.BODY_STATE, t.ACTUATOR_STATE, t.EVENT):
        if topic in contents.topics:
            contents.message_type(topic)
    body = contents.topics[t.BODY_STATE].columns() if t.BODY_STATE in contents.topics else {}
    states = actuator.columns()
    heave = body['position'][:, 2] if body else np.zeros(1)
    steps = len(np.unique(body['step'])) if body else 0
    f_out, errors = states['f_out'], states['tracking_error']
    records = contents.topics[t.EVENT].decoded() if t.EVENT in contents.topics else []
    events = []
    for msg in records:
        if msg.kind == 'end':
            continue
        if msg.kind == 'timing':
            fields = dict(item.split('=', 1) for item in msg.reason.split() if '=' in item)
            if wall_time is None and 'wall_time_s' in fields:
                wall_time = float(fields['wall_time_s'])
            if int(fields.get('overruns', 0)):
                events.append(f'{fields["overruns"]} real-time overruns')
        else:
            events.append(f'{msg.kind} at step {msg.step} ({msg.node}): {msg.reason}')
    if contents.cut:
        events.append(contents.warning)
    lab = (float(f_out.mean()), float(f_out.max()), float(f_out.min()))
    full = tuple(float(froude.to_full(v, 'force')) for v in lab)
    return RunSummary(Path(path), steps, steps * dt_con, wall_time,
                      float(heave.min()), float(heave.max()), lab, full,
                      float(math.sqrt(np.mean(errors ** 2))), float(np.abs(errors).max()),
                      run_end(contents.metadata, contents.cut, records), events)
