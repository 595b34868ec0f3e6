"""The engine's messages many at a time: one chunk of the compiled loop's output arrays
(rths_nodes.engine_loop) as MCAP message records, laid out in the order and with the bytes
that rths_nodes.messages gives one message at a time (test_engine_loop.py: the compiled
engine's file against the cores stepped one by one, whose messages come from there).

A record (MCAP message header, then the payload) is a row of a numpy structured array with
the message's CDR layout (recording.bulk.layout_dtype, the decoder's, used the other way
round): zeros first, so padding is zero, then each field assigned for all the chunk's
messages at once.  The records are then put in the per-step order by a compiled copy.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from . import topics as t
from .actuator import MAX_RECORDED_SUBSTEPS
from .body import OBSERVED
from .cdr import ENCAPSULATION, layout
from .messages import FULL_FRAME, LAB_FRAME
from .recording.bulk import layout_dtype
from .recording.mcap_file import MESSAGE_HEADER, OP_MESSAGE
from .timing import NS_PER_S

# the topics of a chunk, in the order a step records them (FAIRLEAD_* on exchange steps,
# STEP_DONE when the recorder participates)
TOPICS = (t.STEP, t.BODY_STATE, t.FAIRLEAD_STATE, t.FAIRLEAD_FORCE, t.FORCE_COMMAND,
          t.ACTUATOR_STATE, t.BODY_WRENCH, t.STEP_DONE)
STEP, BODY, SAMPLE, ANSWER, COMMAND, ACTUATOR, WRENCH, DONE = range(len(TOPICS))
_BODY_FIELDS = (('position', 0, 6), ('velocity', 6, 12), ('measured_position', 12, 18),
                ('measured_velocity', 18, 24), ('fairlead_position', 24, 27),
                ('fairlead_velocity', 27, 30), ('measured_fairlead_position', 30, 33),
                ('measured_fairlead_velocity', 33, 36))


@lru_cache(maxsize=None)
def _record_dtype(type_name: str, strings: tuple[str, ...]) -> np.dtype:
    """An MCAP message record of type_name with these strings: the record's header
    (MESSAGE_HEADER, fields 'mcap.*') followed by the payload's CDR layout."""
    lengths = tuple(len(s.encode()) for s in strings)
    size = len(ENCAPSULATION) + layout(type_name, lengths).size
    payload = layout_dtype(type_name, lengths, size)
    head = MESSAGE_HEADER.itemsize
    names = [f'mcap.{n}' for n in MESSAGE_HEADER.names] + list(payload.names)
    formats = [MESSAGE_HEADER.fields[n][0] for n in MESSAGE_HEADER.names] + \
        [payload.fields[n][0] for n in payload.names]
    offsets = [MESSAGE_HEADER.fields[n][1] for n in MESSAGE_HEADER.names] + \
        [head + payload.fields[n][1] for n in payload.names]
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                     'itemsize': head + size})


def record_rows(type_name: str, strings: tuple[str, ...], time_ns: np.ndarray,
                fields: dict) -> np.ndarray:
    """(n, R) uint8: n MCAP message records of type_name (channel and sequence left 0),
    logged and stamped time_ns [ns], whose strings are `strings` (header.frame_id first),
    with `fields` {dotted name: values (n, ...)}.  Bytes R − L .. R of a row are the
    payload rths_nodes.messages would serialize."""
    dtype = _record_dtype(type_name, strings)
    n = time_ns.shape[0]
    rows = np.zeros(n, dtype)
    rows['mcap.opcode'] = OP_MESSAGE
    rows['mcap.length'] = dtype.itemsize - 9                # after opcode and length
    rows['mcap.log_time'] = rows['mcap.publish_time'] = time_ns
    rows['header.stamp.sec'], rows['header.stamp.nanosec'] = np.divmod(time_ns, NS_PER_S)
    texts = [n for n in dtype.names if dtype.fields[n][0].kind == 'S']
    for name, value in zip(texts, strings):
        rows[name + '#length'] = len(value.encode()) + 1
        rows[name] = value.encode()
    for name, value in fields.items():
        rows[name] = value
    raw = rows.view(np.uint8).reshape(n, dtype.itemsize)
    raw[:, MESSAGE_HEADER.itemsize:MESSAGE_HEADER.itemsize + len(ENCAPSULATION)] = \
        np.frombuffer(ENCAPSULATION, dtype=np.uint8)
    return raw


@njit(cache=True)
def _interleave(records, first, last, exchange_every, done, block, offsets, topic_index,
                log_times, dt_ns):
    """Steps first .. last in the per-step order, records[topic][row] copied into block;
    offsets, topic_index and log_times of each record written.  Returns the bytes used."""
    at = 0
    i = 0
    exchange = 0
    for k in range(first, last + 1):
        r = k - first
        for topic in range(8):
            if topic == SAMPLE or topic == ANSWER:
                if k % exchange_every != 0:
                    continue
                row = exchange
            elif topic == DONE and not done:
                continue
            else:
                row = r
            record = records[topic][row]
            block[at:at + record.shape[0]] = record
            offsets[i], topic_index[i], log_times[i] = at, topic, k * dt_ns
            at += record.shape[0]
            i += 1
        if k % exchange_every == 0:
            exchange += 1
    return at


def chunk_block(schedule, first: int, last: int, body_out, command_out, actuator_out,
                taus_out, sample_out, answer_out, recorder_done: bool):
    """Steps first .. last of a chunk as (block, offsets, TOPICS, topic_index, log_times),
    what RunWriter.write_block takes."""
    n_ex = schedule.exchange_every
    steps = np.arange(first, last + 1, dtype=np.int64)
    time_ns = steps * schedule.dt_con_ns
    n = steps.size
    exchange_steps = steps[steps % n_ex == 0]
    exchange_ns = exchange_steps * schedule.dt_con_ns
    body, command, actuator = body_out[:n], command_out[:n], actuator_out[:n]
    answers = answer_out[:exchange_steps.size]
    substeps = taus_out.shape[1]
    taus = np.zeros((n, MAX_RECORDED_SUBSTEPS))
    taus[:, :substeps] = taus_out[:n]
    lab = (LAB_FRAME,)
    records = (
        record_rows('rths_interfaces/msg/Step', lab, time_ns, {'step': steps}),
        record_rows('rths_interfaces/msg/BodyState', lab, time_ns, {
            'step': steps, 'wave_elevation': body[:, OBSERVED],
            **{name: body[:, a:b] for name, a, b in _BODY_FIELDS}}),
        record_rows('rths_interfaces/msg/FairleadState', (FULL_FRAME,), exchange_ns, {
            'step': exchange_steps, 'exchange': exchange_steps // n_ex,
            'position': sample_out[:exchange_steps.size, :3],
            'velocity': sample_out[:exchange_steps.size, 3:]}),
        record_rows('rths_interfaces/msg/FairleadForce', (FULL_FRAME,), exchange_ns, {
            'step': exchange_steps, 'exchange': exchange_steps // n_ex,
            'target_step': (exchange_steps // n_ex + 1) * n_ex, 'force': answers,
            'tension': [math.hypot(*f) for f in answers.tolist()]}),   # as MooringAnswer's
        record_rows('rths_interfaces/msg/ForceCommand', lab, time_ns, {
            'step': steps, 'force': command[:, :3], 'f_tot': command[:, 3],
            'latest_target_step': command[:, 5].astype(np.uint64),
            'phase': command[:, 4].astype(np.uint8)}),
        record_rows('rths_interfaces/msg/ActuatorState', lab, time_ns, {
            'step': steps, 'f_command': command[:, 3], 'tau_in': actuator[:, 0],
            'theta': actuator[:, 1], 'theta_dot': actuator[:, 2], 'f_out': actuator[:, 3],
            'z': actuator[:, 4], 'tracking_error': actuator[:, 5], 'z_rate': actuator[:, 12],
            'tau_substeps': taus, 'substeps': substeps}),
        record_rows('rths_interfaces/msg/BodyWrench', lab, time_ns,
                     {'step': steps, 'wrench': actuator[:, 6:12]}),
        record_rows('rths_interfaces/msg/StepDone', (LAB_FRAME, 'recorder'), time_ns,
                     {'step': steps}),
    )
    count = n * (5 + int(recorder_done)) + 2 * exchange_steps.size
    size = sum(r.size for r in records)
    block = np.empty(size, dtype=np.uint8)
    offsets = np.empty(count, dtype=np.int64)
    topic_index = np.empty(count, dtype=np.int64)
    log_times = np.empty(count, dtype=np.int64)
    used = _interleave(records, first, last, n_ex, recorder_done, block, offsets, topic_index,
                       log_times, schedule.dt_con_ns)
    return block[:used], offsets, list(TOPICS), topic_index, log_times
