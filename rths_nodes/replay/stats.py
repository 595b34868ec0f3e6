"""`rths inspect` numbers: topics, message counts, rates, duration, missing or repeated steps,
run metadata and events — from one read of the file, without decoding the data topics."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import topics as t
from ..recording.reader import run_end
from .recording import Recording, RecordingError, _ranges


@dataclass
class TopicStats:
    topic: str
    type_name: str
    count: int = 0
    first_step: int | None = None
    last_step: int | None = None
    rate: float = 0.0               # messages per second of simulated lab time [Hz]
    missing: list[int] = field(default_factory=list)     # steps without their message
    repeated: list[int] = field(default_factory=list)    # steps with more than expected
    decodable: str = ''             # '' or why the installed type cannot decode it


@dataclass
class InspectReport:
    path: str
    profile: str
    library: str
    size: int                       # [bytes]
    messages: int
    steps: int                      # distinct control steps with a message [-]
    first_step: int | None
    last_step: int | None
    duration: float                 # simulated lab time covered, (last − first + 1)·Δt_con [s]
    dt_con: float                   # [s]
    last_complete_step: int
    truncated: str | None
    end_reason: str
    wall_time: float | None         # from the clock's 'timing' event [s]
    topics: list[TopicStats]
    events: list[str]
    metadata: dict[str, dict[str, str]]

    def to_json(self) -> str:
        data = asdict(self)
        data['metadata'] = {k: v for k, v in self.metadata.items() if k != 'rths_config'}
        return json.dumps(data, indent=2)

    def text(self) -> str:
        run = self.metadata.get('rths_run', {})
        lines = [
            f'file:        {self.path} ({self.size / 1e6:.2f} MB, profile {self.profile!r}, '
            f'written by {self.library or "?"})',
            f'run:         mode {run.get("mode", "?")}, seed {run.get("seed", "?")}, '
            f'scale {run.get("scale", "?")}; {self.end_reason}',
            f'steps:       {self.first_step}..{self.last_step} ({self.steps} steps, '
            f'dt_con {self.dt_con * 1e3:g} ms)' if self.steps else 'steps:       none',
            f'duration:    {self.duration:.3f} s simulated (lab)'
            + (f', {self.wall_time:.2f} s wall, real-time factor '
               f'{self.duration / self.wall_time:.2f}x' if self.wall_time else ''),
            f'messages:    {self.messages}',
        ]
        if self.truncated:
            lines.append(f'TRUNCATED:   {self.truncated}; last complete step '
                         f'{self.last_complete_step}')
        width = max((len(s.topic) for s in self.topics), default=5)
        lines.append('')
        lines.append(f'{"topic":<{width}}  {"type":<34} {"count":>7} {"rate [Hz]":>10}  steps')
        for s in self.topics:
            span = f'{s.first_step}..{s.last_step}' if s.count else '-'
            lines.append(f'{s.topic:<{width}}  {s.type_name:<34} {s.count:>7} {s.rate:>10.2f}  '
                         f'{span}')
        for s in self.topics:
            if s.missing:
                lines.append(f'MISSING  {s.topic}: {len(s.missing)} steps ({_ranges(s.missing)})')
            if s.repeated:
                lines.append(f'REPEATED {s.topic}: {len(s.repeated)} steps '
                             f'({_ranges(s.repeated)})')
            if s.decodable:
                lines.append(f'UNDECODABLE {s.topic}: {s.decodable}')
        if not any(s.missing or s.repeated for s in self.topics):
            lines.append('no missing or repeated steps')
        lines += [f'event:       {e}' for e in self.events]
        return '\n'.join(lines)


def end_of_run(rec: Recording, events: list) -> str:
    """How the run ended (rths_nodes.recording.reader.run_end), with the step of its end
    event when it has one."""
    reason = run_end(rec.metadata, bool(rec.truncated), events)
    ends = [e for e in events if e.kind == 'end']
    if ends and ends[-1].reason == reason:
        return f'ended: {reason} at step {ends[-1].step}'
    end = rec.metadata.get('rths_run_end', {})
    if end.get('end_reason') == reason:
        return f'ended: {reason} ({end.get("steps")} steps)'
    return reason


def inspect(source: str | Path | Recording) -> InspectReport:
    """The inspect summary of a recording (a path, or a Recording already open)."""
    rec = source if isinstance(source, Recording) else Recording(source)
    contents = rec.load([t.EVENT] if t.EVENT in rec.topic_types() else ())
    stats = {c.topic: TopicStats(c.topic, c.type_name) for c in rec.channels.values()}
    steps = np.zeros(0, dtype=np.int64)
    for name, data in contents.topics.items():
        s = stats[name]
        s.count = len(data)
        if s.count:
            s.first_step, s.last_step = int(data.step.min()), int(data.step.max())
            steps = np.union1d(steps, data.step)
    records = rec.decoded(t.EVENT) if t.EVENT in contents.topics else []
    events, wall_time = [], None
    for e in records:
        if e.kind == 'end':
            continue
        if e.kind == 'timing':
            fields = dict(item.split('=', 1) for item in e.reason.split() if '=' in item)
            wall_time = float(fields['wall_time_s']) if 'wall_time_s' in fields else None
        events.append(f'{e.kind} at step {e.step} ({e.node}): {e.reason}')
    dt = rec.dt_con_ns / 1e9
    first, last = (int(steps[0]), int(steps[-1])) if steps.size else (None, None)
    duration = (last - first + 1) * dt if steps.size else 0.0
    # a cut file's incomplete tail is the truncation, reported as such, not as missing steps
    upto = rec.account.last_complete_step() if rec.truncated else None
    for topic in rec.account.checked_topics():
        stats[topic].missing, stats[topic].repeated = rec.account.gaps(topic, upto)
    for s in stats.values():
        s.rate = s.count / duration if duration else 0.0
        try:
            rec.message_type(s.topic)
        except RecordingError as exc:
            s.decodable = str(exc).split(': ', 1)[-1]
    return InspectReport(str(rec.path), rec.profile or '', rec.library, rec.path.stat().st_size,
                         rec.message_count, int(steps.size), first, last, duration, dt,
                         rec.account.last_complete_step(), rec.truncated,
                         end_of_run(rec, records), wall_time,
                         sorted(stats.values(), key=lambda s: s.topic), events, rec.metadata)
