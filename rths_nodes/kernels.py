"""Compile the numerical kernels before a node reports ready.

The body, the rate transition (its predictor) and the actuator run numba kernels
(`@njit(cache=True)`).  On a fresh clone the cache is empty, and compiling them costs
seconds of CPU (about 12 s for all of them on these 2-core machines, more when the machine
is loaded).  Paid inside step 0 that time counts against the clock's `step_timeout`; paid
here, before the readiness handshake, it counts against `startup_timeout`, which is meant
for it.  With a warm cache this costs milliseconds.  (The rate transition had no warm-up
until session 24: on a fresh clone beside four CPU-bound processes the README's first
command faulted with "no report of step 0 from rate_transition, actuator within 5.0 s".)

`warm_up(config, node)` steps a throwaway copy of the node's core for two steps (the rate
transition: two exchanges) with arguments of the types a run passes, so that every
specialisation a run needs is compiled (or loaded from the cache) now; `warm_up(config,
'engine')` does the same for the engine's compiled loop.  Nothing of the run's own cores,
random streams or files is touched.
"""
from __future__ import annotations

import time

import numpy as np

from .config import RunConfig


def _warm_body(config: RunConfig) -> None:
    from .body import WecBody
    body = WecBody.from_config(config)
    body.step(0, None)
    body.step(1, np.array(body.static_line_wrench()))


def _warm_actuator(config: RunConfig) -> None:
    from .actuator import Actuator
    actuator = Actuator.from_config(config)
    zero = (0.0, 0.0, 0.0)                 # decoded messages carry tuples
    for k in range(2):
        actuator.step(k, 200.0, zero, zero, zero, zero)     # a command of 200 N


def _warm_rate_transition(config: RunConfig) -> None:
    """Two exchanges of the rate transition as its node drives it: the initial force, then
    predicted and corrected commands (the predictor's kernels, and the motion lead's when the
    configuration leads the motion)."""
    from .rate_transition import MooringAnswer, RateTransition
    core = RateTransition.from_config(config)
    every = core.schedule.exchange_every
    zero = (0.0, 0.0, 0.0)                 # decoded messages carry tuples
    core.receive(MooringAnswer(0, 0, 0, np.array(zero)))
    for k in range(2 * every + 1):
        sample = core.fairlead_sample(k, zero, zero)
        if sample is not None:
            core.receive(MooringAnswer(k, sample.exchange, k + every, np.array(zero)))
        core.is_late(k)
        core.command(k)


def _warm_engine(config: RunConfig) -> None:
    """Two steps of the engine: its compiled loop (rths_nodes.engine_loop) and the
    recording's (rths_nodes.message_rows) loaded or compiled."""
    import dataclasses
    import tempfile

    from .engine import Engine
    short = dataclasses.replace(config, sections={
        **config.sections, 'clock': {**config.sections['clock'], 'duration': 0.004}})
    with tempfile.TemporaryDirectory(prefix='rths_warm_') as directory:
        Engine(short, f'{directory}/warm.mcap', directory).run()


WARM_UP = {'wec_body': _warm_body, 'actuator': _warm_actuator,
           'rate_transition': _warm_rate_transition, 'engine': _warm_engine}


def warm_up(config: RunConfig, node: str) -> float:
    """Compile (or load) the kernels `node` runs; returns the wall time it took [s]
    (0 for a node without compiled kernels)."""
    start = time.perf_counter()
    if node in WARM_UP:
        WARM_UP[node](config)
    return time.perf_counter() - start


def main() -> int:
    """`python -m rths_nodes.kernels`: compile every kernel of the default run now."""
    from .config import load_config
    config = load_config()
    for node in WARM_UP:
        print(f'{node}: {warm_up(config, node):.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
