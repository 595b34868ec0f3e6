"""Which part of a recording to replay, and when each step is due (no ROS here).

A bound is a control step ('250') or a simulated lab time with a unit ('0.5s', '500ms').
`--start` is inclusive (the first step at or after it), `--end` is inclusive (the last step at
or before it), like `ros2 bag play --start-offset` / `--playback-until-timestamp` but on the
run's own time axis, which starts at step 0 = 0 s.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

_BOUND = re.compile(r'^\s*(?P<value>[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(?P<unit>s|ms|)\s*$')


@dataclass(frozen=True)
class Bound:
    step: int | None = None         # control step k [-]
    time_ns: int | None = None      # simulated lab time [ns]

    def as_step(self, dt_con_ns: int, side: str) -> int:
        """The step this bound selects: the first at/after it ('start') or the last at/before
        it ('end')."""
        if self.step is not None:
            return self.step
        ratio = self.time_ns / dt_con_ns
        return math.ceil(ratio - 1e-9) if side == 'start' else math.floor(ratio + 1e-9)


def parse_bound(text: str) -> Bound:
    """'250' -> step 250; '0.5s' / '500ms' -> simulated time [ns]."""
    match = _BOUND.match(text)
    if not match:
        raise ValueError(f'{text!r} is neither a step (e.g. 250) nor a time with its unit '
                         '(e.g. 0.5s or 500ms)')
    value, unit = match['value'], match['unit']
    if not unit:
        if not value.isdigit():
            raise ValueError(f'{text!r}: a step is a whole number; a time needs its unit '
                             f'({value}s)')
        return Bound(step=int(value))
    seconds = float(value) * (1e-3 if unit == 'ms' else 1.0)
    return Bound(time_ns=int(round(seconds * 1e9)))


@dataclass(frozen=True)
class StepRange:
    first: int                      # inclusive [-]
    last: int | None                # inclusive, None = to the end [-]

    def __contains__(self, step: int) -> bool:
        return step >= self.first and (self.last is None or step <= self.last)

    def past(self, step: int) -> bool:
        return self.last is not None and step > self.last


def step_range(start: str | None, end: str | None, dt_con_ns: int) -> StepRange:
    first = parse_bound(start).as_step(dt_con_ns, 'start') if start else 0
    last = parse_bound(end).as_step(dt_con_ns, 'end') if end else None
    if last is not None and last < first:
        raise ValueError(f'--end {end} comes before --start {start}: nothing to replay')
    return StepRange(first, last)


@dataclass(frozen=True)
class Pacing:
    """When step k is due, in wall seconds after the first replayed step.

    rate None: lock-step (no clock; each step waits for its acknowledgements).
    rate r > 0: r times real time on the lab time axis (Δt_con of simulated time takes
    Δt_con / r of wall time)."""

    rate: float | None
    dt_con_ns: int
    first: int

    def __post_init__(self):
        if self.rate is not None and not (self.rate > 0 and math.isfinite(self.rate)):
            raise ValueError(f'--rate {self.rate}: must be a positive, finite factor of real time')

    def due(self, step: int) -> float | None:
        """Wall time [s] from the start at which step k is due (None in lock-step)."""
        if self.rate is None:
            return None
        return (step - self.first) * self.dt_con_ns / 1e9 / self.rate
