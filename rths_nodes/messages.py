"""Core outputs -> serialized ROS messages (CDR bytes, rths_nodes.cdr).

The nodes publish exactly these bytes and the engine records exactly these bytes, so a
payload depends only on the core's numbers (the determinism contract).  Inputs arrive as
ordinary deserialized messages; the small readers at the end turn them back into core types.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from .actuator import MAX_RECORDED_SUBSTEPS, ActuatorOutput
from .body import BodyOutput
from .cdr import ENCAPSULATION, encode, layout, pack, text
from .rate_transition import FairleadSample, ForceCommandOut, MooringAnswer
from .timing import NS_PER_S, Schedule

LAB_FRAME = 'flume'
FULL_FRAME = 'mooring'


_LAB = text(LAB_FRAME)
_FULL = text(FULL_FRAME)


def header(schedule: Schedule, step: int, frame: str = LAB_FRAME) -> dict:
    """std_msgs/Header of step k as a field mapping (for cdr.pack)."""
    sec, nanosec = divmod(schedule.time_ns(step), NS_PER_S)
    return {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame}


def _stamp(schedule: Schedule, step: int) -> tuple[int, int]:
    return divmod(schedule.time_ns(step), NS_PER_S)


def step_msg(schedule: Schedule, step: int) -> bytes:
    return encode('rths_interfaces/msg/Step', (5,), (*_stamp(schedule, step), *_LAB, step))


def clock_msg(schedule: Schedule, step: int) -> bytes:
    """rosgraph_msgs/Clock of step k, for /clock (use_sim_time consumers)."""
    return encode('rosgraph_msgs/msg/Clock', (), _stamp(schedule, step))


@lru_cache(maxsize=None)
def _step_done_layout(node: str):
    """The StepDone layout of a node's name and the name's struct values (four or five
    StepDones per control step: looked up once per node, not once per message)."""
    name = text(node)
    return layout('rths_interfaces/msg/StepDone', (5, name[0] - 1)), name


def step_done_msg(schedule: Schedule, step: int, node: str) -> bytes:
    """StepDone; the readiness handshake's step (2^64 − 1) is stamped 0."""
    stamp = _stamp(schedule, step) if step < 2 ** 63 else (0, 0)
    packer, name = _step_done_layout(node)
    return ENCAPSULATION + packer.pack(*stamp, *_LAB, step, *name)


def event_msg(schedule: Schedule, step: int, node: str, kind: str, reason: str) -> bytes:
    return pack('rths_interfaces/msg/RunEvent',
                {'header': header(schedule, step), 'step': step, 'node': node, 'kind': kind,
                 'reason': reason})


def body_state_msg(schedule: Schedule, out: BodyOutput) -> bytes:
    return encode('rths_interfaces/msg/BodyState', (5,), (
        *_stamp(schedule, out.step), *_LAB, out.step, *out.position.tolist(),
        *out.velocity.tolist(), *out.measured_position.tolist(),
        *out.measured_velocity.tolist(), *out.fairlead_position.tolist(),
        *out.fairlead_velocity.tolist(), *out.measured_fairlead_position.tolist(),
        *out.measured_fairlead_velocity.tolist(), out.wave_elevation))


def fairlead_state_msg(schedule: Schedule, sample: FairleadSample) -> bytes:
    return encode('rths_interfaces/msg/FairleadState', (7,), (
        *_stamp(schedule, sample.step), *_FULL, sample.step, sample.exchange,
        *sample.position.tolist(), *sample.velocity.tolist()))


def fairlead_force_msg(schedule: Schedule, answer: MooringAnswer) -> bytes:
    return encode('rths_interfaces/msg/FairleadForce', (7,), (
        *_stamp(schedule, answer.step), *_FULL, answer.step, answer.exchange,
        answer.target_step, *answer.force.tolist(), answer.tension))


def force_command_msg(schedule: Schedule, cmd: ForceCommandOut) -> bytes:
    return encode('rths_interfaces/msg/ForceCommand', (5,), (
        *_stamp(schedule, cmd.step), *_LAB, cmd.step, *cmd.force.tolist(), cmd.f_tot,
        cmd.latest_target_step, cmd.phase))


def actuator_state_msg(schedule: Schedule, out: ActuatorOutput) -> bytes:
    """ActuatorState; tau_substeps zero-padded to MAX_RECORDED_SUBSTEPS, `substeps` of them
    used (0 when the output carries none)."""
    taus = [] if out.tau_substeps is None else out.tau_substeps.tolist()
    return encode('rths_interfaces/msg/ActuatorState', (5,), (
        *_stamp(schedule, out.step), *_LAB, out.step, out.f_command, out.tau_in, out.theta,
        out.theta_dot, out.f_out, out.z, out.tracking_error, out.z_rate,
        *taus, *[0.0] * (MAX_RECORDED_SUBSTEPS - len(taus)), len(taus)))


def body_wrench_msg(schedule: Schedule, out: ActuatorOutput) -> bytes:
    return encode('rths_interfaces/msg/BodyWrench', (5,), (
        *_stamp(schedule, out.step), *_LAB, out.step, *out.wrench.tolist()))


def fairlead_sample(msg) -> FairleadSample:
    """A received FairleadState as the mooring core's input."""
    return FairleadSample(msg.step, msg.exchange, np.array(msg.position), np.array(msg.velocity))


def mooring_answer(msg) -> MooringAnswer:
    """A received FairleadForce as the rate transition core's input."""
    return MooringAnswer(msg.step, msg.exchange, msg.target_step, np.array(msg.force))
