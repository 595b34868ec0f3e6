"""The engine: the graph's cores stepped in one process, in the graph's order, without DDS.

Same configuration and seed as a graph run give the same message payloads, because the
engine builds its messages with the same functions (rths_nodes.messages) from the same
cores: the nodes publish those bytes, the engine records them.  After step 0, the steps run
CHUNK_STEPS at a time in one compiled call (rths_nodes.engine_loop), host exchanges
included, on the cores' own state with the kernels the nodes call step by step; a body with
the convolution memory, `compiled=False`, or a MoorDyn whose C library cannot be found
steps one step at a time through the cores' step methods.  Used by tests, sweeps, studies,
fitting and `rths run`.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import engine_loop
from . import message_rows
from . import messages as msgs
from . import topics as t
from .actuator import Actuator, ActuatorOutput
from . import moordyn_c
from .body import EXCITATION_BLOCK, OBSERVED, BodyOutput, WecBody, body_output
from .config import RunConfig
from .mooring import Mooring, MooringError
from .rate_transition import FairleadSample, ForceCommandOut, MooringAnswer, RateTransition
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
    load_time: float = 0.0          # loading the compiled loop (numba's cache), not a step [s]


class EngineTrace:
    """What a study's figures need of a run, kept step by step as the engine makes it
    (lab scale): the body's position (6) [m, rad], the force command f_tot [N], the load
    cell's reading f_out [N], the line force on the body (3) [N], and the host's answers."""

    def __init__(self):
        self._position, self._f_command, self._f_out, self._line_force = [], [], [], []
        self.answers: list[MooringAnswer] = []

    def add_bodies(self, rows: np.ndarray) -> None:
        """Body rows as _observe writes them (n, ≥ 6)."""
        self._position.append(np.array(rows[:, :6]))

    def add_controls(self, f_command: np.ndarray, f_out: np.ndarray,
                     line_force: np.ndarray) -> None:
        self._f_command.append(np.array(f_command, dtype=float).reshape(-1))
        self._f_out.append(np.array(f_out, dtype=float).reshape(-1))
        self._line_force.append(np.array(line_force, dtype=float).reshape(-1, 3))

    @staticmethod
    def _joined(parts, width=None) -> np.ndarray:
        if not parts:
            return np.zeros((0, width)) if width else np.zeros(0)
        return np.concatenate(parts)

    @property
    def position(self) -> np.ndarray:
        return self._joined(self._position, 6)

    @property
    def f_command(self) -> np.ndarray:
        return self._joined(self._f_command)

    @property
    def f_out(self) -> np.ndarray:
        return self._joined(self._f_out)

    @property
    def line_force(self) -> np.ndarray:
        return self._joined(self._line_force, 3)


class Engine:
    """Build every core from one RunConfig and step them in lock-step."""

    def __init__(self, config: RunConfig, mcap_path: str | Path | None = None,
                 workdir: str | Path | None = None, compiled: bool = True,
                 trace: bool = False):
        self.config = config
        self.schedule = config.schedule()
        self.body = WecBody.from_config(config)
        self.rate_transition = RateTransition.from_config(config)
        self.mooring = Mooring.from_config(config, workdir)
        self.actuator = Actuator.from_config(config)
        self.compiled = compiled and self.body.compiled and moordyn_c.step_address() is not None
        self.trace = EngineTrace() if trace else None
        clock = config.node('clock')
        self.total_steps = self.schedule.steps_for(clock['duration'])
        self.participants = config.sections['/**']['participants']
        self.writer = None
        if mcap_path is not None:
            self.writer = RunWriter(mcap_path, run_metadata(config, 'engine'),
                                    config.node('recorder')['chunk_size'], background=True)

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
        `stop_signal()`, asked before every step (every chunk of the compiled loop), returns
        the name of a signal that asks the run to stop ('SIGINT', ...) or None: the run then
        ends after the step (chunk) it is in, the recording closed whole with the signal in
        rths_run_end."""
        self._answers = {}
        self._end_reason = 'completed'
        self._completed = 0
        self._step_times = []
        self._load_time = 0.0
        interrupted = None
        start = time.perf_counter()
        try:
            if self.compiled:
                interrupted = self._run_compiled(progress, stop_signal)
            else:
                interrupted = self._run_steps(progress, stop_signal)
        finally:
            self.mooring.close()
            wall = time.perf_counter() - start
            if self.writer is not None and interrupted:
                self.writer.close({'rths_run_end': {'signal': interrupted,
                                                    'steps': str(self._completed)}})
            elif self.writer is not None:
                self.writer.end_run(self.schedule, self._completed, 'clock', self._end_reason)
        return EngineResult(self._completed, wall, self._end_reason,
                            self.writer.path if self.writer else None, self.mooring.solve_time,
                            self.mooring.exchanges, self._step_times, self._load_time)

    def _interrupted(self, stop_signal) -> str | None:
        interrupted = stop_signal() if stop_signal is not None else None
        if interrupted:
            self._end_reason = f'interrupted by {interrupted}'
        return interrupted

    def _run_steps(self, progress, stop_signal) -> str | None:
        """Every step by the cores' own step methods, as the nodes call them."""
        wrench = None
        for step in range(self.total_steps):
            interrupted = self._interrupted(stop_signal)
            if interrupted:
                return interrupted
            step_start = time.perf_counter()
            out = self._step(step, wrench)
            self._step_times.append(time.perf_counter() - step_start)
            if out is None or out.safe_stop:
                return None
            wrench = out.wrench
            if progress is not None and step % 5000 == 0:
                progress(step, self.total_steps)
        return None

    def _step(self, step: int, wrench):
        """Step k by the cores: body, exchange, command, actuator.  Returns the actuator's
        output, or None when the mooring faulted (the run ends)."""
        sch = self.schedule
        self._record(t.STEP, step, msgs.step_msg, sch, step)
        body = self._last_body = self.body.step(step, wrench)
        self._record(t.BODY_STATE, step, msgs.body_state_msg, sch, body)
        if self.trace is not None:
            self.trace.add_bodies(body.position[None, :])
        if not self._exchange(step, body):
            return None
        for target_step in self.rate_transition.needed_answers(step):
            self.rate_transition.receive(self._answers.pop(target_step))
        command = self.rate_transition.command(step)
        out = self.actuator.step(step, command.f_tot, body.fairlead_position,
                                 body.fairlead_velocity, body.measured_fairlead_velocity,
                                 body.position[3:])
        self._record_control(step, command, out)
        if self.trace is not None:
            self.trace.add_controls(out.f_command, out.f_out, out.wrench[:3])
        return out

    def _exchange(self, step: int, body: BodyOutput) -> bool:
        """On an exchange step: the sample to the host, MoorDyn, its answers kept for the
        steps they enter at.  False when the mooring faulted (the run ends)."""
        sch = self.schedule
        sample = self.rate_transition.fairlead_sample(
            step, body.measured_fairlead_position, body.measured_fairlead_velocity)
        if sample is None:
            return True
        self._record(t.FAIRLEAD_STATE, step, msgs.fairlead_state_msg, sch, sample)
        try:
            new = [self.mooring.start(sample)] if step == 0 else []
            new.append(self.mooring.step(sample))
        except MooringError as exc:
            self._end_reason = f'fault: {exc}'
            self._event(step, 'mooring', 'fault', str(exc))
            return False
        for answer in new:
            self._answers[answer.target_step] = answer
            if self.trace is not None:
                self.trace.answers.append(answer)
            self._record(t.FAIRLEAD_FORCE, step, msgs.fairlead_force_msg, sch, answer)
        return True

    def _record_control(self, step: int, command: ForceCommandOut, out: ActuatorOutput):
        """The command and the actuator's output of step k, recorded; a safe stop ends the
        run after it."""
        sch = self.schedule
        self._record(t.FORCE_COMMAND, step, msgs.force_command_msg, sch, command)
        self._record(t.ACTUATOR_STATE, step, msgs.actuator_state_msg, sch, out)
        self._record(t.BODY_WRENCH, step, msgs.body_wrench_msg, sch, out)
        if out.safe_stop:
            self._event(step, 'actuator', 'safe_stop', out.safe_stop)
            self._end_reason = f'safe_stop: {out.safe_stop}'
        self._recorder_done(step)
        self._completed = step + 1

    def _run_compiled(self, progress, stop_signal) -> str | None:
        """Step 0 by the cores, then CHUNK_STEPS at a time in engine_loop.run_chunk.  Every
        step's wall time after step 0 is its chunk's (recording included) shared equally
        among the chunk's steps; loading the compiled loop is the result's load_time."""
        total = self.total_steps
        signal = self._interrupted(stop_signal) if total else None
        if total == 0 or signal:
            return signal
        start = time.perf_counter()
        out = self._step(0, None)
        self._step_times.append(time.perf_counter() - start)
        running = out is not None and not out.safe_stop and total > 1
        if running:
            start = time.perf_counter()
            chunks = _Chunks(self, out.wrench)
            chunks.run(1, 1)                        # loads the compiled code, steps nothing
            self._load_time = time.perf_counter() - start
        first, last_progress = 1, 0
        while running and first < total:
            signal = self._interrupted(stop_signal)
            if signal:
                return signal
            start = time.perf_counter()
            stop = min(first + CHUNK_STEPS, total)
            status, last = chunks.run(first, stop)
            self._record_chunk(chunks, first, status, last)
            steps = last - first + 1
            self._step_times.extend([(time.perf_counter() - start) / steps] * steps)
            running = status == engine_loop.COMPLETED
            first = stop
            if progress is not None and running and first - last_progress >= 5000:
                progress(first, total)
                last_progress = first
        return None

    def _record_chunk(self, chunks: '_Chunks', first: int, status: int, last: int) -> None:
        """Record (and trace) what a chunk made, in the order the step-by-step path records
        it: the completed steps as one block (rths_nodes.message_rows), a last step that
        tripped the interlock or faulted in the mooring message by message; that ends the
        run."""
        complete = last if status == engine_loop.COMPLETED else last - 1
        exchanges = len(self._exchange_steps(first, complete))
        if self.trace is not None:
            commanded = slice(0, (last if status == engine_loop.TRIPPED else complete)
                              - first + 1)
            self.trace.add_bodies(chunks.body_out[:last - first + 1])
            self.trace.add_controls(chunks.command_out[commanded, 3],
                                    chunks.actuator_out[commanded, 3],
                                    chunks.actuator_out[commanded, 6:9])
            answered = self._exchange_steps(first, last if status not in FAULTS else complete)
            for e, k in enumerate(answered):
                self.trace.answers.append(chunks.answer(e, k))
        if self.writer is not None and complete >= first:
            self.writer.write_block(*message_rows.chunk_block(
                self.schedule, first, complete, chunks.body_out, chunks.command_out,
                chunks.actuator_out, chunks.taus_out, chunks.sample_out, chunks.answer_out,
                'recorder' in self.participants))
        self._completed = complete + 1
        if status != engine_loop.COMPLETED:
            self._record_last_step(chunks, first, status, last, exchanges)

    def _exchange_steps(self, first: int, last: int) -> range:
        """The exchange steps among first .. last."""
        n = self.schedule.exchange_every
        return range(-(-first // n) * n, last + 1, n)

    def _record_last_step(self, chunks: '_Chunks', first: int, status: int, step: int,
                          exchange: int) -> None:
        """Step k of a chunk that ended on it (a trip or a mooring fault), message by
        message; `exchange`: the chunk's exchanges before it."""
        sch = self.schedule
        row = step - first
        self._record(t.STEP, step, msgs.step_msg, sch, step)
        self._record(t.BODY_STATE, step, msgs.body_state_msg, sch, chunks.body(row, step))
        if step % sch.exchange_every == 0:
            self._record(t.FAIRLEAD_STATE, step, msgs.fairlead_state_msg, sch,
                         chunks.sample(exchange, step))
            if status in FAULTS:
                self._mooring_fault(chunks, status, exchange, step)
                return
            self._record(t.FAIRLEAD_FORCE, step, msgs.fairlead_force_msg, sch,
                         chunks.answer(exchange, step))
        self._record_control(step, *chunks.control(row, step, True))

    def _mooring_fault(self, chunks: '_Chunks', status: int, exchange: int, step: int):
        """End the run on the mooring's fault at exchange step k, with the mooring core's
        own message."""
        j = step // self.schedule.exchange_every
        if status == engine_loop.MOORDYN_FAILED:
            exc = self.mooring.step_failed(j, 'MoorDyn reported an error integrating')
        else:
            try:          # the loop checked with the mooring's own functions: it raises
                self.mooring.answer(step, j, chunks.answer_out[exchange])
            except MooringError as error:
                exc = error
            else:
                raise RuntimeError(f'engine: the compiled loop stopped on fault {status} at '
                                   f'step {step}, which the mooring core does not see')
        self._end_reason = f'fault: {exc}'
        self._event(step, 'mooring', 'fault', str(exc))


CHUNK_STEPS = 500                     # control steps per compiled call (1 s of lab time)
FAULTS = (engine_loop.MOORDYN_FAILED, engine_loop.NOT_FINITE, engine_loop.OVER_TENSION)


class _Chunks:
    """The arrays engine_loop.run_chunk works on for one engine: the cores' state (their
    own arrays), the host exchange's, the predictor's targets, and one chunk's outputs."""

    def __init__(self, engine: Engine, wrench: np.ndarray):
        self.engine = engine
        sch = engine.schedule
        body, actuator, rate = engine.body, engine.actuator, engine.rate_transition
        self.wrench = np.array(wrench, dtype=float)
        self.body_arrays = body.loop_arrays()
        self.actuator_arrays = actuator.loop_arrays()
        self.limits = actuator.loop_limits()
        self.carried = actuator.loop_carried()
        predictor = rate.predictor
        self.predictor = (predictor._stack.copy(), np.array([predictor.latest_time]))
        size = sch.host_latency_steps // sch.exchange_every + 2
        self.queue = (np.zeros(size, dtype=np.int64), np.zeros((size, 3)),
                      np.zeros(2, dtype=np.int64))
        for answer in sorted(engine._answers.values(), key=lambda a: a.target_step):
            engine_loop.queue_push(self.queue, sch.answer_step(answer.exchange),
                                   rate.lab_target(answer))
        engine._answers.clear()
        system, origin = engine.mooring.loop_system()
        froude = rate.froude
        self.solve_ns = np.zeros(1, dtype=np.int64)
        self.last_velocity = np.zeros(3)
        self.has_last = np.zeros(1, dtype=np.bool_)
        if rate._last_velocity is not None:
            self.last_velocity[:] = rate._last_velocity
            self.has_last[0] = True
        self.host = (moordyn_c.step_address(), system, np.array(origin, dtype=float),
                     float(sch.dt_int), int(sch.exchange_every), int(sch.host_latency_steps),
                     float(sch.dt_con), float(rate.motion_lead), self.last_velocity,
                     self.has_last, float(froude.factor('length')),
                     float(froude.factor('velocity')), float(froude.factor('force')),
                     float(engine.mooring.fail_on_tension), moordyn_c.clock_address(),
                     moordyn_c.new_timespec(), self.solve_ns, np.zeros(1), np.zeros(1),
                     np.zeros(3))
        n = CHUNK_STEPS
        self.body_out = np.empty((n, engine_loop.BODY_COLUMNS))
        self.command_out = np.empty((n, engine_loop.COMMAND_COLUMNS))
        self.actuator_out = np.empty((n, engine_loop.ACTUATOR_COLUMNS))
        self.taus_out = np.empty((n, actuator.substeps))
        exchanges = n // sch.exchange_every + 1
        self.sample_out = np.empty((exchanges, engine_loop.SAMPLE_COLUMNS))
        self.answer_out = np.empty((exchanges, 3))

    def _waves(self, first: int, stop: int) -> tuple:
        """The excitation blocks B(first) .. B(stop − 1) read, stacked."""
        body = self.engine.body
        low = 2 * (first - 1) // EXCITATION_BLOCK
        high = max(2 * (stop - 1) // EXCITATION_BLOCK, low)
        blocks = [body.wave_block(b) for b in range(low, high + 1)]
        return (low, np.stack([b[0] for b in blocks]), np.stack([b[1] for b in blocks]),
                np.stack([b[2] for b in blocks]))

    def run(self, first: int, stop: int) -> tuple[int, int]:
        """Steps first .. stop − 1 (engine_loop.run_chunk); the cores brought up to date.
        Returns (status, last step worked on)."""
        engine = self.engine
        body, actuator, rate, mooring = (engine.body, engine.actuator,
                                         engine.rate_transition, engine.mooring)
        n = stop - first
        solved_before = int(self.solve_ns[0])
        status, last = engine_loop.run_chunk(
            first, stop, self.wrench, self.body_arrays, self._waves(first, stop),
            body.noise.take(n), self.host, self.queue, self.predictor, self.actuator_arrays,
            self.limits, self.carried, actuator.load_cell.take(n),
            self.body_out, self.command_out, self.actuator_out, self.taus_out,
            self.sample_out, self.answer_out)
        if n == 0:
            return status, last
        done = len(engine._exchange_steps(first, last)) - int(status in FAULTS)
        mooring.exchanges += done
        mooring.solve_time += (int(self.solve_ns[0]) - solved_before) * 1e-9
        body.after_loop(last)
        commanded_last = last - 1 if status in FAULTS else last
        if commanded_last >= first:
            actuator.after_loop(commanded_last, self.carried)
        rate.predictor.set_targets(self.predictor[0], int(self.predictor[1][0]))
        if self.has_last[0]:
            rate._last_velocity = self.last_velocity.copy()
        return status, last

    def body(self, row: int, step: int) -> BodyOutput:
        """The body's output of step k from body_out[row]."""
        return body_output(step, self.body_out[row, :OBSERVED].copy(),
                           self.body_out[row, OBSERVED])

    def sample(self, exchange: int, step: int) -> FairleadSample:
        """The chunk's exchange number `exchange` (at step k) as the sample to the host."""
        row = self.sample_out[exchange]
        return FairleadSample(step, step // self.engine.schedule.exchange_every,
                              row[:3].copy(), row[3:].copy())

    def answer(self, exchange: int, step: int) -> MooringAnswer:
        """The host's answer to the chunk's exchange number `exchange` (at step k)."""
        j = step // self.engine.schedule.exchange_every
        return MooringAnswer(step, j, (j + 1) * self.engine.schedule.exchange_every,
                             self.answer_out[exchange].copy())

    def control(self, row: int, step: int, tripped: bool
                ) -> tuple[ForceCommandOut, ActuatorOutput]:
        """The command and the actuator's output of step k from row `row` of the outputs."""
        c, a = self.command_out[row], self.actuator_out[row]
        command = ForceCommandOut(step, c[:3].copy(), float(c[3]), int(c[4]), int(c[5]))
        reason = self.engine.actuator.interlock_reason(c[3], a[13]) if tripped else ''
        out = self.engine.actuator.output(step, float(c[3]), a.copy(),
                                          self.taus_out[row].copy(), reason)
        return command, out
