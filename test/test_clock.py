"""The lock-step barrier: who must have reported what before the next step is released."""
import pytest

from rths_nodes.clock import LockstepBarrier
from rths_nodes.timing import Schedule

NODES = ['wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder']


def barrier(latency=2, recorder_lag=3, total=40):
    return LockstepBarrier(NODES, Schedule(host_latency_steps=latency), total, recorder_lag)


def report_all(b, step, but=()):
    for node in NODES:
        if node in but or (node == 'mooring' and step % 5):
            continue
        b.report(step, node)


def test_step_is_released_only_when_everyone_reported():
    b = barrier(recorder_lag=0)
    report_all(b, 0, but=('actuator',))
    assert not b.can_advance() and b.missing() == ['actuator']
    with pytest.raises(RuntimeError, match='actuator'):
        b.advance()
    b.report(0, 'actuator')
    assert b.advance() == 1


def test_mooring_may_trail_by_the_host_latency():
    b = barrier(latency=2, recorder_lag=0)
    report_all(b, 0, but=('mooring',))
    assert b.missing() == []          # exchange 0 is only needed by step 2
    b.advance()
    report_all(b, 1)
    b.advance()
    report_all(b, 2)
    assert b.missing() == ['mooring']
    b.report(0, 'mooring')
    assert b.advance() == 3


def release_up_to(b, last, but=()):
    """Everyone but `but` reports steps 0..last, the barrier releasing each next step."""
    for k in range(last + 1):
        report_all(b, k, but=but)
        if k < last:
            b.advance()


def test_recorder_may_trail_by_its_lag():
    b = barrier(recorder_lag=3)
    release_up_to(b, 3, but=('recorder',))
    assert b.missing() == ['recorder']   # step 3 needs the recorder's step 0
    b.report(0, 'recorder')
    assert b.can_advance()


def test_the_run_is_finished_when_everyone_has_the_last_step():
    b = barrier(total=3)
    release_up_to(b, 2, but=('recorder',))
    assert not b.finished
    b.report(2, 'recorder')
    assert b.finished
    with pytest.raises(RuntimeError, match='no more steps'):
        b.advance()


def test_reports_that_cannot_be_true_are_refused():
    b = barrier()
    with pytest.raises(ValueError, match='not a participant'):
        b.report(0, 'stranger')
    with pytest.raises(ValueError, match='before it was released'):
        b.report(5, 'wec_body')


def test_a_nodes_report_is_its_last_output_of_the_step():
    """DESIGN §4: the body state, the force command, the body wrench and the mooring's answer
    for the next exchange report their step; MoorDyn's initial answer at step 0 does not
    (the step's answer follows it); the recorder reports with a StepDone."""
    import numpy as np

    from rths_nodes import messages as msgs
    from rths_nodes import topics as t
    from rths_nodes.clock import REPORTS, reported_step
    from rths_nodes.rate_transition import MooringAnswer
    schedule = Schedule()
    assert set(REPORTS) == set(NODES) and REPORTS['recorder'] == t.STEP_DONE
    for node, topic in REPORTS.items():      # the readiness handshake waits for the clock
        assert node == 'recorder' or 'clock' in t.TOPICS[topic].subscribers
    initial = msgs.fairlead_force_msg(schedule, MooringAnswer(0, 0, 0, np.zeros(3)))
    answer = msgs.fairlead_force_msg(schedule, MooringAnswer(10, 2, 15, np.zeros(3)))
    assert reported_step('mooring', initial) is None
    assert reported_step('mooring', answer) == 10
    assert reported_step('recorder', msgs.step_done_msg(schedule, 7, 'recorder')) == 7
    assert reported_step('wec_body', msgs.step_msg(schedule, 3)) == 3


@pytest.mark.parametrize('latency, recorder_lag', [(2, 3), (0, 0), (7, 1)])
def test_the_kept_waiting_set_agrees_with_asking_every_participant(latency, recorder_lag):
    """can_advance is kept up to date report by report; over random report orders, lags and
    stragglers it says what `missing()`, asked afresh, says."""
    import random
    rng = random.Random(latency * 10 + recorder_lag)
    b = barrier(latency, recorder_lag, total=200)
    pending = []                                  # (step, node) not yet reported
    checked = 0
    while b.current < b.total_steps - 1:
        k = b.current
        pending += [(k, n) for n in NODES if not (n == 'mooring' and k % 5)]
        rng.shuffle(pending)
        keep = []
        for step, node in pending:
            if rng.random() < 0.7:
                b.report(step, node)
                assert b.can_advance() == (not b.missing())
                checked += 1
            else:
                keep.append((step, node))
        pending = keep
        while not b.can_advance():
            step, node = pending.pop(0)
            b.report(step, node)
        assert b.can_advance() == (not b.missing())
        b.advance()
        assert b.can_advance() == (not b.missing())
    assert checked > 500
