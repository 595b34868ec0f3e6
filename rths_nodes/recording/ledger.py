"""Which steps the recorder holds completely: the bookkeeping behind its step_done.

The recorder is a barrier participant (DESIGN §4, §7): it reports step k only once every
message the graph publishes for k is in its file, so the clock can never run ahead of what
is recorded.  How many that is follows from the topics' publishers (rths_nodes.topics) and
the schedule: the same count on every step that is not an exchange, one more set on exchange
steps, and at step 0 MoorDyn's initial answer besides (the other nodes send no StepDone: their
last outputs are their reports, rths_nodes.clock.REPORTS).  No ROS here.
"""
from __future__ import annotations

from collections import defaultdict

from .. import topics as t
from ..timing import Schedule

RECORDER = 'recorder'
_PER_STEP = (t.STEP, t.BODY_STATE, t.FORCE_COMMAND, t.ACTUATOR_STATE, t.BODY_WRENCH)


class StepLedger:
    def __init__(self, schedule: Schedule, participants: list[str]):
        self.schedule = schedule
        self.participants = list(participants)
        publishers = set(self.participants) | {'clock'}
        self.per_step = [n for n in _PER_STEP if set(t.TOPICS[n].publishers) & publishers]
        self.with_mooring = 'mooring' in self.participants and 'rate_transition' in publishers
        # step 0, another exchange step, any other step: worked out once each
        self._totals = tuple(sum(self.expected_by_topic(step).values())
                             for step in (0, schedule.exchange_every, 1))
        self._received: dict[int, int] = defaultdict(int)
        self.next_complete = 0               # the first step not yet complete

    def expected_by_topic(self, step: int) -> dict[str, int]:
        """How many messages the graph publishes for step k, by topic (events aside)."""
        exchange = self.schedule.is_exchange(step)
        counts = {name: 1 for name in self.per_step}
        if self.with_mooring and exchange:
            counts[t.FAIRLEAD_STATE] = 1
            counts[t.FAIRLEAD_FORCE] = 2 if step == 0 else 1     # + the initial answer
        return counts      # no StepDones: the nodes report by their last outputs

    def expected(self, step: int) -> int:
        """How many messages, all topics but events together, the graph publishes for k."""
        if step == 0:
            return self._totals[0]
        return self._totals[1 if self.schedule.is_exchange(step) else 2]

    def add(self, step: int) -> list[int]:
        """Count one message of step k; the steps this made complete, in order.  Messages of
        a step already complete (the recorder's own step_done) count for nothing."""
        if step < self.next_complete:
            return []
        self._received[step] += 1
        complete = []
        while self._received.get(self.next_complete, 0) >= self.expected(self.next_complete):
            del self._received[self.next_complete]
            complete.append(self.next_complete)
            self.next_complete += 1
        return complete
