"""Core outputs -> serialized ROS messages (CDR bytes, rths_nodes.cdr).

The nodes publish exactly these bytes and the engine records exactly these bytes, so a
payload depends only on the core's numbers (the determinism contract).  Inputs arrive as
ordinary deserialized messages; the small readers at the end turn them back into core types.
"""
from __future__ import annotations

import numpy as np

from .actuator import ActuatorOutput
from .body import BodyOutput
from .cdr import pack
from .rate_transition import FairleadSample, ForceCommandOut, MooringAnswer
from .timing import NS_PER_S, Schedule

LAB_FRAME = 'flume'
FULL_FRAME = 'mooring'


def header(schedule: Schedule, step: int, frame: str = LAB_FRAME) -> dict:
    sec, nanosec = divmod(schedule.time_ns(step), NS_PER_S)
    return {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame}


def step_msg(schedule: Schedule, step: int) -> bytes:
    return pack('rths_interfaces/msg/Step', {'header': header(schedule, step), 'step': step})


def step_done_msg(schedule: Schedule, step: int, node: str) -> bytes:
    return pack('rths_interfaces/msg/StepDone',
                {'header': header(schedule, step if step < 2 ** 63 else 0), 'step': step,
                 'node': node})


def event_msg(schedule: Schedule, step: int, node: str, kind: str, reason: str) -> bytes:
    return pack('rths_interfaces/msg/RunEvent',
                {'header': header(schedule, step), 'step': step, 'node': node, 'kind': kind,
                 'reason': reason})


def body_state_msg(schedule: Schedule, out: BodyOutput) -> bytes:
    return pack('rths_interfaces/msg/BodyState', {
        'header': header(schedule, out.step), 'step': out.step,
        'position': out.position, 'velocity': out.velocity,
        'measured_position': out.measured_position, 'measured_velocity': out.measured_velocity,
        'fairlead_position': out.fairlead_position, 'fairlead_velocity': out.fairlead_velocity,
        'measured_fairlead_position': out.measured_fairlead_position,
        'measured_fairlead_velocity': out.measured_fairlead_velocity,
        'wave_elevation': out.wave_elevation})


def fairlead_state_msg(schedule: Schedule, sample: FairleadSample) -> bytes:
    return pack('rths_interfaces/msg/FairleadState', {
        'header': header(schedule, sample.step, FULL_FRAME), 'step': sample.step,
        'exchange': sample.exchange, 'position': sample.position, 'velocity': sample.velocity})


def fairlead_force_msg(schedule: Schedule, answer: MooringAnswer) -> bytes:
    return pack('rths_interfaces/msg/FairleadForce', {
        'header': header(schedule, answer.step, FULL_FRAME), 'step': answer.step,
        'exchange': answer.exchange, 'target_step': answer.target_step,
        'force': answer.force, 'tension': answer.tension})


def force_command_msg(schedule: Schedule, cmd: ForceCommandOut) -> bytes:
    return pack('rths_interfaces/msg/ForceCommand', {
        'header': header(schedule, cmd.step), 'step': cmd.step, 'force': cmd.force,
        'f_tot': cmd.f_tot, 'latest_target_step': cmd.latest_target_step,
        'phase': cmd.phase})


def actuator_state_msg(schedule: Schedule, out: ActuatorOutput) -> bytes:
    return pack('rths_interfaces/msg/ActuatorState', {
        'header': header(schedule, out.step), 'step': out.step,
        'f_command': out.f_command, 'tau_in': out.tau_in, 'theta': out.theta,
        'theta_dot': out.theta_dot, 'f_out': out.f_out, 'z': out.z,
        'tracking_error': out.tracking_error})


def body_wrench_msg(schedule: Schedule, out: ActuatorOutput) -> bytes:
    return pack('rths_interfaces/msg/BodyWrench', {
        'header': header(schedule, out.step), 'step': out.step, 'wrench': out.wrench})


def fairlead_sample(msg) -> FairleadSample:
    """A received FairleadState as the mooring core's input."""
    return FairleadSample(msg.step, msg.exchange, np.array(msg.position), np.array(msg.velocity))


def mooring_answer(msg) -> MooringAnswer:
    """A received FairleadForce as the rate transition core's input."""
    return MooringAnswer(msg.step, msg.exchange, msg.target_step, np.array(msg.force))
