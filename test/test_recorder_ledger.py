"""The recorder's ledger: how many messages make a step complete, checked against what the
engine, stepping the cores in order, actually publishes per step."""
from collections import Counter

import pytest

from conftest import config_with
from rths_nodes import topics as t
from rths_nodes.cdr import decode
from rths_nodes.engine import Engine
from rths_nodes.recording.ledger import StepLedger
from rths_nodes.recording.reader import read_messages
from rths_nodes.timing import Schedule

NODES = ['wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder']


@pytest.fixture(scope='module')
def engine_counts(tmp_path_factory):
    """Messages per step of a 0.1 s engine run, the recorder's own step_done aside."""
    tmp = tmp_path_factory.mktemp('ledger')
    config = config_with(clock={'duration': 0.1})
    Engine(config, tmp / 'run.mcap', tmp).run()
    counts = Counter()
    for topic, _, payload in read_messages(tmp / 'run.mcap'):
        fields = decode(t.TOPICS[topic].type_name, payload)
        if topic == t.EVENT or (topic == t.STEP_DONE and fields['node'] == 'recorder'):
            continue
        counts[fields['step']] += 1
    return config, counts


def test_the_ledger_expects_what_the_engine_publishes(engine_counts):
    config, counts = engine_counts
    ledger = StepLedger(config.schedule(), config.sections['/**']['participants'])
    assert sorted(counts) == list(range(50))
    for step, n in counts.items():
        assert ledger.expected(step) == n, step


def test_a_step_is_complete_only_with_every_message_and_in_order():
    ledger = StepLedger(Schedule(), NODES)
    for _ in range(ledger.expected(1)):
        assert ledger.add(1) == []                 # step 1 waits for step 0
    for _ in range(ledger.expected(0) - 1):
        assert ledger.add(0) == []
    assert ledger.add(0) == [0, 1]
    assert ledger.add(0) == []                     # late (the recorder's own step_done)
    assert ledger.next_complete == 2 and not ledger._received


def test_exchange_steps_hold_the_host_exchange():
    ledger = StepLedger(Schedule(exchange_every=5), NODES)
    by_topic = ledger.expected_by_topic(5)
    assert by_topic[t.FAIRLEAD_STATE] == by_topic[t.FAIRLEAD_FORCE] == 1
    assert ledger.expected(5) == ledger.expected(6) + 2      # state and force
    assert t.STEP_DONE not in by_topic          # the nodes report by their last outputs
    assert ledger.expected(0) == ledger.expected(5) + 1      # MoorDyn's initial answer
    without_mooring = StepLedger(Schedule(), [n for n in NODES if n != 'mooring'])
    assert t.FAIRLEAD_STATE not in without_mooring.expected_by_topic(5)
