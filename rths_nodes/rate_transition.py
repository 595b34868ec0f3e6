"""Rate transition: the N-step counter, Froude scaling both ways and the force command.

Target side in (lab scale, every control step): the measured body motion.  Host side out
(full scale, every N steps): the fairlead displacement and velocity, extrapolated
`motion_lead` ahead when that is set (x + τ·v + ½τ²·a, v + τ·a, with a the tracked velocity's
change since the last exchange): compensation of the motion tracker's delay, so that the host
sees the body where it is rather than where the filtered measurement says it was.  Host side in: the
full-scale fairlead force, one target per exchange.  Target side out (every step): the
lab-scale force vector f from the predictor-corrector and its magnitude f_tot.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .froude import FroudeScaling
from .predictor import PHASE_HOLD, PredictorCorrector, magnitude
from .timing import Schedule


@njit(cache=True)
def led_motion(position, velocity, previous, lead, exchange_every, dt_con):
    """The tracked motion led by `lead` [s]: x + τ·v + ½τ²·a, v + τ·a, with a the velocity's
    change since the last exchange (`previous`, N·Δt_con before).  Shared by
    RateTransition.fairlead_sample and the engine's compiled loop."""
    acceleration = (velocity - previous) / (exchange_every * dt_con)
    return (position + lead * velocity + 0.5 * lead * lead * acceleration,
            velocity + lead * acceleration)


class FairleadSample(NamedTuple):
    """Full-scale fairlead kinematics sent to the host (displacement from equilibrium)."""

    step: int
    exchange: int
    position: np.ndarray    # (3,) [m, full]
    velocity: np.ndarray    # (3,) [m/s, full]


class MooringAnswer(NamedTuple):
    """Full-scale force of the line on the body, the target for control step target_step."""

    step: int
    exchange: int
    target_step: int
    force: np.ndarray       # (3,) [N, full]

    @property
    def tension(self) -> float:
        return math.hypot(*self.force)


class ForceCommandOut(NamedTuple):
    step: int
    force: np.ndarray       # (3,) lab-scale mooring force f [N]
    f_tot: float            # |f| [N]
    phase: int
    latest_target_step: int  # newest host target known at this step


class RateTransition:
    """The numerical core of the `rate_transition` node (no ROS)."""

    def __init__(self, schedule: Schedule, froude: FroudeScaling, predictor_order: int,
                 motion_lead: float = 0.0):
        self.schedule = schedule
        self.froude = froude
        self.order = predictor_order
        self.motion_lead = motion_lead         # τ [s]
        self._last_velocity: np.ndarray | None = None   # at the last exchange, lab [m/s]
        self.predictor: PredictorCorrector | None = None
        self.last_command: ForceCommandOut | None = None

    @classmethod
    def from_config(cls, config) -> 'RateTransition':
        params = config.node('rate_transition')
        return cls(config.schedule(), config.froude(), params['predictor_order'],
                   params['motion_lead'])

    def fairlead_sample(self, step: int, measured_position: np.ndarray,
                        measured_velocity: np.ndarray) -> FairleadSample | None:
        """On exchange steps: the measured fairlead motion at full scale, else None."""
        if not self.schedule.is_exchange(step):
            return None
        position = np.asarray(measured_position, dtype=float)
        velocity = np.asarray(measured_velocity, dtype=float)
        if self.motion_lead > 0.0:
            previous = velocity if self._last_velocity is None else self._last_velocity
            self._last_velocity = velocity
            position, velocity = led_motion(position, velocity, previous, self.motion_lead,
                                            self.schedule.exchange_every, self.schedule.dt_con)
        return FairleadSample(step, self.schedule.exchange_index(step),
                              self.froude.to_full(position, 'length'),
                              self.froude.to_full(velocity, 'velocity'))

    def needed_answers(self, step: int) -> list[int]:
        """The target_steps of the host answers step k needs before it can command."""
        needed = [0] if step == 0 else []
        if self.schedule.is_answer(step):
            needed.append((self.schedule.answered_exchange(step) + 1) *
                          self.schedule.exchange_every)
        return needed

    def lab_target(self, answer: MooringAnswer) -> np.ndarray:
        """A host answer's force at lab scale [N]."""
        return self.froude.to_lab(answer.force, 'force')

    def receive(self, answer: MooringAnswer) -> None:
        """Feed a host answer (the initial force first, then one per exchange)."""
        target = self.lab_target(answer)
        m = answer.target_step // self.schedule.exchange_every
        if answer.target_step == 0:
            self.predictor = PredictorCorrector(self.order, self.schedule.exchange_every, target)
            return
        if self.predictor is None:
            raise ValueError('rate_transition: a host answer arrived before the initial force')
        self.predictor.add_target(m, target)

    def scheduled_target(self, step: int) -> int:
        """target_step of the newest answer step k should have by the schedule: the answer
        to exchange j enters host_latency_steps after it (0 before the first one)."""
        if step < self.schedule.host_latency_steps:
            return 0
        return (self.schedule.answered_exchange(step) + 1) * self.schedule.exchange_every

    @property
    def latest_target_step(self) -> int:
        return self.predictor.latest_time * self.schedule.exchange_every

    def is_late(self, step: int) -> bool:
        """True when the host's answer that step k should have has not arrived (real time)."""
        return self.predictor is not None and \
            self.latest_target_step < self.scheduled_target(step)

    def command(self, step: int, hold: bool = False) -> ForceCommandOut:
        """The force command of step k: predicted or corrected; with `hold`, the previous
        step's command repeated (phase PHASE_HOLD), as when the host is late."""
        if self.predictor is None:
            raise ValueError(f'rate_transition: step {step} before the initial mooring force')
        if hold and self.last_command is not None:
            last = self.last_command
            out = ForceCommandOut(step, last.force, last.f_tot, PHASE_HOLD,
                                  self.latest_target_step)
        else:
            force, phase = self.predictor.command(step)
            out = ForceCommandOut(step, force, magnitude(force), phase,
                                  self.latest_target_step)
        self.last_command = out
        return out
