"""The reference (monolithic) solution a hybrid test stands for.

The same body, waves and seed as a run of the rig, and the same MoorDyn line, coupled
directly: every body step, the body's true fairlead motion (Froude-scaled to full scale)
drives MoorDyn for one body step, and MoorDyn's force vector on the fairlead (scaled to lab)
acts on the body over the next step.  No actuator, no rate transition, no host latency, no
predictor, no sensor noise: what the rig would reproduce if its loop were perfect.

The coupling is the rig's own zero-order hold, at the body's step Δt = Δt_con / refine [s,
lab] (MoorDyn's step √λ·Δt at full scale), so `refine` = 2, 4, … shows how far the solution is
from converged (tests: halving the step moves heave and tension by < 0.5 % RMS).

The recording uses the rig's layout where it applies: `target/body_state`,
`host/fairlead_state` and `host/fairlead_force` every step (the answer to step k has
target_step k + 1), `target/body_wrench`, the events and the metadata (mode 'reference',
the refined dt_con_ns and exchange_every = 1), so `rths inspect`, export and the metrics read
it as they read a run.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import messages as msgs
from . import topics as t
from .body import WecBody
from .config import GLOBAL, RunConfig
from .mooring import Mooring, MooringError
from .rate_transition import FairleadSample
from .recording.writer import RunWriter
from .rigid_body import rotate
from .run_metadata import run_metadata

SENSOR_NOISE = ('position_noise', 'angle_noise', 'velocity_noise', 'angular_velocity_noise')


def reference_config(config: RunConfig, refine: int = 1) -> RunConfig:
    """The run's configuration as the monolithic system: body step Δt_con/refine, MoorDyn
    exchanged every step with no latency, no sensor noise."""
    if refine < 1 or config.sections[GLOBAL]['dt_con_ns'] % refine:
        raise ValueError(f'refine must be a positive divisor of dt_con_ns '
                         f'({config.sections[GLOBAL]["dt_con_ns"]} ns), got {refine}')
    sections = copy.deepcopy(config.sections)
    shared = sections[GLOBAL]
    shared['dt_con_ns'] //= refine
    shared['exchange_every'] = 1
    shared['host_latency_steps'] = 0
    for key in SENSOR_NOISE:
        sections['wec_body'][f'sensor.{key}'] = 0.0
    return RunConfig(sections, list(config.sources))


@dataclass
class LineWrench:
    """The line's wrench about the centre of gravity for step k (what body_wrench_msg
    records), lab scale [N, N m]."""

    step: int
    wrench: np.ndarray


@dataclass
class ReferenceResult:
    steps: int
    wall_time: float      # [s]
    end_reason: str
    mcap: Path | None
    dt: float             # body step [s, lab]
    heave: np.ndarray     # body heave per step [m, lab]
    tension: np.ndarray   # fairlead tension acting over each step [N, full]


class ReferenceSolution:
    """Body and MoorDyn line stepped together; `run()` records the solution."""

    def __init__(self, config: RunConfig, mcap_path: str | Path | None = None,
                 refine: int = 1, workdir: str | Path | None = None):
        self.config = reference_config(config, refine)
        self.refine = refine
        self.schedule = self.config.schedule()
        self.froude = self.config.froude()
        self.body = WecBody.from_config(self.config)
        self.mooring = Mooring.from_config(self.config, workdir)
        shared = self.config.sections[GLOBAL]
        self.arm_g = np.array(shared['fairlead'], dtype=float) - \
            np.array([0.0, 0.0, shared['centre_of_gravity_z']])
        duration = self.config.node('clock')['duration']
        self.total_steps = self.schedule.steps_for(duration)
        self.writer = None
        if mcap_path is not None:
            self.writer = RunWriter(mcap_path, run_metadata(self.config, 'reference'),
                                    self.config.node('recorder')['chunk_size'])

    def _record(self, topic: str, step: int, encode, *args) -> None:
        if self.writer is not None:
            self.writer.write(topic, self.schedule.time_ns(step), encode(*args))

    def line_wrench(self, step: int, force_full: np.ndarray, angles: np.ndarray) -> LineWrench:
        """MoorDyn's full-scale force on the fairlead as a lab-scale wrench about G."""
        force = self.froude.to_lab(np.asarray(force_full, dtype=float), 'force')
        a = rotate(float(angles[0]), float(angles[1]), float(angles[2]), self.arm_g)
        return LineWrench(step, np.array([force[0], force[1], force[2],
                                          a[1] * force[2] - a[2] * force[1],
                                          a[2] * force[0] - a[0] * force[2],
                                          a[0] * force[1] - a[1] * force[0]]))

    def run(self, progress=None) -> ReferenceResult:
        """Every step of the configured duration; `progress(step, total)` now and then."""
        sch = self.schedule
        start = time.perf_counter()
        end_reason = 'completed'
        wrench = None
        completed = 0
        heave, tension = np.zeros(self.total_steps), np.zeros(self.total_steps)
        try:
            for step in range(self.total_steps):
                self._record(t.STEP, step, msgs.step_msg, sch, step)
                body = self.body.step(step, None if wrench is None else wrench.wrench)
                self._record(t.BODY_STATE, step, msgs.body_state_msg, sch, body)
                sample = FairleadSample(step, step,
                                        self.froude.to_full(body.fairlead_position, 'length'),
                                        self.froude.to_full(body.fairlead_velocity, 'velocity'))
                self._record(t.FAIRLEAD_STATE, step, msgs.fairlead_state_msg, sch, sample)
                try:
                    if step == 0:
                        initial = self.mooring.start(sample)
                        self._record(t.FAIRLEAD_FORCE, step, msgs.fairlead_force_msg, sch,
                                     initial)
                        force = initial.force
                    wrench = self.line_wrench(step, force, body.position[3:])
                    heave[step], tension[step] = body.position[2], math.hypot(*force)
                    self._record(t.BODY_WRENCH, step, msgs.body_wrench_msg, sch, wrench)
                    answer = self.mooring.step(sample)
                except MooringError as exc:
                    end_reason = f'fault: {exc}'
                    self._record(t.EVENT, step, msgs.event_msg, sch, step, 'mooring', 'fault',
                                 str(exc))
                    break
                self._record(t.FAIRLEAD_FORCE, step, msgs.fairlead_force_msg, sch, answer)
                force = answer.force
                completed = step + 1
                if progress is not None and step % 5000 == 0:
                    progress(step, self.total_steps)
        finally:
            self.mooring.close()
            wall = time.perf_counter() - start
            if self.writer is not None:
                self.writer.end_run(sch, completed, 'reference', end_reason)
        return ReferenceResult(completed, wall, end_reason,
                               self.writer.path if self.writer else None,
                               sch.dt_con_ns * 1e-9, heave[:completed], tension[:completed])

