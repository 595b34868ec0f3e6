"""A run's MCAP opens with rosbags (decoded from the file's own schemas) and mcap-ros2-support,
and follows the MCAP ros2 profile."""
import warnings

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from rths_nodes import topics as t
from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.recording.reader import read_messages
from rths_nodes.recording.schema import SEPARATOR


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp('interop') / 'run.mcap'
    Engine(load_config(overrides={'clock': {'duration': 0.5}}), path).run()
    return path


def rclpy_decoded(path, topic):
    cls = t.message_class(t.TOPICS[topic].type_name)
    return [deserialize_message(p, cls) for n, _, p in read_messages(path, [topic])]


def test_rosbags_reads_with_the_files_own_schemas(run):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    # a typestore that knows no rths types: everything must come from the file's schemas
    store = get_typestore(Stores.EMPTY)
    with AnyReader([run], default_typestore=store) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics[t.BODY_STATE] == 'rths_interfaces/msg/BodyState'
        conns = [c for c in reader.connections if c.topic == t.BODY_STATE]
        decoded = [reader.deserialize(raw, c.msgtype)
                   for c, _, raw in reader.messages(connections=conns)]
        counts = {}
        for c, _, _ in reader.messages():
            counts[c.topic] = counts.get(c.topic, 0) + 1
    expected = rclpy_decoded(run, t.BODY_STATE)
    assert len(decoded) == len(expected) == 250
    for a, b in zip(decoded, expected):
        assert a.step == b.step and a.header.frame_id == b.header.frame_id
        np.testing.assert_array_equal(a.position, b.position)
        assert a.wave_elevation == b.wave_elevation
    assert counts[t.STEP] == 250 and counts[t.FAIRLEAD_STATE] == 50


def test_mcap_ros2_support_decodes_every_message(run):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages
    got = [m for m in read_ros2_messages(str(run), topics=[t.ACTUATOR_STATE])]
    expected = rclpy_decoded(run, t.ACTUATOR_STATE)
    assert [m.ros_msg.step for m in got] == [m.step for m in expected]
    assert [m.ros_msg.f_out for m in got] == [m.f_out for m in expected]
    assert all(m.log_time_ns == m.ros_msg.step * 2_000_000 for m in got)
    assert all(m.publish_time_ns == m.log_time_ns for m in got)


def test_ros2_profile(run):
    """The MCAP ros2 profile, as rosbag2 writes it: header profile 'ros2', schemas named
    'package/msg/Type' with encoding ros2msg holding the full definition and its
    dependencies, channels 'cdr' with offered_qos_profiles, and the run's metadata."""
    with open(run, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert summary.statistics.message_count > 0
    assert set(c.topic for c in summary.channels.values()) == set(t.TOPICS)
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg'
        package, kind, name = schema.name.split('/')
        assert kind == 'msg' and package and name
        text = schema.data.decode()
        assert 'std_msgs/Header header' in text
        # dependencies follow, each after the separator line, as rosbag2 writes them
        assert f'{SEPARATOR}\nMSG: std_msgs/Header\n' in text
        assert f'{SEPARATOR}\nMSG: builtin_interfaces/Time\n' in text
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert not channel.topic.startswith('/') or channel.topic == '/clock'
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert isinstance(profiles, list) and len(profiles) == 1
        qos = profiles[0]
        assert qos['reliability'] == 'reliable' and qos['history'] == 'keep_last'
        assert qos['durability'] == 'volatile' and qos['depth'] >= 1
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            assert set(qos[key]) == {'sec', 'nsec'}
    assert {'rths_run', 'rths_config', 'rths_software', 'rths_run_end'} <= set(metadata)
    assert yaml.safe_load(metadata['rths_config']['yaml'])['/**']['ros__parameters']['scale']
    # log time = publish time = the header stamp (simulated time)
    with open(run, 'rb') as stream:
        for schema, channel, message in make_reader(stream).iter_messages():
            assert message.log_time == message.publish_time
            if channel.topic == t.STEP:
                assert message.log_time % 2_000_000 == 0


def test_the_summary_statistics_count_what_the_file_holds(run):
    from collections import Counter
    with open(run, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        per_channel = Counter(channel.id for _, channel, _ in reader.iter_messages())
        times = [m.log_time for _, _, m in reader.iter_messages()]
    stats = summary.statistics
    assert stats.message_count == sum(per_channel.values())
    assert dict(stats.channel_message_counts) == dict(per_channel)
    assert (stats.message_start_time, stats.message_end_time) == (min(times), max(times))
    assert stats.chunk_count == len(summary.chunk_indexes) > 1


def test_the_shared_reader_gives_what_the_mcap_library_reads(run):
    """Messages in file order with their log times and bytes, and every data topic decoded
    in bulk to exactly the values rclpy deserializes."""
    from rths_nodes.recording.reader import read_recording
    with open(run, 'rb') as stream:
        library = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(stream).iter_messages(
            log_time_order=False)]
    assert list(read_messages(run)) == library
    contents = read_recording(run)
    for topic in t.DATA_TOPICS:
        columns = contents.topics[topic].columns()
        for i, msg in enumerate(rclpy_decoded(run, topic)):
            for name, values in columns.items():
                value = msg
                for part in name.split('.'):
                    value = getattr(value, part)
                value = value.encode() if isinstance(value, str) else value
                np.testing.assert_array_equal(values[i], value, err_msg=f'{topic}.{name}')
