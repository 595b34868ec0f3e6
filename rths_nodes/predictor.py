"""The OpenFresco-style predictor-corrector between host updates (DESIGN §2).

Targets T_m are known at integer times m in units of Δt_sim (T_m is the host's force at the
end of integration step m−1).  Control step k = jN + i sits at s = j + i/N.  Until the
answer T_{j+1} has arrived the command is *predicted*: the Lagrange polynomial through the
last order+1 known targets T_j … T_{j−order}, extrapolated to s.  Once T_{j+1} is known it
is *corrected*: the polynomial through T_{j+1} … T_{j+1−order}, interpolated at s, which
reaches T_{j+1} at the end of the step.  (Schellenberg, Mahin & Fenves, PEER 2009/104.)
"""
from __future__ import annotations

from collections import deque

import numpy as np
from numba import njit

# PHASE_HOLD: the initial force held before the first answer, or (real time, late_host:
# hold) the last command held while the host is late
PHASE_HOLD, PHASE_PREDICT, PHASE_CORRECT = 0, 1, 2


@njit(cache=True)
def lagrange_weights(nodes: np.ndarray, s: float) -> np.ndarray:
    """Weights w such that Σ w_i f(nodes_i) = p(s) for the interpolating polynomial p."""
    w = np.ones(nodes.shape[0])
    for i in range(nodes.shape[0]):
        for j in range(nodes.shape[0]):
            if i != j:
                w[i] *= (s - nodes[j]) / (nodes[i] - nodes[j])
    return w


@njit(cache=True)
def command_at(stack: np.ndarray, latest: int, n: int, step: int):
    """The command of control step k [N] and its phase from the last order+1 targets,
    newest first (stack (order+1, 3); the newest is T_latest): the Lagrange polynomial
    through them at s = j + i/N, j, i = divmod(k, N).  The caller checks latest <= j + 1.
    Shared by PredictorCorrector and the engine's compiled loop (rths_nodes.engine_loop)."""
    j, i = step // n, step % n
    order = stack.shape[0] - 1
    nodes = -np.arange(order + 1).astype(np.float64)   # latest, latest − 1, ... relative to s
    weights = lagrange_weights(nodes, (j - latest) + i / n)
    force = np.zeros(3)
    for row in range(order + 1):              # summed in a fixed order
        for d in range(3):
            force[d] += weights[row] * stack[row, d]
    phase = PHASE_CORRECT if latest == j + 1 else PHASE_PREDICT
    if latest == 0 and phase == PHASE_PREDICT:
        phase = PHASE_HOLD
    return force, phase


@njit(cache=True)
def magnitude(force: np.ndarray) -> float:
    """|f| of a 3-vector [N], computed the same way by the rate transition and the engine's
    compiled loop."""
    return np.sqrt(force[0] * force[0] + force[1] * force[1] + force[2] * force[2])


class PredictorCorrector:
    """Force targets in, a command every control step out."""

    def __init__(self, order: int, exchange_every: int, initial_target: np.ndarray,
                 history: list[np.ndarray] | None = None):
        """history: targets at times −order … 0, oldest first (default: the initial target
        held, a body at rest)."""
        if not 1 <= order <= 3:
            raise ValueError(f'predictor order must be 1, 2 or 3, got {order}')
        self.order = order
        self.n = exchange_every
        initial = np.asarray(initial_target, dtype=float)
        if history is None:
            history = [initial] * (order + 1)
        if len(history) != order + 1:
            raise ValueError(f'predictor: history needs {order + 1} targets, got {len(history)}')
        # (time, target) for the last order+2 integer times
        self.targets: deque = deque(maxlen=order + 2)
        for m, value in zip(range(-order, 1), history):
            self.targets.append((m, np.array(value, dtype=float)))
        self._restack()

    def _restack(self) -> None:
        """The last order+1 targets, newest first, as one (order+1, 3) array."""
        self._stack = np.array([self.targets[-1 - n][1] for n in range(self.order + 1)])

    def set_targets(self, stack: np.ndarray, latest: int) -> None:
        """Take the last order+1 targets (newest, T_latest, first) from the engine's
        compiled loop, which applied the answers in between."""
        self.targets.clear()
        for n in range(self.order, -1, -1):
            self.targets.append((latest - n, np.array(stack[n], dtype=float)))
        self._restack()

    @property
    def latest_time(self) -> int:
        return self.targets[-1][0]

    def add_target(self, m: int, target: np.ndarray) -> None:
        """Register T_m (m must be the next integer time)."""
        if m != self.latest_time + 1:
            raise ValueError(f'predictor: target for time {m} arrived, expected '
                             f'{self.latest_time + 1}')
        self.targets.append((m, np.asarray(target, dtype=float)))
        self._restack()

    def command(self, step: int) -> tuple[np.ndarray, int]:
        """Command at control step k and the phase that produced it.

        Corrector when the target for the end of this integration step is known, predictor
        otherwise (extrapolating further when answers are late, as in real-time mode).
        """
        latest = self.latest_time
        if latest > step // self.n + 1:
            raise ValueError(f'predictor: step {step} is behind the latest target time {latest}')
        return command_at(self._stack, latest, self.n, step)
