"""The engine: the graph's cores stepped in one process, in the graph's order, without DDS.

Same configuration and seed as a graph run give the same message payloads, because the
engine builds its messages with the same functions (rths_nodes.messages) from the same
cores: the nodes publish those bytes, the engine records them.  Used by tests, sweeps, fitting and
`rths run`.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path


from . import messages as msgs
from . import topics as t
from .actuator import Actuator
from .body import WecBody
from .config import RunConfig
from .mooring import Mooring, MooringError
from .rate_transition import RateTransition
from .recording.writer import RunWriter
from .run_metadata import run_metadata

log = logging.getLogger(__name__)


@dataclass
class EngineResult:
    steps: int                      # control steps completed
    wall_time: float                # [s]
    end_reason: str                 # 'completed', or the safe stop / fault that ended the run
    mcap: Path | None
    mooring_time: float = 0.0       # wall time spent in MoorDyn [s]
    exchanges: int = 0
    step_times: list = field(default_factory=list)   # wall time of each step [s]


class Engine:
    """Build every core from one RunConfig and step them in lock-step."""

    def __init__(self, config: RunConfig, mcap_path: str | Path | None = None,
                 workdir: str | Path | None = None):
        self.config = config
        self.schedule = config.schedule()
        self.body = WecBody.from_config(config)
        self.rate_transition = RateTransition.from_config(config)
        self.mooring = Mooring.from_config(config, workdir)
        self.actuator = Actuator.from_config(config)
        clock = config.node('clock')
        self.total_steps = self.schedule.steps_for(clock['duration'])
        self.participants = config.sections['/**']['participants']
        self.writer = None
        if mcap_path is not None:
            self.writer = RunWriter(mcap_path, run_metadata(config, 'engine'),
                                    config.node('recorder')['chunk_size'])

    def _record(self, topic: str, step: int, encode, *args) -> None:
        """Record encode(*args) on topic at step k; nothing is encoded without a writer."""
        if self.writer is not None:
            self.writer.write(topic, self.schedule.time_ns(step), encode(*args))

    def _recorder_done(self, step: int) -> None:
        """The StepDone the recorder would publish for step k (the other nodes report by
        their last output, clock.REPORTS; stepping in order, the engine needs no barrier)."""
        if self.writer is not None and 'recorder' in self.participants:
            self._record(t.STEP_DONE, step, msgs.step_done_msg, self.schedule, step,
                         'recorder')

    def _event(self, step: int, node: str, kind: str, reason: str) -> None:
        log.warning('%s at step %d (%s): %s', kind, step, node, reason)
        self._record(t.EVENT, step, msgs.event_msg, self.schedule, step, node, kind, reason)

    def run(self, progress=None, stop_signal=None) -> EngineResult:
        """Run every configured step; `progress(step, total)` is called now and then.
        `stop_signal()`, asked before every step, returns the name of a signal that asks the
        run to stop ('SIGINT', ...) or None: the run then ends after the step it is in, the
        recording closed whole with the signal in rths_run_end."""
        sch = self.schedule
        answers = {}
        wrench = None
        end_reason = 'completed'
        start = time.perf_counter()
        step = 0
        completed = 0
        interrupted = None
        try:
            step_times = []
            for step in range(self.total_steps):
                interrupted = stop_signal() if stop_signal is not None else None
                if interrupted:
                    end_reason = f'interrupted by {interrupted}'
                    break
                step_start = time.perf_counter()
                self._record(t.STEP, step, msgs.step_msg, sch, step)
                body = self.body.step(step, wrench)
                self._record(t.BODY_STATE, step, msgs.body_state_msg, sch, body)

                sample = self.rate_transition.fairlead_sample(
                    step, body.measured_fairlead_position, body.measured_fairlead_velocity)
                if sample is not None:
                    self._record(t.FAIRLEAD_STATE, step, msgs.fairlead_state_msg, sch, sample)
                    try:
                        new = [self.mooring.start(sample)] if step == 0 else []
                        new.append(self.mooring.step(sample))
                    except MooringError as exc:
                        end_reason = f'fault: {exc}'
                        self._event(step, 'mooring', 'fault', str(exc))
                        break
                    for answer in new:
                        answers[answer.target_step] = answer
                        self._record(t.FAIRLEAD_FORCE, step, msgs.fairlead_force_msg, sch,
                                     answer)
                for target_step in self.rate_transition.needed_answers(step):
                    self.rate_transition.receive(answers.pop(target_step))
                command = self.rate_transition.command(step)
                self._record(t.FORCE_COMMAND, step, msgs.force_command_msg, sch, command)

                out = self.actuator.step(step, command.f_tot, body.fairlead_position,
                                         body.fairlead_velocity, body.measured_fairlead_velocity,
                                         body.position[3:])
                self._record(t.ACTUATOR_STATE, step, msgs.actuator_state_msg, sch, out)
                self._record(t.BODY_WRENCH, step, msgs.body_wrench_msg, sch, out)
                if out.safe_stop:
                    self._event(step, 'actuator', 'safe_stop', out.safe_stop)
                self._recorder_done(step)
                wrench = out.wrench
                completed = step + 1
                step_times.append(time.perf_counter() - step_start)
                if out.safe_stop:
                    end_reason = f'safe_stop: {out.safe_stop}'
                    break
                if progress is not None and step % 5000 == 0:
                    progress(step, self.total_steps)
        finally:
            self.mooring.close()
            wall = time.perf_counter() - start
            if self.writer is not None and interrupted:
                self.writer.close({'rths_run_end': {'signal': interrupted,
                                                    'steps': str(completed)}})
            elif self.writer is not None:
                self.writer.end_run(sch, completed, 'clock', end_reason)
        return EngineResult(completed, wall, end_reason,
                            self.writer.path if self.writer else None, self.mooring.solve_time,
                            self.mooring.exchanges, step_times)
