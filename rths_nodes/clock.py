"""The lock-step barrier (DESIGN §4): step k+1 is released only when every participant has
reported step k.  Two participants may trail, because nothing needs them sooner: the
mooring takes part on exchange steps only and must have finished exchange j by step
jN + host_latency_steps, when its answer is used (so MoorDyn runs alongside the target's
next steps, as the host does in a real rig); the recorder may trail by
`recorder_lag_steps`, keeping the disk off the critical path."""
from __future__ import annotations

from . import cdr
from . import topics as t
from .recording.cdr import stamp_and_step
from .timing import Schedule

RECORDER = 'recorder'
MOORING = 'mooring'

# What counts as a participant's report that it is done with step k (DESIGN §4): its own last
# output message of step k, which the clock subscribes to.  Only the recorder, which publishes
# nothing else, sends a StepDone (every node still sends StepDones of the readiness
# handshake).  The mooring's last output of an exchange step is its answer for the next
# exchange (target_step > step): at step 0 MoorDyn's initial answer comes before it.
REPORTS = {'wec_body': t.BODY_STATE, 'rate_transition': t.FORCE_COMMAND,
           MOORING: t.FAIRLEAD_FORCE, 'actuator': t.BODY_WRENCH, RECORDER: t.STEP_DONE}


def reported_step(node: str, payload: bytes) -> int | None:
    """The step a message on REPORTS[node] reports `node` done with, or None if it is not
    the node's last output of its step."""
    if node == MOORING:
        answer = cdr.decode_once(t.TOPICS[t.FAIRLEAD_FORCE].type_name, payload)
        return answer.step if answer.target_step > answer.step else None
    return stamp_and_step(payload)[1]


class LockstepBarrier:
    """Bookkeeping of who has finished which step.  No ROS, no wall clock."""

    def __init__(self, participants: list[str], schedule: Schedule, total_steps: int,
                 recorder_lag: int = 0, host_lag: int | None = None):
        if total_steps < 1:
            raise ValueError(f'a run needs at least one step, got {total_steps}')
        self.participants = list(participants)
        self.schedule = schedule
        self.total_steps = total_steps
        self.recorder_lag = recorder_lag if RECORDER in participants else 0
        # lock-step: the answer is used host_latency_steps after the exchange; real time:
        # whenever it arrives, but before the next exchange (host_lag = N - 1)
        self.host_lag = schedule.host_latency_steps if host_lag is None else host_lag
        self._lags = {p: self._lag(p) for p in self.participants}
        self.current = 0                          # the step released last
        self.done: dict[str, int] = {p: -1 for p in self.participants}   # last step reported
        self._waiting = set(self.missing())       # who the current step still waits for

    def _lag(self, node: str) -> int:
        """How many steps a participant may trail the barrier."""
        if node == RECORDER:
            return self.recorder_lag
        if node == MOORING:
            return self.host_lag
        return 0

    def report(self, step: int, node: str) -> None:
        if node not in self.done:
            raise ValueError(f'step_done from {node!r}, which is not a participant '
                             f'({", ".join(self.participants)})')
        if step > self.current:
            raise ValueError(f'{node} reported step {step} before it was released '
                             f'(current {self.current})')
        self.done[node] = max(self.done[node], step)
        if node in self._waiting and self._has_done(node, self.current - self._lags[node]):
            self._waiting.discard(node)

    def _has_done(self, node: str, step: int) -> bool:
        if node == MOORING:
            # the mooring reports only exchange steps: it is done with k once it has done
            # the last exchange step <= k
            last_exchange = step - step % self.schedule.exchange_every
            return self.done[node] >= last_exchange
        return self.done[node] >= step

    def missing(self, step: int | None = None) -> list[str]:
        """Who has not yet reported what the barrier waits for at step k (default current)."""
        step = self.current if step is None else step
        return [node for node, lag in self._lags.items()
                if step >= lag and not self._has_done(node, step - lag)]

    def can_advance(self) -> bool:
        """Whether the current step waits for no one (kept up to date by report and
        advance: a report costs one check, not one over every participant)."""
        return not self._waiting

    def unfinished(self) -> list[str]:
        """Participants not yet done with the current step, lag or no lag."""
        return [p for p in self.participants if not self._has_done(p, self.current)]

    @property
    def finished(self) -> bool:
        """Every step released and every participant (the recorder too) done with the last."""
        return self.current == self.total_steps - 1 and not self.unfinished()

    def advance(self) -> int:
        """Release the next step; returns its index."""
        if not self.can_advance():
            raise RuntimeError(f'step {self.current} still waits for {self.missing()}')
        if self.current >= self.total_steps - 1:
            raise RuntimeError('the run has no more steps')
        self.current += 1
        self._waiting = set(self.missing())
        return self.current
