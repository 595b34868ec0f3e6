"""Which control steps a recording covers, per topic, counted in bulk (numpy, linear time).

A complete run holds exactly one message per control step k on the per-step topics, and one
on the host-exchange topics at every N-th step (`host/fairlead_force` two at step 0: the
initial force and the first answer).  From the steps of each topic's messages this finds the
last step up to which everything is there, and which steps are missing or repeated.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import topics as t

# Topics with exactly one message per control step, and those of the host exchange (every N
# steps; fairlead_force carries two at step 0).
PER_STEP_TOPICS = (t.STEP, t.BODY_STATE, t.FORCE_COMMAND, t.ACTUATOR_STATE, t.BODY_WRENCH)
EXCHANGE_TOPICS = (t.FAIRLEAD_STATE, t.FAIRLEAD_FORCE)


@dataclass
class StepAccount:
    """Message counts per control step k of the checked topics present in a recording."""

    exchange_every: int                                       # N [-]
    counts: dict[str, np.ndarray] = field(default_factory=dict)  # topic -> count per k

    @classmethod
    def from_steps(cls, exchange_every: int, steps: dict[str, np.ndarray]) -> 'StepAccount':
        """Count the steps [-] of each topic's messages (topics not checked are ignored)."""
        account = cls(exchange_every)
        for topic in PER_STEP_TOPICS + EXCHANGE_TOPICS:
            k = steps.get(topic)
            if k is not None and len(k):
                account.counts[topic] = np.bincount(np.asarray(k, dtype=np.int64))
        return account

    def expected(self, topic: str, last: int) -> np.ndarray:
        """How many messages a complete recording holds for `topic` at steps 0..last."""
        want = np.zeros(last + 1, dtype=np.int64)
        if topic in PER_STEP_TOPICS:
            want[:] = 1
        elif topic in EXCHANGE_TOPICS:
            want[::self.exchange_every] = 1
            if topic == t.FAIRLEAD_FORCE and last >= 0:
                want[0] = 2
        return want

    def checked_topics(self) -> list[str]:
        return [n for n in PER_STEP_TOPICS + EXCHANGE_TOPICS if n in self.counts]

    def last_step(self) -> int:
        """Highest control step any checked topic reached (-1 if none)."""
        return max((len(c) - 1 for c in self.counts.values()), default=-1)

    def _got(self, topic: str, last: int) -> np.ndarray:
        have = self.counts[topic][:last + 1]
        return np.pad(have, (0, last + 1 - len(have)))

    def last_complete_step(self) -> int:
        """Largest k such that steps 0..k are all complete (-1 if step 0 is not)."""
        last = self.last_step()
        if last < 0:
            return -1
        whole = np.ones(last + 1, dtype=bool)
        for topic in self.checked_topics():
            whole &= self._got(topic, last) >= self.expected(topic, last)
        broken = np.flatnonzero(~whole)
        return int(broken[0]) - 1 if broken.size else last

    def gaps(self, topic: str, last: int | None = None) -> tuple[list[int], list[int]]:
        """(missing steps, repeated steps) of one checked topic over 0..last; repeats beyond
        `last` are listed too."""
        last = self.last_step() if last is None else last
        got, want = self._got(topic, last), self.expected(topic, last)
        missing = np.flatnonzero(got < want).tolist()
        repeated = np.flatnonzero(got > want).tolist()
        beyond = self.counts[topic][last + 1:]
        if beyond.size:
            want_beyond = self.expected(topic, len(self.counts[topic]) - 1)[last + 1:]
            repeated += (np.flatnonzero(beyond > want_beyond) + last + 1).tolist()
        return missing, repeated
