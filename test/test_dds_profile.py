"""The Fast DDS profile every rths process runs with (config/fastdds_profile.xml): put in
force before rclpy starts unless the user names their own, and parsed by Fast DDS without
an error."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

from rths_nodes.nodes.dds_profile import PROFILE, PROFILE_VARIABLES, use_profile

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}

# a node process's start (start_process), one publisher and one subscriber of a loop topic
NODE_START = """
import os, rclpy
from rths_nodes import topics as t
from rths_nodes.nodes.common import LOOP_QOS, start_process
start_process(None)
node = rclpy.create_node('rths_profile_check')
kind = t.message_class(t.TOPICS[t.BODY_STATE].type_name)
node.create_publisher(kind, 'rths_profile_check', LOOP_QOS)
node.create_subscription(kind, 'rths_profile_check', lambda m: None, LOOP_QOS)
print(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])
node.destroy_node()
rclpy.shutdown()
"""


def _start_node(env_update: dict) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES}
    env.update(env_update, ROS_DOMAIN_ID='91', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, '-c', NODE_START], env=env, capture_output=True,
                          text=True, timeout=60)


def test_the_profile_is_put_in_force_unless_the_user_names_one():
    env = {}
    assert use_profile(env) == str(PROFILE)
    assert env == {PROFILE_VARIABLES[0]: str(PROFILE)}
    for name in PROFILE_VARIABLES:
        own = {name: '/home/lab/my_profiles.xml'}
        assert use_profile(own) == '/home/lab/my_profiles.xml'
        assert own == {name: '/home/lab/my_profiles.xml'}


def test_the_profile_sets_the_writers_nack_suppression_by_default():
    root = ET.parse(PROFILE).getroot()
    writers = [w for w in root.findall('p:data_writer', NS)
               if w.get('is_default_profile') == 'true']
    assert len(writers) == 1
    duration = writers[0].find('p:times/p:nackSupressionDuration', NS)
    seconds = int(duration.find('p:sec', NS).text) + int(duration.find('p:nanosec', NS).text) / 1e9
    assert seconds == 0.02


def test_a_node_process_starts_with_the_profile_and_fast_dds_parses_it(tmp_path):
    ok = _start_node({})         # (Fast DDS logs its errors to stdout)
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.splitlines()[-1] == str(PROFILE)
    assert 'XMLPARSER' not in ok.stdout + ok.stderr, ok.stdout
    # the check can fail: the same start with a broken copy of the profile says so
    broken = tmp_path / 'broken.xml'
    broken.write_text(PROFILE.read_text().replace('<sec>0</sec>', '<sec>zero</sec>'))
    bad = _start_node({PROFILE_VARIABLES[0]: str(broken)})
    assert bad.stdout.splitlines()[-1] == str(broken)
    assert 'XMLPARSER' in bad.stdout + bad.stderr
