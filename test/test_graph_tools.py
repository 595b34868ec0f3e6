"""The graph tests' launcher helper leaves no run behind."""
import time

from graph_tools import launch, node_processes, stop_launched


def test_a_run_left_running_by_its_test_is_killed_at_the_end(tmp_path, ros_env):
    """A test that gives up on a run (its own communicate(timeout) raised, an assertion
    failed) leaves it to `stop_launched`, which kills the launcher's whole process group."""
    params = str(tmp_path / 'left_logs' / 'parameters.yaml')
    proc = launch(tmp_path / 'left.mcap', ros_env, '--duration', 300, wait=False)
    deadline = time.monotonic() + 30
    while len(node_processes(params)) < 6 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(node_processes(params)) == 6
    stop_launched()                    # what the autouse fixture does after every test
    assert proc.poll() is not None
    time.sleep(0.5)
    assert node_processes(params) == []
