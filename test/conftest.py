"""Shared fixtures: the default configuration and small variations of it."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rths_nodes.config import load_config  # noqa: E402
from graph_tools import isolated_env, stop_launched  # noqa: E402


@pytest.fixture(autouse=True)
def _no_run_left_behind():
    """Whatever graph run a test started and did not see end is killed when it ends."""
    yield
    stop_launched()


@pytest.fixture(scope='session')
def default_config():
    return load_config()


def config_with(**sections):
    """load_config with overrides: config_with(clock={'duration': 1.0})."""
    overrides = {('/**' if k == 'shared' else k): v for k, v in sections.items()}
    return load_config(overrides=overrides)


@pytest.fixture
def ros_env(tmp_path):
    """Environment for a graph run that cannot hear any other test's run."""
    return isolated_env(0)


STEPS = 600   # steps of the `run` fixture


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """A 600-step engine recording in small chunks (so that cutting it leaves whole chunks),
    for the tests of damaged and cut files."""
    from rths_nodes.engine import Engine
    path = tmp_path_factory.mktemp('bad') / 'run.mcap'
    config = load_config(overrides={'clock': {'duration': STEPS * 0.002},
                                    'recorder': {'chunk_size': 16384}})
    Engine(config, path).run()
    return path
