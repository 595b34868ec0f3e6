"""The three loops of the paper's timing scheme (DESIGN §2), on integer steps.

Loop 1, control: step k, lab time t_k = k·Δt_con, Δt_con = 0.002 s, kept as integer
nanoseconds so that time never accumulates floating-point error.  Loop 2, simulation: every
N control steps (Δt_sim = N·Δt_con) the rate transition exchanges with the host.  Loop 3,
integration: the host advances the mooring by Δt_int = √λ·Δt_sim full-scale seconds (Eq. 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Schedule:
    """When each loop runs and when the host's answers enter the target side."""

    dt_con_ns: int = 2_000_000          # control step Δt_con [ns]
    exchange_every: int = 5             # N, control steps per host exchange [-]
    # control steps between sending a state and using its answer; from N on, the next state
    # goes out before the answer to the last one is used (the predictor extrapolates further)
    host_latency_steps: int = 2
    scale: float = 12.0                 # λ_L, Froude length scale [-]
    controller_substeps: int = 5        # actuator inner-loop substeps per control step [-]

    def __post_init__(self):
        if self.dt_con_ns <= 0:
            raise ValueError(f'dt_con_ns must be > 0, got {self.dt_con_ns}')
        if self.exchange_every < 1:
            raise ValueError(f'exchange_every must be >= 1, got {self.exchange_every}')
        if self.host_latency_steps < 0:
            raise ValueError(f'host_latency_steps must be >= 0, got {self.host_latency_steps}')
        if self.controller_substeps < 1:
            raise ValueError(f'controller_substeps must be >= 1, got {self.controller_substeps}')

    # Loop 1 -------------------------------------------------------------------------------
    def time_ns(self, step: int) -> int:
        """Lab time of control step k [ns]."""
        return step * self.dt_con_ns

    def time_s(self, step: int) -> float:
        """Lab time of control step k [s], computed from the integer nanoseconds."""
        return (step * self.dt_con_ns) / NS_PER_S

    @property
    def dt_con(self) -> float:
        """Δt_con [s, lab]."""
        return self.dt_con_ns / NS_PER_S

    def steps_for(self, duration_s: float) -> int:
        """Number of control steps in a lab-time duration [s] (rounded to the nearest step)."""
        return int(round(duration_s * NS_PER_S / self.dt_con_ns))

    # Loop 2 -------------------------------------------------------------------------------
    @property
    def dt_sim(self) -> float:
        """Δt_sim = N·Δt_con [s, lab]."""
        return self.exchange_every * self.dt_con_ns / NS_PER_S

    def is_exchange(self, step: int) -> bool:
        """True on the control steps at which the fairlead state is sent to the host."""
        return step % self.exchange_every == 0

    def exchange_index(self, step: int) -> int:
        """Exchange j whose integration step contains control step k."""
        return step // self.exchange_every

    def answer_step(self, exchange: int) -> int:
        """Control step at which the host's answer to exchange j is used (lock-step latency)."""
        return exchange * self.exchange_every + self.host_latency_steps

    def is_answer(self, step: int) -> bool:
        """True on the control steps at which a host answer enters."""
        late = step - self.host_latency_steps
        return late >= 0 and late % self.exchange_every == 0

    def answered_exchange(self, step: int) -> int:
        """The exchange whose answer enters at control step k (k an answer step)."""
        return (step - self.host_latency_steps) // self.exchange_every

    # Loop 3 -------------------------------------------------------------------------------
    @property
    def dt_int(self) -> float:
        """Δt_int = √λ·N·Δt_con [s, full scale] (Eq. 1)."""
        return math.sqrt(self.scale) * self.dt_sim

    def host_time(self, exchange: int) -> float:
        """Full-scale time at the start of integration step j [s]."""
        return exchange * self.dt_int
