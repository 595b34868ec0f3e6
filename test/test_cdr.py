"""The project's CDR bytes: what rclpy reads back, the same as the general encoder, and
zero padding (the determinism contract)."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from rths_nodes import cdr
from rths_nodes import messages as m
from rths_nodes.actuator import ActuatorOutput
from rths_nodes.body import BodyOutput
from rths_nodes.rate_transition import FairleadSample, ForceCommandOut, MooringAnswer
from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.timing import Schedule
from rths_nodes.topics import message_class

S = Schedule()
rng = np.random.default_rng(3)
v6, v3 = (lambda: rng.normal(size=6)), (lambda: rng.normal(size=3))

CASES = [
    ('Step', m.step_msg(S, 12), {'step': 12}),
    ('StepDone', m.step_done_msg(S, 12, 'rate_transition'),
     {'step': 12, 'node': 'rate_transition'}),
    ('RunEvent', m.event_msg(S, 3, 'actuator', 'safe_stop', 'torque'), {'kind': 'safe_stop'}),
    ('BodyState', m.body_state_msg(S, BodyOutput(7, v6(), v6(), v6(), v6(), v3(), v3(), v3(),
                                                  v3(), 0.25)),
     {'step': 7, 'wave_elevation': 0.25}),
    ('FairleadState', m.fairlead_state_msg(S, FairleadSample(10, 2, v3(), v3())), {'exchange': 2}),
    ('FairleadForce', m.fairlead_force_msg(S, MooringAnswer(10, 2, 15, v3())), {'target_step': 15}),
    ('ForceCommand', m.force_command_msg(S, ForceCommandOut(11, v3(), 2.5, 1, 10)), {'phase': 1}),
    ('ActuatorState', m.actuator_state_msg(S, ActuatorOutput(9, 230., 26., .05, .001, 229.,
                                                              .01, 1., v6(), '')), {'f_out': 229.}),
]


@pytest.mark.parametrize('name, payload, fields', CASES, ids=[c[0] for c in CASES])
def test_rclpy_reads_what_we_write(name, payload, fields):
    msg = deserialize_message(payload, message_class(f'rths_interfaces/msg/{name}'))
    for key, value in fields.items():
        assert getattr(msg, key) == value
    assert len(payload) % 4 == 0
    stamp, step = stamp_and_step(payload)
    assert step == msg.step and stamp == msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


@pytest.mark.parametrize('name, payload, fields', CASES, ids=[c[0] for c in CASES])
def test_fast_and_general_encoders_agree(name, payload, fields):
    type_name = f'rths_interfaces/msg/{name}'
    msg = deserialize_message(payload, message_class(type_name))

    def as_fields(obj):
        out = {}
        for key in obj.get_fields_and_field_types():
            value = getattr(obj, key)
            out[key] = as_fields(value) if hasattr(value, 'get_fields_and_field_types') else value
        return out

    assert cdr.pack(type_name, as_fields(msg)) == payload


def test_padding_is_zero():
    payload = m.force_command_msg(S, ForceCommandOut(1, np.ones(3), 1.0, 2, 0))
    # header: stamp 8 bytes, frame_id 4 + 6 ('flume\0'), then 6 pad bytes before uint64 step
    assert payload[4 + 18:4 + 24] == b'\0' * 6
    assert payload[-3:] == b'\0' * 3      # trailing pad after the uint8 phase


@pytest.mark.parametrize('name, payload, fields', CASES, ids=[c[0] for c in CASES])
def test_decode_reads_what_rclpy_reads(name, payload, fields):
    type_name = f'rths_interfaces/msg/{name}'
    ours = cdr.decode(type_name, payload)
    theirs = deserialize_message(payload, message_class(type_name))
    assert ours['header.stamp.nanosec'] == theirs.header.stamp.nanosec
    for key in theirs.get_fields_and_field_types():
        if key == 'header':
            continue
        np.testing.assert_array_equal(np.asarray(ours[key]), np.asarray(getattr(theirs, key)))


@pytest.mark.parametrize('cut', [3, 10, 30, -4])
def test_decode_refuses_a_truncated_payload_naming_its_type(cut):
    payload = m.force_command_msg(S, ForceCommandOut(1, np.ones(3), 1.0, 2, 0))
    with pytest.raises(ValueError, match='ForceCommand'):
        cdr.decode('rths_interfaces/msg/ForceCommand', payload[:cut])


def test_stamp_and_step_refuses_a_frame_id_past_the_end_as_a_bad_message():
    """A ValueError, which a node turns into a fault naming the topic (RthsNode.reject)."""
    payload = m.step_msg(S, 12)
    with pytest.raises(ValueError, match='past the end'):
        stamp_and_step(payload[:12] + b'\xff\x00\x00\x00' + payload[16:])


def test_decode_refuses_a_big_endian_payload():
    payload = m.force_command_msg(S, ForceCommandOut(1, np.ones(3), 1.0, 2, 0))
    with pytest.raises(ValueError, match='not a little-endian CDR payload'):
        cdr.decode('rths_interfaces/msg/ForceCommand', b'\x00\x00' + payload[2:])


def test_the_clock_topic_is_what_rclpy_reads_and_writes():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    payload = m.clock_msg(S, 1234567)                 # t = 2469.134 s
    msg = deserialize_message(payload, Clock)
    assert (msg.clock.sec, msg.clock.nanosec) == (2469, 134_000_000)
    assert payload == serialize_message(msg)          # no padding to differ in


def test_a_decoded_message_reads_by_attribute_and_copies():
    import copy
    import pickle
    msg = cdr.decode('rths_interfaces/msg/StepDone', m.step_done_msg(S, 12, 'actuator'))
    assert msg.step == 12 and msg.node == 'actuator' and msg['header.stamp.nanosec'] == 24_000_000
    assert not hasattr(msg, 'wrench') and not hasattr(msg, 'header')
    assert isinstance(msg, cdr.Decoded) and msg.items() and msg.get('step') == 12
    assert copy.deepcopy(msg) == msg and pickle.loads(pickle.dumps(msg)).node == 'actuator'


@pytest.mark.parametrize('frame', ['', 'flume', 'a much longer frame name'])
def test_the_one_string_fast_path_reads_any_frame_as_the_general_pack_writes_it(frame):
    """decode reads a one-string message's layout from its string's length field (no scan):
    frames of any length, and a length of zero refused."""
    fields = {'header': {'stamp': {'sec': 3, 'nanosec': 7}, 'frame_id': frame}, 'step': 41,
              'wrench': [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}
    payload = cdr.pack('rths_interfaces/msg/BodyWrench', fields)
    out = cdr.decode('rths_interfaces/msg/BodyWrench', payload)
    assert (out['header.frame_id'], out.step, out.wrench) == (frame, 41, tuple(fields['wrench']))
    broken = payload[:12] + b'\x00\x00\x00\x00' + payload[16:]
    with pytest.raises(ValueError, match='terminating NUL'):
        cdr.decode('rths_interfaces/msg/BodyWrench', broken)
