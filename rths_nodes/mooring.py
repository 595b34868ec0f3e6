"""Mooring solver: MoorDyn (PyPI `moordyn`) with the fairlead as a coupled point.

Full scale throughout.  The coupled point starts where the input file puts it; the rate
transition sends displacements from there.  MoorDyn takes the fairlead kinematics at the
start of each integration step (it moves the point on at that velocity through its own
substeps) and returns the line force on the body at the end of the step, Δt_int later.

MoorDyn writes its output files next to its input file, so the input is copied into a work
directory first; its log goes there too, and a failure raises MooringError with MoorDyn's
own last messages.  (Set `disableOutTime 1` in an input file's OPTIONS, as
config/tether.moordyn.txt does, or MoorDyn prints the time on stdout at every step.)
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import moordyn
import numpy as np

from . import moordyn_c
from .predictor import magnitude
from .rate_transition import FairleadSample, MooringAnswer
from .timing import Schedule

log = logging.getLogger(__name__)


class MooringError(RuntimeError):
    """MoorDyn failed or produced a non-physical force; the run must stop."""


@contextlib.contextmanager
def _console_to(path: Path):
    """Send the process's stdout/stderr (MoorDyn's C++ console output) to a file."""
    with open(path, 'ab') as sink:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


class Mooring:
    """The numerical core of the `mooring` node (no ROS)."""

    def __init__(self, input_file: str | os.PathLike, schedule: Schedule,
                 fail_on_tension: float = math.inf, workdir: str | os.PathLike | None = None):
        self.schedule = schedule
        self.fail_on_tension = fail_on_tension
        source = Path(input_file)
        if not source.is_file():
            raise MooringError(f'MoorDyn input file {source} does not exist')
        # a directory made here is this object's to remove on close(); a given one is the caller's
        self._own_workdir = not workdir
        self.workdir = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix='rths_moordyn_'))
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.input_file = self.workdir / source.name
        shutil.copyfile(source, self.input_file)
        self.log_file = self.workdir / 'moordyn.log'
        self._system = None
        self.origin: np.ndarray | None = None
        self.exchanges = 0
        self.solve_time = 0.0            # wall time inside MoorDyn's Step [s]

    @classmethod
    def from_config(cls, config, workdir=None) -> 'Mooring':
        params = config.node('mooring')
        return cls(config.resolve_path(params['input_file']), config.schedule(),
                   params['fail_on_tension'], workdir)

    def _moordyn_says(self) -> str:
        try:
            lines = self.log_file.read_text(errors='replace').strip().splitlines()
        except OSError:
            return '(no MoorDyn log)'
        interesting = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith('t =')]
        return ' | '.join(interesting[-4:]) if interesting else '(MoorDyn printed nothing)'

    def _check(self, force, what: str) -> np.ndarray:
        force = np.asarray(force, dtype=float)
        # the tension as the engine's compiled loop checks it [N]; a non-finite component
        # makes it non-finite, so the components are looked at only then (~2 us an exchange)
        tension = magnitude(force) if force.shape == (3,) else math.nan
        if not math.isfinite(tension) and (force.shape != (3,) or not np.isfinite(force).all()):
            raise MooringError(f'MoorDyn returned a non-finite fairlead force {force} at {what}; '
                               f'MoorDyn: {self._moordyn_says()}')
        if tension > self.fail_on_tension:
            raise MooringError(f'fairlead tension {tension:.6g} N at {what} exceeds '
                               f'mooring.fail_on_tension = {self.fail_on_tension:.6g} N '
                               '(line instability or a runaway body)')
        return force

    def start(self, sample: FairleadSample) -> MooringAnswer:
        """Create and initialise MoorDyn at the first fairlead state; the initial force."""
        with _console_to(self.log_file):
            try:
                self._system = moordyn.Create(str(self.input_file))
            except Exception as exc:   # the wrapper raises plain exceptions
                raise MooringError(f'MoorDyn could not load {self.input_file}: {exc}') from None
        if self._system is None:
            raise MooringError(f'MoorDyn could not load {self.input_file}; '
                               f'MoorDyn: {self._moordyn_says()}')
        # quiet on the console from here on; errors still go to the log file
        moordyn.SetVerbosity(self._system, moordyn.LEVEL_ERR)
        moordyn.SetLogFile(self._system, str(self.log_file))
        moordyn.SetLogLevel(self._system, moordyn.LEVEL_WRN)
        fairlead = moordyn.GetPoint(self._system, self._coupled_id())
        self.origin = np.array(moordyn.GetPointPos(fairlead))
        x, v = self.origin + sample.position, np.asarray(sample.velocity, dtype=float)
        with _console_to(self.log_file):
            err = moordyn.Init(self._system, x.tolist(), v.tolist())
        if err:
            raise MooringError(f'MoorDyn initialisation failed (error {err}); '
                               f'MoorDyn: {self._moordyn_says()}')
        point = moordyn.GetPoint(self._system, self._coupled_id())
        force = self._check(moordyn.GetPointForce(point), 'initialisation')
        return MooringAnswer(sample.step, sample.exchange, 0, force)

    def _coupled_id(self) -> int:
        for i in range(1, moordyn.GetNumberPoints(self._system) + 1):
            point = moordyn.GetPoint(self._system, i)
            if moordyn.GetPointType(point) == moordyn.POINT_TYPE_COUPLED:
                return i
        raise MooringError(f'{self.input_file} has no Coupled point for the fairlead')

    def step(self, sample: FairleadSample) -> MooringAnswer:
        """Advance one Δt_int from the sample's start-of-step kinematics."""
        if self._system is None:
            raise MooringError('mooring.step before mooring.start')
        j = sample.exchange
        x = (self.origin + sample.position).tolist()
        v = np.asarray(sample.velocity, dtype=float).tolist()
        tic = time.perf_counter()
        try:
            force = moordyn.Step(self._system, x, v, self.schedule.host_time(j),
                                 self.schedule.dt_int)
        except Exception as exc:
            raise self.step_failed(j, str(exc)) from None
        self.solve_time += time.perf_counter() - tic
        return self.answer(sample.step, j, force)

    def step_failed(self, exchange: int, detail: str) -> MooringError:
        """The error of a MoorDyn step that failed in integration step j."""
        return MooringError(f'MoorDyn failed in integration step {exchange}: {detail}; '
                            f'MoorDyn: {self._moordyn_says()}')

    def answer(self, step: int, exchange: int, force) -> MooringAnswer:
        """MoorDyn's force after integration step j, checked (MooringError if it is not
        finite or beyond fail_on_tension) and counted, as the answer for control step
        (j + 1)·N."""
        force = self._check(force, f'integration step {exchange} (control step {step})')
        self.exchanges += 1
        return MooringAnswer(step, exchange, (exchange + 1) * self.schedule.exchange_every,
                             force)

    def loop_system(self) -> tuple[int, np.ndarray]:
        """(the MoorDyn system's address, the coupled point's origin [m]) for the engine's
        compiled loop (rths_nodes.moordyn_c), after `start`."""
        if self._system is None:
            raise MooringError('mooring: the compiled loop starts after mooring.start')
        return moordyn_c.system_address(self._system), self.origin

    def close(self) -> None:
        """Close MoorDyn; remove the working directory if this object made it (a failure of
        MoorDyn's was raised with the last lines of its log, `_moordyn_says`)."""
        if self._system is not None:
            with _console_to(self.log_file):
                moordyn.Close(self._system)
            self._system = None
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)
