"""Helpers for tests that run the node graph as separate processes."""
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.recording.reader import read_messages
from rths_nodes.topics import DATA_TOPICS

ROOT = Path(__file__).resolve().parent.parent
LAUNCHER = ROOT / 'scripts' / 'rths_launch.sh'
NODES = ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder')


DOMAIN_BLOCKS = 26        # blocks of DOMAIN_SLOTS ROS domain IDs from 100 (100 … 229)
DOMAIN_SLOTS = 5


def domain_id(slot: int) -> int:
    """A ROS_DOMAIN_ID that no other test running at the same time uses: slot (0 …
    DOMAIN_SLOTS − 1) of this test process's block.  The pytest-xdist workers of one session
    get consecutive blocks (the session is their parent's PID), so they never share a domain;
    another session on the machine gets a block from its own PID, the same in 1 of
    DOMAIN_BLOCKS."""
    worker = os.environ.get('PYTEST_XDIST_WORKER')
    session = os.getppid() if worker else os.getpid()
    index = int(worker[2:]) if worker else 0                 # 'gw0', 'gw1', ...
    assert 0 <= slot < DOMAIN_SLOTS
    return 100 + DOMAIN_SLOTS * ((session + index) % DOMAIN_BLOCKS) + slot


ISOLATING = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')


def isolated_env(slot: int) -> dict:
    """os.environ for a graph run that cannot hear any other test's run: ROS_DOMAIN_ID from
    `domain_id(slot)`, discovery on this host only, the venv as the ament prefix."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id(slot)),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', AMENT_PREFIX_PATH=sys.prefix)


@contextmanager
def isolated_process(slot: int):
    """The same isolation for rclpy in this test process (os.environ's ISOLATING variables
    set, put back afterwards); yields `isolated_env(slot)`."""
    env = isolated_env(slot)
    saved = {k: os.environ.get(k) for k in ISOLATING}
    os.environ.update({k: env[k] for k in ISOLATING})
    try:
        yield env
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


LAUNCHED: list = []     # the launchers `launch` started in this test process (Popen)


def launch(out, env, *args, wait=True, timeout=180):
    """scripts/rths_launch.sh in a session of its own, its nodes in its process group.
    wait=True: a CompletedProcess once it ends; one still running after `timeout` s is
    killed with its nodes before TimeoutExpired propagates.  wait=False: the Popen; what is
    left of it when the test ends is killed (`stop_launched`, an autouse fixture)."""
    cmd = ['bash', str(LAUNCHER), '--out', str(out), *map(str, args)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    LAUNCHED.append(proc)
    if not wait:
        return proc
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


def _kill_group(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate()


def stop_launched() -> None:
    """Kill, with their nodes, the launchers of this test that still run.  A test that failed
    or timed out must not leave a run behind: on a loaded host a six-process run under
    --rt-priority (SCHED_FIFO) in which two nodes' Fast DDS writer threads ('dds.asyn.0.0')
    spun from start-up on (as in ros2/rmw_fastrtps#666) held both cores for 8 minutes after
    its test had given up on it."""
    while LAUNCHED:
        proc = LAUNCHED.pop()
        if proc.poll() is None:
            _kill_group(proc)


def payloads(path, topics=DATA_TOPICS):
    """{topic: [payload, ...] in step order} (arrival order differs between runs)."""
    by_topic = defaultdict(list)
    for topic, _, payload in read_messages(path, topics):
        by_topic[topic].append((stamp_and_step(payload)[1], payload))
    return {topic: [p for _, p in sorted(v, key=lambda x: x[0])]
            for topic, v in by_topic.items()}


def node_processes(marker):
    """PIDs of node processes whose command line contains `marker` (the run's params file)."""
    found = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if marker in cmdline and 'lib/rths_nodes/' in cmdline:
            found.append(int(proc.name))
    return found


def wait_for(predicate, timeout, interval=0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


def signal_group(proc, sig=signal.SIGINT):
    os.killpg(os.getpgid(proc.pid), sig)


@contextmanager
def listening(topics, spin_after=1.0):
    """Subscribe (raw bytes, the loop's reliable QoS) to `topics` in the environment's
    ROS_DOMAIN_ID while the body runs; yields {topic: [payload, ...]} as they arrive, and
    keeps spinning `spin_after` seconds after the body for the messages still in flight."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from rths_nodes import topics as t
    from rths_nodes.nodes.common import LOOP_QOS

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('test_listener', context=context)
    got = {name: [] for name in topics}
    for name in topics:
        node.create_subscription(t.message_class(t.TOPICS[name].type_name), name,
                                 lambda data, name=name: got[name].append(bytes(data)),
                                 LOOP_QOS, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        yield got
        time.sleep(spin_after)
    finally:
        stop.set()
        spinner.join()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def readme_command_lines():
    """Lines of the README's bash blocks, in order, continuation lines joined and comments
    dropped (a two-column block's lines hold two commands)."""
    lines = []
    for block in re.findall(r'```bash\n(.*?)```', (ROOT / 'README.md').read_text(), re.S):
        joined = re.sub(r'\\\n\s*', ' ', block)
        lines += [re.sub(r'\s+#.*', '', line).strip() for line in joined.splitlines()]
    return lines
