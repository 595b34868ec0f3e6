"""Helpers for tests that run the node graph as separate processes."""
import os
import signal
import subprocess
import time
from collections import defaultdict
from pathlib import Path

from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.recording.reader import read_messages
from rths_nodes.topics import DATA_TOPICS

ROOT = Path(__file__).resolve().parent.parent
LAUNCHER = ROOT / 'scripts' / 'rths_launch.sh'
NODES = ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder')


def launch(out, env, *args, wait=True, timeout=180):
    cmd = ['bash', str(LAUNCHER), '--out', str(out), *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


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
