"""Core outputs <-> ROS messages.  The nodes and the engine both use exactly these
functions, so a payload depends only on the core's numbers (the determinism contract)."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from rths_interfaces.msg import (ActuatorState, BodyState, BodyWrench, FairleadForce,
                                 FairleadState, ForceCommand, RunEvent, Step, StepDone)
from std_msgs.msg import Header

from .actuator import ActuatorOutput
from .body import BodyOutput
from .rate_transition import FairleadSample, ForceCommandOut, MooringAnswer
from .timing import NS_PER_S, Schedule

LAB_FRAME = 'flume'
FULL_FRAME = 'mooring'


def header(schedule: Schedule, step: int, frame: str = LAB_FRAME) -> Header:
    sec, nanosec = divmod(schedule.time_ns(step), NS_PER_S)
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame)


def step_msg(schedule: Schedule, step: int) -> Step:
    return Step(header=header(schedule, step), step=step)


def step_done_msg(schedule: Schedule, step: int, node: str) -> StepDone:
    return StepDone(header=header(schedule, step), step=step, node=node)


def event_msg(schedule: Schedule, step: int, node: str, kind: str, reason: str) -> RunEvent:
    return RunEvent(header=header(schedule, step), step=step, node=node, kind=kind,
                    reason=reason)


def body_state_msg(schedule: Schedule, out: BodyOutput) -> BodyState:
    return BodyState(header=header(schedule, out.step), step=out.step,
                     position=out.position, velocity=out.velocity,
                     measured_position=out.measured_position,
                     measured_velocity=out.measured_velocity,
                     fairlead_position=out.fairlead_position,
                     fairlead_velocity=out.fairlead_velocity,
                     measured_fairlead_position=out.measured_fairlead_position,
                     measured_fairlead_velocity=out.measured_fairlead_velocity,
                     wave_elevation=out.wave_elevation)


def fairlead_state_msg(schedule: Schedule, sample: FairleadSample) -> FairleadState:
    return FairleadState(header=header(schedule, sample.step, FULL_FRAME), step=sample.step,
                         exchange=sample.exchange, position=sample.position,
                         velocity=sample.velocity)


def fairlead_sample(msg: FairleadState) -> FairleadSample:
    return FairleadSample(msg.step, msg.exchange, np.array(msg.position), np.array(msg.velocity))


def fairlead_force_msg(schedule: Schedule, answer: MooringAnswer) -> FairleadForce:
    return FairleadForce(header=header(schedule, answer.step, FULL_FRAME), step=answer.step,
                         exchange=answer.exchange, target_step=answer.target_step,
                         force=answer.force, tension=answer.tension)


def mooring_answer(msg: FairleadForce) -> MooringAnswer:
    return MooringAnswer(msg.step, msg.exchange, msg.target_step, np.array(msg.force))


def force_command_msg(schedule: Schedule, cmd: ForceCommandOut) -> ForceCommand:
    return ForceCommand(header=header(schedule, cmd.step), step=cmd.step, force=cmd.force,
                        f_tot=cmd.f_tot, phase=cmd.phase,
                        latest_target_step=cmd.latest_target_step)


def actuator_state_msg(schedule: Schedule, out: ActuatorOutput) -> ActuatorState:
    return ActuatorState(header=header(schedule, out.step), step=out.step,
                         f_command=out.f_command, tau_in=out.tau_in, theta=out.theta,
                         theta_dot=out.theta_dot, f_out=out.f_out, z=out.z,
                         tracking_error=out.tracking_error)


def body_wrench_msg(schedule: Schedule, out: ActuatorOutput) -> BodyWrench:
    return BodyWrench(header=header(schedule, out.step), step=out.step, wrench=out.wrench)
